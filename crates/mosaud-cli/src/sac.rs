//! `mosaud sac …`: tools for the high-level SAC.

use anyhow::Result;
use mosaud_sac::SacConfig;
use mosaud_sac::bench::{BenchOptions, critic_step_flops, run_bench};
use mosaud_skills::device::parse_device;

#[derive(clap::Args)]
pub struct SacArgs {
    #[command(subcommand)]
    command: SacCommand,
}

#[derive(clap::Subcommand)]
enum SacCommand {
    /// Time the ten-critic step of the batched ensemble against the same step written as ten
    /// separate tch critics (interleaved, one process), and one update round (UTD critic
    /// steps with their target updates, then one actor and one temperature step), with the
    /// reference's architecture (3 × 256, ten critics, LayerNorm).
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Transitions per critic step.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Timed critic steps of each kind (and up to 10 rounds).
    #[arg(long, default_value_t = 30)]
    steps: usize,
    /// Untimed steps first.
    #[arg(long, default_value_t = 5)]
    warmup: usize,
    /// Critic steps per round (the reference: 20).
    #[arg(long, default_value_t = 20)]
    utd: usize,
    /// Torch intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Peak fp32 matmul throughput of this machine in GFLOP/s, for the fraction of the floor.
    #[arg(long, default_value_t = 300.0)]
    peak_gflops: f64,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Keep subnormal floats (no flush-to-zero).
    #[arg(long)]
    keep_subnormals: bool,
}

pub fn run(args: &SacArgs) -> Result<()> {
    let SacCommand::Bench(a) = &args.command;
    anyhow::ensure!(a.batch > 0 && a.steps > 0 && a.utd > 0, "--batch, --steps and --utd must be at least 1");
    let device = parse_device(&a.device).map_err(|m| anyhow::anyhow!("--device: {m}"))?;
    crate::subnormal_mode::set(!a.keep_subnormals, "flush-to-zero (default; --keep-subnormals turns it off)");
    mosaud_core::torch_setup::set_torch_threads(a.threads);
    mosaud_core::torch_setup::seed_torch(0);
    let config = SacConfig::default();
    let opts = BenchOptions { batch: a.batch, steps: a.steps, warmup: a.warmup, utd: a.utd, device };
    let r = run_bench(&config, &opts);
    let flops = critic_step_flops(&config, a.batch);
    let floor_ms = flops / (a.peak_gflops * 1e9) * 1e3;
    println!(
        "critic step ({} critics, batch {}, {} threads, {}): {:.2} GFLOP, floor {floor_ms:.2} ms at {} GFLOP/s",
        config.num_qs,
        a.batch,
        tch::get_num_threads(),
        a.device,
        flops / 1e9,
        a.peak_gflops
    );
    for (name, t) in [("batched ensemble", r.critic_step), ("ten separate critics", r.eager_critic_step)] {
        println!(
            "  {name:<22} min {:6.2} / median {:6.2} ms  ({:.2}× the floor at the median)",
            t.min_ms,
            t.median_ms,
            t.median_ms / floor_ms
        );
    }
    println!("  batched / separate (median): {:.3}", r.critic_step.median_ms / r.eager_critic_step.median_ms);
    println!(
        "update round ({} critic steps + targets, actor, temperature): min {:.1} / median {:.1} ms",
        a.utd, r.round.min_ms, r.round.median_ms
    );
    Ok(())
}
