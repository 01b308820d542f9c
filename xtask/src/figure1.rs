//! `cargo xtask reproduce-figure1`: the paper's Figure 1 grid (dataset × method × seed) as
//! one resumable command, run on this machine or written as Slurm job arrays
//! (`--emit slurm DIR`). The grid, its status, the scheduler and the emitter are
//! `mosaud-grid`'s; this file parses the flags, finds or builds `mosaud` and prints.

mod adopt;
mod carry;
mod dry_run;
mod emit;

use crate::paths;
use adopt::adopt;
use anyhow::{Context, Result, bail};
use dry_run::print_plan;
use emit::emit_scripts;
use mosaud_grid::local::check_thread_budget;
use mosaud_grid::manifest::MANIFEST_FILE;
use mosaud_grid::{FirstRuns, GridSpec, LocalOptions, Preset, expand, run_local};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Plans the Figure 1 grid (data generation, skill pretraining, skill labels, dynamics
/// pretraining, online runs) and runs it here, J steps at a time.
///
/// Every step is a `mosaud` command; steps whose output files say they are done are skipped,
/// interrupted ones resume from their checkpoints, a failed step blocks only what depends on
/// it. Output: `<out>/data/`, `<out>/<dataset>/pretrain-seed<S>/`,
/// `<out>/<dataset>/<method>-seed<S>/` (eval.csv, metrics.csv, checkpoint/), `<out>/logs/<step>.log`
/// and `<out>/manifest.json` (every step's command, state, fingerprint). Ctrl-C stops at the
/// runs' next checkpoints; run the same command again to continue. docs/reproduce.md has the
/// details.
///
/// With `--emit slurm DIR` nothing runs here: DIR gets one job-array script per stage and
/// `submit.sh`, which submits them in order (docs/slurm.md).
#[derive(clap::Args)]
pub struct Figure1Args {
    /// Run size of every step: smoke (seconds per run, tiny data), cpu (about 45 minutes per
    /// online run on 2 cores) or paper (300,000 env steps, 1,000,000 pretraining steps).
    #[arg(long, default_value = "cpu", value_parser = Preset::parse)]
    preset: Preset,
    /// Seeds per dataset and method: seeds 1 to N (`online.seed`, and the pretraining seed
    /// unless --share-pretraining).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Comma-separated datasets.
    #[arg(long, default_value = "kitchen-complete,kitchen-partial,kitchen-mixed")]
    datasets: String,
    /// Comma-separated methods: supe (no planner), mosaud (CEM, the reference profile),
    /// mosaud-noise-free (the same without the planner's output noise, a deviation),
    /// mosaud-tdmpc (CEM, TD-MPC's profile), mosaud-mppi (MPPI). A method with `@DATASET`
    /// (`+` between several) runs on those datasets only, e.g.
    /// `supe,mosaud,mosaud-mppi@kitchen-complete`.
    #[arg(long, default_value = "supe,mosaud")]
    methods: String,
    /// Steps run at once (default: the cores divided by --threads). --jobs × --threads may
    /// not exceed the cores.
    #[arg(long)]
    jobs: Option<usize>,
    /// Threads per step (torch intra-op, evaluation episodes, data generation).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// One pretraining (skills, labels, dynamics) per dataset, with seed 1, shared by the
    /// runs of every seed; default: one per dataset and seed. Either way kitchen-partial's
    /// runs use kitchen-mixed's pretraining when both are in the grid (the same episodes,
    /// other tasks rewarded), unless the folder already holds one of kitchen-partial's own.
    #[arg(long)]
    share_pretraining: bool,
    /// Output folder (relative paths: from the current directory).
    #[arg(long, default_value = "results/figure1")]
    out: PathBuf,
    /// Print the plan with each step's status and command; run nothing. When Slurm tasks of
    /// the grid wrote state files (`<out>/states/`), merge them into `<out>/manifest.json`.
    #[arg(long)]
    dry_run: bool,
    /// The `mosaud` binary (default: `cargo build --release --bin mosaud`, then
    /// target/release/mosaud; with --emit: target/release/mosaud, not built).
    #[arg(long)]
    mosaud: Option<PathBuf>,
    /// Write the grid as batch scripts instead of running it: `--emit slurm DIR` writes one
    /// Slurm job array per stage (data, pretrain, labels, dynamics, online, then collect:
    /// `mosaud figure`) and DIR/submit.sh, which submits them in order, each after the one
    /// before succeeded; prints the command to submit, runs nothing. Paths in the scripts are
    /// absolute. Emitting again is safe; submitting again resumes (docs/slurm.md).
    #[arg(long, num_args = 2, value_names = ["EMITTER", "DIR"])]
    emit: Option<Vec<String>>,
    /// Count the finished runs of a record as done instead of training them again: DIR is
    /// what `mosaud figure --copy-runs DIR` wrote (e.g. docs/figure1-runs, kept in git). A run
    /// is adopted when its folder here has no checkpoint and the record's run has the same
    /// seed and max_env_steps and a curve that reaches the end; its eval.csv and config.toml
    /// are copied in with an adopted.json. Adopted runs can be drawn, not resumed or extended.
    #[arg(long, value_name = "DIR")]
    adopt: Option<PathBuf>,
    /// Only the preparation: data, skill pretraining, labels and dynamics, no online run. With
    /// --jobs 2 the datasets' pretrainings run side by side; a later invocation without the
    /// flag finds them done and starts the runs in the order wanted.
    #[arg(long)]
    prepare_only: bool,
    /// Comma-separated online runs to start before the others, in this order: a dataset (its
    /// every run), a method (on every dataset) or METHOD@DATASET, e.g. `--first
    /// mosaud@kitchen-complete,kitchen-complete` for the comparison wanted soonest. Runs with
    /// a checkpoint, interrupted earlier, still go first; each entry's runs go seed by seed.
    /// Local runs only.
    #[arg(long, value_name = "RUNS")]
    first: Option<String>,
    /// Keep the unfinished work in DIR (e.g. checkpoints/figure1, kept in git) for the next
    /// machine: before running, the checkpoints DIR holds are copied into the grid folder where
    /// it has none or older ones; while running (every --carry-every minutes) and when the
    /// invocation ends (finished or stopped), every started pretraining, finished dynamics
    /// model and unfinished run is saved into DIR, replacing what DIR held. A finished run is
    /// kept there until its curve is in the --adopt record. Local runs only.
    #[arg(long, value_name = "DIR")]
    carry: Option<PathBuf>,
    /// With --carry: minutes between the saves made while the grid runs (0: only when the
    /// invocation ends). A machine lost without warning loses at most this much work.
    #[arg(long, value_name = "MINUTES", default_value_t = 10, requires = "carry")]
    carry_every: u64,
    /// With --carry: only save the grid folder's started work into DIR and run nothing (the
    /// grid must be stopped).
    #[arg(long, requires = "carry")]
    save_carry: bool,
}

/// The emitters of `--emit`.
const EMITTERS: [&str; 1] = ["slurm"];

pub fn run(args: &Figure1Args) -> Result<()> {
    let root = paths::root();
    let cwd = std::env::current_dir().context("reading the current directory")?;
    if let Some(emit) = &args.emit {
        if args.carry.is_some() {
            bail!("--carry is for local runs: a cluster's grid folder outlives its jobs; drop it with --emit");
        }
        return emit_scripts(args, &root, &cwd, &emit[0], Path::new(&emit[1]));
    }
    let out_abs = cwd.join(&args.out);
    // Relative to the repository root when inside it (the commands run there): shorter commands.
    let out = out_abs.strip_prefix(&root).map(Path::to_path_buf).unwrap_or_else(|_| out_abs.clone());
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = args.jobs.unwrap_or((cores / args.threads.max(1)).max(1));
    let spec = grid_spec(args, out, &out_abs)?;
    let mut plan = expand(&spec)?;
    let carry_dir = args.carry.as_ref().map(|c| cwd.join(c));
    let record = args.adopt.as_ref().map(|r| cwd.join(r));
    if let Some(carry) = &carry_dir {
        if args.save_carry {
            return carry::save(&plan, &root, carry, record.as_deref());
        }
        carry::restore(&plan, &root, carry, args.dry_run)?;
    }
    if let Some(record) = &record {
        adopt(&plan, record, &root, args.dry_run)?;
    }
    // Saving looks at every step, so that a --prepare-only invocation keeps the runs' checkpoints.
    let full_plan = plan.clone();
    if args.prepare_only {
        plan = plan.preparation_only();
    }
    if args.dry_run {
        return print_plan(&plan, &root, jobs, cores);
    }
    check_thread_budget(jobs, args.threads, cores)?;
    let mosaud = match &args.mosaud {
        Some(p) => cwd.join(p),
        None => build_mosaud(&root)?,
    };
    if !mosaud.is_file() {
        bail!("--mosaud {}: no such file", mosaud.display());
    }
    eprintln!(
        "{} steps, {jobs} at a time × {} thread(s); manifest: {}",
        plan.steps.len(),
        args.threads,
        spec.out.join(MANIFEST_FILE).display()
    );
    let mut opts = LocalOptions::new(mosaud, jobs);
    opts.workdir = root.clone();
    opts.first = args.first.as_deref().map(|f| FirstRuns::parse(f, &spec)).transpose()?.unwrap_or_default();
    let every = Duration::from_secs(args.carry_every * 60);
    let periodic = carry_dir
        .as_ref()
        .filter(|_| args.carry_every > 0)
        .map(|c| carry::PeriodicSave::start(&full_plan, &root, c, record.as_deref(), every));
    let s = run_local(&plan, &opts);
    if let Some(p) = periodic {
        p.stop();
    }
    // Saved whatever the outcome: a stopped or failed grid is what the next machine resumes.
    if let Some(carry) = &carry_dir {
        carry::save(&full_plan, &root, carry, record.as_deref())?;
    }
    let s = s?;
    println!(
        "{} done before, {} done now, {} failed, {} blocked, {} left",
        s.skipped.len(),
        s.completed.len(),
        s.failed.len(),
        s.blocked.len(),
        s.left.len()
    );
    for id in &s.failed {
        println!("  failed: {id} (log: {})", mosaud_grid::manifest::log_path(&spec.out, id).display());
    }
    if s.interrupted {
        println!("stopped: run the same command again to continue");
        std::process::exit(130);
    }
    if !s.failed.is_empty() {
        bail!("{} step(s) failed; fix the cause (see their logs) and run the same command again", s.failed.len());
    }
    println!("the runs are in {}", spec.out.display());
    Ok(())
}

/// The grid of the flags, written into `out` (the folder is `out_abs` from here).
fn grid_spec(args: &Figure1Args, out: PathBuf, out_abs: &Path) -> Result<GridSpec> {
    let mut spec = GridSpec::new(out);
    spec.preset = args.preset;
    spec.datasets = GridSpec::parse_datasets(&args.datasets)?;
    spec.methods = GridSpec::parse_methods(&args.methods)?;
    spec.seeds = (1..=args.seeds).collect();
    spec.share_pretraining = args.share_pretraining;
    spec.threads_per_job = args.threads;
    // A kitchen-partial pretraining already under way (a grid planned before the sharing)
    // stays the one its runs use: they were trained with its skills.
    spec.partial_uses_mixed_pretraining = !partial_has_own_pretraining(out_abs);
    Ok(spec)
}

/// Whether the grid folder `out` holds a `kitchen-partial/pretrain-seed*` folder.
fn partial_has_own_pretraining(out: &Path) -> bool {
    std::fs::read_dir(out.join(mosaud_grid::Dataset::Partial.name()))
        .map(|entries| entries.flatten().any(|e| e.file_name().to_string_lossy().starts_with("pretrain-seed")))
        .unwrap_or(false)
}

fn build_mosaud(root: &Path) -> Result<PathBuf> {
    eprintln!("building mosaud: cargo build --release --bin mosaud");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let ok = Command::new(cargo)
        .args(["build", "--release", "--bin", "mosaud"])
        .current_dir(root)
        .status()
        .context("running cargo build")?
        .success();
    if !ok {
        bail!("`cargo build --release --bin mosaud` failed; fix the build or give a binary with --mosaud");
    }
    Ok(root.join("target/release/mosaud"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kitchen_partial_pretraining_folder_keeps_kitchen_partial_on_its_own() {
        let out = std::env::temp_dir().join(format!("mosaud-xtask-figure1-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(out.join("kitchen-partial/supe-seed1")).unwrap();
        assert!(!partial_has_own_pretraining(&out), "a run folder is not a pretraining");
        std::fs::create_dir_all(out.join("kitchen-partial/pretrain-seed2")).unwrap();
        assert!(partial_has_own_pretraining(&out));
        assert!(!partial_has_own_pretraining(&out.join("missing")));
        std::fs::remove_dir_all(&out).unwrap();
    }
}
