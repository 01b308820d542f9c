//! `mosaud data`: generate the scripted substitute kitchen datasets, and report on any
//! kitchen dataset file (ours, D4RL's or Minari's).

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use mosaud_data::{ReadOptions, Semantics, WriteOptions, read_dataset_with, write_d4rl};
use mosaud_env::{TaskSetName, load_shared_model};
use mosaud_scripted::generate::{EndMarker, GenerateSpec, GenerationReport, generate};
use mosaud_scripted::stats::DatasetStats;
use std::path::PathBuf;

#[derive(Args)]
pub struct DataArgs {
    #[command(subcommand)]
    command: DataCommand,
}

#[derive(Subcommand)]
enum DataCommand {
    /// Generate kitchen-complete, -partial or -mixed from scripted controllers (same seed →
    /// same file, whatever the thread count; RAYON_NUM_THREADS sets the threads).
    Generate(GenerateArgs),
    /// Report rows, episodes, lengths, per-task completions and orders, action statistics.
    Stats(StatsArgs),
}

#[derive(Args)]
pub struct GenerateArgs {
    /// kitchen-complete, kitchen-partial or kitchen-mixed (a `-v0` suffix is accepted).
    #[arg(long)]
    dataset: String,
    /// Episodes in all (default: the original's 19 for complete, 613 for partial/mixed).
    #[arg(long)]
    episodes: Option<usize>,
    /// Master seed of the run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file (default: data/<dataset>.hdf5).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Mark each episode's last step with `timeouts = 1` instead of `terminals = 1`.
    #[arg(long)]
    timeouts: bool,
    /// Attempts per episode before it is dropped.
    #[arg(long, default_value_t = 8)]
    max_attempts: usize,
}

#[derive(Args)]
pub struct StatsArgs {
    /// A dataset file (D4RL layout, ours or original, or a Minari main_data.hdf5).
    path: PathBuf,
    /// Also draw episode lengths and per-task completions into this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Report a file even when more than 0.1 % of its rows hold implausible values (actions
    /// outside [-1, 1], observations outside the joint ranges); they are listed either way.
    #[arg(long)]
    allow_implausible: bool,
}

pub fn run(args: &DataArgs) -> Result<()> {
    match &args.command {
        DataCommand::Generate(a) => run_generate(a),
        DataCommand::Stats(a) => run_stats(a),
    }
}

fn run_generate(a: &GenerateArgs) -> Result<()> {
    let Some(set) = TaskSetName::parse(&a.dataset) else {
        bail!(
            "--dataset `{}` is not a kitchen dataset: use kitchen-complete, kitchen-partial or kitchen-mixed",
            a.dataset
        );
    };
    if a.max_attempts == 0 {
        bail!("--max-attempts must be at least 1");
    }
    if a.episodes == Some(0) {
        bail!("--episodes must be at least 1");
    }
    let mut spec = GenerateSpec::new(set, a.seed);
    spec.episodes = a.episodes;
    spec.max_attempts = a.max_attempts;
    spec.end_marker = if a.timeouts { EndMarker::Timeout } else { EndMarker::Terminal };
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(format!("data/{}.hdf5", set.name())));
    generate_file(&spec, &out, a.timeouts)
}

/// Generates the dataset of `spec` into `out` (HDF5, atomically) with a progress bar, and
/// prints the generation report.
pub fn generate_file(spec: &GenerateSpec, out: &std::path::Path, timeouts: bool) -> Result<()> {
    let set = spec.set;
    let total: usize = spec.schedule().iter().map(|&(_, n)| n).sum();
    let model =
        load_shared_model().context("loading the kitchen model (run `cargo xtask setup` if the assets are missing)")?;
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise} < {eta_precise}] {wide_bar} {pos}/{len} episodes")
            .expect("valid template"),
    );
    let (dataset, meta, report) =
        generate(spec, model, &|| bar.inc(1)).with_context(|| format!("generating {}", set.name()))?;
    bar.finish_and_clear();
    let options = WriteOptions { write_timeouts: timeouts, ..WriteOptions::default() };
    write_d4rl(out, &dataset, &meta, &options)?;
    print_report(&report);
    println!(
        "wrote {} ({} rows, {} episodes, seed {})",
        out.display(),
        dataset.len(),
        dataset.episode_ends.len(),
        spec.seed
    );
    Ok(())
}

fn print_report(r: &GenerationReport) {
    println!("{:<46} {:>8} {:>8} {:>7} {:>9}", "plan", "episodes", "attempts", "dropped", "mean len");
    for p in &r.plans {
        println!("{:<46} {:>8} {:>8} {:>7} {:>9.1}", p.folder, p.episodes, p.attempts, p.dropped, p.mean_len);
    }
    println!("subtask success over all attempts:");
    for &(t, n, ok) in &r.subtasks {
        if n > 0 {
            println!("  {:<14} {:>5}/{:<5} {:>6.1}%", t.name(), ok, n, 100.0 * ok as f64 / n as f64);
        }
    }
    if !r.complete_plan_steps.is_empty() {
        let mut s = r.complete_plan_steps.clone();
        s.sort_unstable();
        let within = s.iter().filter(|&&x| x <= 280).count();
        println!(
            "complete-plan episodes with all four done: {} ; within 280 steps {}/{} ({:.1}%), median {} steps",
            s.len(),
            within,
            s.len(),
            100.0 * within as f64 / s.len() as f64,
            s[s.len() / 2]
        );
    }
    println!("episodes reaching all targets at once: {}; diverged attempts: {}", r.all_targets_episodes, r.diverged);
    println!(
        "time: wall {:.1} s, physics {:.1} s over {} threads, wall / (physics / threads) = {:.2}",
        r.wall.as_secs_f64(),
        r.physics.as_secs_f64(),
        r.threads,
        r.overhead_ratio()
    );
}

fn run_stats(a: &StatsArgs) -> Result<()> {
    let options = if a.allow_implausible { ReadOptions::allow_implausible() } else { ReadOptions::default() };
    let loaded = read_dataset_with(&a.path, &options)?;
    let stats = DatasetStats::of(&loaded.dataset);
    print!("{stats}");
    if !loaded.meta.generator.is_empty() {
        println!("generator {}  seed {:?}  layout {:?}", loaded.meta.generator, loaded.meta.seed, loaded.layout);
    }
    if loaded.semantics != Semantics::D4rl {
        println!("source: {}", loaded.semantics.describe());
    }
    println!("plausibility: {}", loaded.plausibility.summary());
    if let Some(png) = &a.plot {
        mosaud_scripted::plot::draw(&stats, png)?;
        println!("plot written to {}", png.display());
    }
    Ok(())
}
