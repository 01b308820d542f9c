//! `mosaud skills …`: labelling offline data with a pretrained skill model, the skill
//! benchmark (`mosaud_skills::bench`) and the skill-replay check (`mosaud_skill_replay`).
//! Flags are parsed here; the work is done by the libraries.

use anyhow::{Context, Result};
use mosaud_skills::device::parse_device;
use mosaud_skills::{labels_cached, load_skill_model};
use std::path::PathBuf;
use std::time::Instant;

mod bench;
mod replay;

#[derive(clap::Args)]
pub struct SkillsArgs {
    #[command(subcommand)]
    command: SkillsCommand,
}

#[derive(clap::Subcommand)]
enum SkillsCommand {
    /// Label every valid chunk of a dataset with tanh(posterior mean), H-step discounted
    /// reward, mask and s_{t+H}; cached beside the checkpoint, keyed by its fingerprint.
    Label(LabelArgs),
    /// Time pretraining steps and labelling on synthetic kitchen-shaped data.
    Bench(BenchArgs),
    /// Skill-replay check: encode each H-step chunk of demo episodes to its posterior mean
    /// and run the skill decoder closed-loop in the kitchen from the demo's start state,
    /// one skill per H steps; report which of the demo's own task completions reappear.
    ///
    /// Start of each episode: when the dataset stores each episode's env noise seed (files
    /// from `mosaud data generate`), the env is reset with the demo's own seed, which
    /// recreates its start state and observation noise exactly (no `set_state`; the first
    /// observation is checked against the demo's). Otherwise, or with --fresh-noise, the env
    /// is reset with --seed + e and `set_state` to the demo's first recorded (noisy) qpos at
    /// zero velocity. The output names the mode used.
    Replay(ReplayArgs),
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Checkpoint folder written by `mosaud pretrain`.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Dataset file with the demos (D4RL or Minari HDF5).
    #[arg(long)]
    dataset: PathBuf,
    /// Replay the first N episodes.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Sample decoder actions (as the reference's evaluation does) instead of taking the mean.
    #[arg(long)]
    sample: bool,
    /// Baseline: replay the demo's recorded actions open-loop instead of the skills. With the
    /// demos' noise seeds this reproduces every recorded observation bit for bit (checked and
    /// reported), so every completion; with --fresh-noise it shows how far a different noise
    /// draw and the zero-velocity start state alone make the demo drift.
    #[arg(long)]
    demo_actions: bool,
    /// Ignore the dataset's per-episode noise seeds: reset with --seed + e (fresh observation
    /// noise, unlike the demo's) and `set_state` to the demo's first recorded qpos at zero
    /// velocity (the only mode for files without noise seeds, e.g. D4RL's).
    #[arg(long)]
    fresh_noise: bool,
    /// Pass each skill through the online agent's tanh space first: clip(tanh(posterior
    /// mean), ±(1 − 1e-5)), decoded through atanh, so posterior means beyond ±6.1 are
    /// clipped (what the online phase can express). Default: the raw posterior mean.
    #[arg(long)]
    tanh_space: bool,
    /// Seed of torch's sampling (--sample), and with fresh noise of the env's observation
    /// noise (episode e uses seed + e).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write a CSV with one row per replayed step: episode, step, then the replay's and
    /// the demo's qpos (30 each, `replay_qN`, `demo_qN`) after that step, to see where and in
    /// which joint a replay drifts. Written atomically when the replay ends.
    #[arg(long, value_name = "CSV")]
    trace: Option<PathBuf>,
}

#[derive(clap::Args)]
struct LabelArgs {
    /// Checkpoint folder written by `mosaud pretrain` (`<out_dir>/checkpoint`).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Dataset file (D4RL or Minari HDF5).
    #[arg(long)]
    dataset: PathBuf,
    /// Cache folder; default `<checkpoint>/labels`.
    #[arg(long)]
    cache_dir: Option<PathBuf>,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Keep subnormal floats (no flush-to-zero; see `pretrain.flush_subnormals`).
    #[arg(long)]
    keep_subnormals: bool,
}

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Take `[skills]` from this config (default: the reference architecture).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Chunks per batch.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Timed training steps.
    #[arg(long, default_value_t = 20)]
    steps: u64,
    /// Untimed steps first (allocator and thread-pool warm-up).
    #[arg(long, default_value_t = 3)]
    warmup: u64,
    /// Torch intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Rows of synthetic data to label (0 skips the labelling benchmark).
    #[arg(long, default_value_t = 65_536)]
    label_rows: usize,
    /// Chunks per labelling forward pass (default: the config's `skills.labels.block_size`).
    #[arg(long)]
    label_block: Option<usize>,
    /// Peak sgemm throughput of this machine in GFLOP/s, for the fraction-of-floor figure.
    #[arg(long, default_value_t = 300.0)]
    peak_gflops: f64,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Train on this dataset file instead of synthetic kitchen-shaped data.
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Start from this checkpoint's weights and Adam moments (a `mosaud pretrain` checkpoint
    /// folder with the same `[skills]`) instead of fresh ones: trained values hold the
    /// subnormals that fresh weights lack, so this shows the cost `--keep-subnormals` adds.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Keep subnormal floats (no flush-to-zero), to time the difference against the default.
    #[arg(long)]
    keep_subnormals: bool,
    /// The training steps' matmul precision, over the config's `skills.precision`: `fp32` or
    /// `bf16` (AMX; the fused GRU and its autograd baseline both run in bf16 then).
    #[arg(long, value_parser = crate::sac::parse_precision)]
    precision: Option<mosaud_nn::Precision>,
}

pub fn run(args: &SkillsArgs) -> Result<()> {
    match &args.command {
        SkillsCommand::Label(a) => label(a),
        SkillsCommand::Bench(a) => bench::run(a),
        SkillsCommand::Replay(a) => replay::run(a),
    }
}

fn label(args: &LabelArgs) -> Result<()> {
    let device = parse_device(&args.device).map_err(|m| anyhow::anyhow!("--device: {m}"))?;
    crate::subnormal_mode::set(!args.keep_subnormals, "flush-to-zero (default; --keep-subnormals turns it off)");
    let (vae, meta) = load_skill_model(&args.checkpoint, device)?;
    let ds = mosaud_data::read_dataset(&args.dataset)
        .with_context(|| format!("--dataset {}", args.dataset.display()))?
        .dataset;
    let cache = args.cache_dir.clone().unwrap_or_else(|| args.checkpoint.join("labels"));
    let t0 = Instant::now();
    let (labels, cached) = labels_cached(&vae, &meta.weights_sha256, &ds, &cache)?;
    let secs = t0.elapsed().as_secs_f64();
    tracing::info!(rows = labels.len(), cached, seconds = secs, rows_per_s = labels.len() as f64 / secs, cache = %cache.display(), "labels ready");
    Ok(())
}
