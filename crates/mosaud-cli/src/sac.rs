//! `mosaud sac …`: tools for the high-level SAC.

use anyhow::Result;
use mosaud_nn::Precision;
use mosaud_sac::SacConfig;
use mosaud_sac::bench::{BenchOptions, PrecisionTiming, Timing, run_bench};
use mosaud_sac::bench_profile::profile;
use mosaud_skills::device::parse_device;

#[derive(clap::Args)]
pub struct SacArgs {
    #[command(subcommand)]
    command: SacCommand,
}

#[derive(clap::Subcommand)]
enum SacCommand {
    /// Time the ten-critic step of the batched ensemble in each precision (fp32, bf16 on the
    /// AMX units) against the same step written as ten separate tch critics (interleaved step
    /// by step, one process), and update rounds (UTD critic steps with their target updates,
    /// then one actor and one temperature step; the precisions alternate round by round),
    /// with the reference's architecture (3 × 256, ten critics, LayerNorm).
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Transitions per critic step.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Timed critic steps of each kind.
    #[arg(long, default_value_t = 30)]
    steps: usize,
    /// Untimed steps first.
    #[arg(long, default_value_t = 5)]
    warmup: usize,
    /// Timed update rounds of each precision.
    #[arg(long, default_value_t = 10)]
    rounds: usize,
    /// Critic steps per round (the reference: 20).
    #[arg(long, default_value_t = 20)]
    utd: usize,
    /// The precisions to time, comma-separated (`fp32`, `bf16`; bf16 runs as fp32 on a CPU
    /// without AMX).
    #[arg(long, value_delimiter = ',', default_value = "fp32,bf16", value_parser = parse_precision)]
    precision: Vec<Precision>,
    /// Leave out the ten-separate-critics baseline.
    #[arg(long)]
    no_baseline: bool,
    /// Also time a critic step's phases and its ops alone in each precision (where the time
    /// goes).
    #[arg(long)]
    profile: bool,
    /// Torch intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Peak fp32 matmul throughput of this machine in GFLOP/s, for the fraction of the floor.
    #[arg(long, default_value_t = 300.0)]
    peak_gflops: f64,
    /// Peak bf16 matmul throughput in GFLOP/s (AMX: a [10,256,256]² batched matmul runs at
    /// 1.5–2.1 TFLOP/s on 2 cores here), for the bf16 floor.
    #[arg(long, default_value_t = 1800.0)]
    peak_bf16_gflops: f64,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Keep subnormal floats (no flush-to-zero).
    #[arg(long)]
    keep_subnormals: bool,
}

pub(crate) fn parse_precision(s: &str) -> Result<Precision, String> {
    match s {
        "fp32" => Ok(Precision::Fp32),
        "bf16" => Ok(Precision::Bf16),
        _ => Err(format!("`{s}`: expected `fp32` or `bf16`")),
    }
}

/// `min / median ms (× the floor)`.
fn line(name: &str, t: Timing, floor_ms: f64) -> String {
    format!(
        "  {name:<30} min {:7.2} / median {:7.2} ms  (median {:.2}× its matmul floor, floor = {:.0} % of it)",
        t.min_ms,
        t.median_ms,
        t.median_ms / floor_ms,
        100.0 * floor_ms / t.median_ms
    )
}

pub fn run(args: &SacArgs) -> Result<()> {
    let SacCommand::Bench(a) = &args.command;
    anyhow::ensure!(a.batch > 0 && a.steps > 0 && a.utd > 0, "--batch, --steps and --utd must be at least 1");
    anyhow::ensure!(!a.precision.is_empty(), "--precision: name at least one of fp32, bf16");
    let device = parse_device(&a.device).map_err(|m| anyhow::anyhow!("--device: {m}"))?;
    crate::subnormal_mode::set(!a.keep_subnormals, "flush-to-zero (default; --keep-subnormals turns it off)");
    mosaud_core::torch_setup::set_torch_threads(a.threads);
    mosaud_core::torch_setup::seed_torch(0);
    let config = SacConfig::default();
    let opts = BenchOptions {
        batch: a.batch,
        steps: a.steps,
        rounds: a.rounds,
        warmup: a.warmup,
        utd: a.utd,
        precisions: a.precision.clone(),
        baseline: !a.no_baseline,
        device,
    };
    let r = run_bench(&config, &opts);
    let peak = |p: Precision| if p == Precision::Bf16 { a.peak_bf16_gflops } else { a.peak_gflops } * 1e9;
    let label = |t: &PrecisionTiming| match (t.requested, t.effective) {
        (req, eff) if req == eff => format!("{} batched ensemble", eff.name()),
        (req, eff) => format!("{} (ran as {}: no AMX)", req.name(), eff.name()),
    };
    println!(
        "critic step ({} critics, batch {}, {} threads, {}): {:.2} GFLOP; matmul floor {:.2} ms fp32 at {} GFLOP/s, {:.2} ms bf16 at {} GFLOP/s",
        config.num_qs,
        a.batch,
        tch::get_num_threads(),
        a.device,
        r.critic_step_flops / 1e9,
        r.critic_step_flops / peak(Precision::Fp32) * 1e3,
        a.peak_gflops,
        r.critic_step_flops / peak(Precision::Bf16) * 1e3,
        a.peak_bf16_gflops
    );
    for t in &r.precisions {
        println!("{}", line(&label(t), t.critic_step, r.critic_step_flops / peak(t.effective) * 1e3));
    }
    if let Some(t) = r.eager_critic_step {
        println!("{}", line("ten separate critics (fp32)", t, r.critic_step_flops / peak(Precision::Fp32) * 1e3));
    }
    let ratio = |f: fn(&PrecisionTiming) -> Timing| {
        if let [x, y, ..] = r.precisions.as_slice() {
            let (a, b) = (f(x).median_ms, f(y).median_ms);
            println!("  {} / {} (median): {:.3}", y.requested.name(), x.requested.name(), b / a);
        }
    };
    ratio(|t| t.critic_step);
    println!("update round ({} critic steps + targets, actor, temperature): {:.1} GFLOP", a.utd, r.round_flops / 1e9);
    for t in &r.precisions {
        println!("{}", line(&label(t), t.round, r.round_flops / peak(t.effective) * 1e3));
    }
    ratio(|t| t.round);
    if a.profile {
        println!("where a critic step's time goes (each part timed alone; median ms):");
        println!("  {:<52} {}", "", r.precisions.iter().map(label).map(|l| format!("{l:>24}")).collect::<String>());
        for row in profile(&config, &opts) {
            let cells: String = row.timings.iter().map(|t| format!("{:>24.3}", t.median_ms)).collect();
            println!("  {:<52} {cells}", row.name);
        }
    }
    Ok(())
}
