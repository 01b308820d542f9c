//! The local scheduler: runs a [`Plan`]'s steps as child processes of the `mosaud` binary,
//! at most `jobs` at a time, each once its dependencies are done.
//!
//! - Steps whose files say they are done are skipped; partial ones are run again, which
//!   resumes them (every `mosaud` command resumes from its own checkpoint).
//! - A failed step blocks its dependents; the other steps go on.
//! - stdout and stderr of a step are appended to `<out>/logs/<id>.log`.
//! - `<out>/manifest.json` is rewritten on every change of state. Steps of another spec run
//!   into the same folder earlier stay in it, after this plan's ([`Manifest::keep_other_specs`]).
//! - SIGINT or SIGTERM: no step is started any more, the signal is forwarded to the running
//!   steps (each stops at its next checkpoint and exits 130/143), they are waited for and
//!   the manifest is written. The children run in their own process groups, so a terminal's
//!   Ctrl-C reaches them once, through the scheduler; a second Ctrl-C is forwarded too, which
//!   ends them at once (at their last checkpoint).
//! - SIGKILL of the scheduler: its running steps get SIGKILL too (Linux: `PR_SET_PDEATHSIG`),
//!   so the next invocation never runs a step beside a leftover copy of itself.

use crate::child::{append_log, finished_state, launch};
use crate::first::FirstRuns;
use crate::live_position::logged_step;
use crate::manifest::{MANIFEST_FILE, Manifest, ManifestError, State, now_unix_s};
use crate::plan::{Plan, StepKind};
use crate::progress::{ProgressLine, snapshot};
use crate::status::{Status, StatusError, status};
use mosaud_base::dir_lock::{DirLock, DirLockError};
use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How to run a plan locally.
#[derive(Debug, Clone)]
pub struct LocalOptions {
    /// The `mosaud` binary.
    pub mosaud: PathBuf,
    /// Steps run at once.
    pub jobs: usize,
    /// Cores the thread budget may use (`std::thread::available_parallelism`).
    pub cores: usize,
    /// Where the commands run; relative paths of the plan are taken from here.
    pub workdir: PathBuf,
    /// Draw the progress line (stderr).
    pub progress: bool,
    /// How often children and files are looked at.
    pub poll: Duration,
    /// Online runs that start before the others, in this order (after interrupted runs).
    pub first: FirstRuns,
}

impl LocalOptions {
    /// `jobs` at a time in the current directory, with the machine's cores, progress shown.
    pub fn new(mosaud: impl Into<PathBuf>, jobs: usize) -> Self {
        Self {
            mosaud: mosaud.into(),
            jobs,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            workdir: PathBuf::from("."),
            progress: true,
            poll: Duration::from_millis(100),
            first: FirstRuns::default(),
        }
    }
}

/// What an invocation ended with.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Summary {
    /// Steps done before this invocation (skipped).
    pub skipped: Vec<String>,
    /// Steps run to completion now.
    pub completed: Vec<String>,
    pub failed: Vec<String>,
    pub blocked: Vec<String>,
    /// Steps not started or stopped because of a signal.
    pub left: Vec<String>,
    /// A signal stopped the invocation.
    pub interrupted: bool,
}

/// Why a plan could not be run.
#[derive(Debug, thiserror::Error)]
pub enum LocalError {
    #[error(
        "--jobs {jobs} × --threads {threads} = {} threads, more than the {cores} cores here: lower --jobs or --threads",
        jobs * threads
    )]
    Oversubscribed { jobs: usize, threads: usize, cores: usize },
    #[error("--jobs must be at least 1")]
    NoJobs,
    #[error(transparent)]
    Status(#[from] StatusError),
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Busy(#[from] DirLockError),
}

/// Refuses `jobs` steps of `threads` threads each on `cores` cores when they would not fit.
pub fn check_thread_budget(jobs: usize, threads: usize, cores: usize) -> Result<(), LocalError> {
    if jobs == 0 {
        return Err(LocalError::NoJobs);
    }
    if jobs * threads > cores {
        return Err(LocalError::Oversubscribed { jobs, threads, cores });
    }
    Ok(())
}

struct Running {
    index: usize,
    child: Child,
}

/// Runs `plan` as [`LocalOptions`] say; see the module documentation.
pub fn run_local(plan: &Plan, opts: &LocalOptions) -> Result<Summary, LocalError> {
    check_thread_budget(opts.jobs, plan.spec.threads_per_job, opts.cores)?;
    let out = opts.workdir.join(&plan.spec.out);
    // One scheduler per grid folder: a second would start the same steps beside the first's.
    let _lock = DirLock::acquire(&out, "cargo xtask reproduce-figure1")?;
    let manifest_path = out.join(MANIFEST_FILE);
    let old = Manifest::read(&manifest_path)?;
    if let Some(old) = &old {
        old.check_preset(&manifest_path, plan.spec.preset)?;
    }
    let mut manifest = Manifest::resumed(plan, old.as_ref(), &opts.workdir)?;
    let mut summary = Summary::default();
    for (step, rec) in plan.steps.iter().zip(&manifest.steps) {
        if rec.state == State::Done {
            summary.skipped.push(step.id.clone());
        }
    }
    manifest.write(&manifest_path)?;

    let signalled = Arc::new(AtomicBool::new(false));
    let mut handlers = Vec::new();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let id = signal_hook::flag::register(sig, signalled.clone())
            .map_err(|source| LocalError::Io { path: "signal handler".into(), source })?;
        handlers.push(id);
    }
    let result = schedule(plan, opts, &mut manifest, &manifest_path, &signalled, &mut summary);
    for id in handlers {
        signal_hook::low_level::unregister(id);
    }
    result?;
    for (step, rec) in plan.steps.iter().zip(&manifest.steps) {
        let id = step.id.clone();
        match &rec.state {
            State::Done if !summary.skipped.contains(&id) => summary.completed.push(id),
            State::Done => {}
            State::Failed { .. } => summary.failed.push(id),
            State::Blocked { .. } => summary.blocked.push(id),
            State::NotStarted | State::Running | State::Interrupted { .. } => summary.left.push(id),
        }
    }
    Ok(summary)
}

/// The scheduling loop: launches, waits, forwards signals, updates the manifest.
fn schedule(
    plan: &Plan,
    opts: &LocalOptions,
    manifest: &mut Manifest,
    manifest_path: &Path,
    signalled: &AtomicBool,
    summary: &mut Summary,
) -> Result<(), LocalError> {
    let mut line = ProgressLine::new(plan.steps.len(), opts.progress);
    let mut running: Vec<Running> = Vec::new();
    let mut stopping = false;
    let mut last_look = Instant::now() - Duration::from_secs(60);
    let mut last_write = Instant::now();
    loop {
        if signalled.swap(false, Ordering::SeqCst) {
            if !stopping {
                line.println("stop requested: starting no more steps, waiting for the running ones to checkpoint");
            }
            stopping = true;
            summary.interrupted = true;
            for r in &running {
                // SAFETY: kill(2) with the pid of a child that has not been reaped yet.
                unsafe { libc::kill(r.child.id() as libc::pid_t, libc::SIGINT) };
            }
        }
        let mut changed = block_dependents(plan, manifest);
        while !stopping && running.len() < opts.jobs {
            let Some(i) = next_ready(plan, manifest, &opts.first) else { break };
            let step = &plan.steps[i];
            let rec = &mut manifest.steps[i];
            rec.started_unix_s = Some(now_unix_s());
            rec.finished_unix_s = None;
            match launch(step, &rec.log, opts) {
                Ok(child) => {
                    rec.state = State::Running;
                    let how = match rec.progress {
                        Status::Partial { at, total } => format!("resuming at {at}/{total}"),
                        _ => "new".into(),
                    };
                    line.println(&format!("started  {} ({how})", step.id));
                    running.push(Running { index: i, child });
                }
                Err(detail) => {
                    line.println(&format!("FAILED   {}: {detail}", step.id));
                    rec.state = State::Failed { exit_code: None, detail };
                }
            }
            changed = true;
        }
        let mut k = 0;
        while k < running.len() {
            let exited =
                running[k].child.try_wait().map_err(|source| LocalError::Io { path: opts.mosaud.clone(), source })?;
            let Some(exit) = exited else {
                k += 1;
                continue;
            };
            let r = running.swap_remove(k);
            let step = &plan.steps[r.index];
            let rec = &mut manifest.steps[r.index];
            rec.finished_unix_s = Some(now_unix_s());
            rec.state = finished_state(step, exit, &opts.workdir, &mut rec.progress);
            append_log(&opts.workdir.join(&rec.log), &format!("==== {} {exit}\n", now_unix_s()));
            let detail = match &rec.state {
                State::Failed { detail, .. } => format!(": {detail}"),
                _ => String::new(),
            };
            line.println(&format!("{:<8} {}{detail} (log: {})", verb(&rec.state), step.id, rec.log.display()));
            changed = true;
        }
        if changed || last_look.elapsed() >= Duration::from_secs(2) {
            let positions = look_at_running(plan, manifest, &running, &opts.workdir);
            line.update(&snapshot(plan, manifest, positions));
            if changed || last_write.elapsed() >= Duration::from_secs(30) {
                manifest.write(manifest_path)?;
                last_write = Instant::now();
            }
            last_look = Instant::now();
        }
        if running.is_empty() && (stopping || next_ready(plan, manifest, &opts.first).is_none()) {
            break;
        }
        std::thread::sleep(opts.poll);
    }
    block_dependents(plan, manifest);
    manifest.write(manifest_path)?;
    line.finish();
    Ok(())
}

/// The ready step to start next: a step not yet run whose dependencies are all done, taking
/// preparation steps (data, pretraining, labels, dynamics) before online runs, since each
/// unblocks several runs; within each, steps with a checkpoint (interrupted in an earlier
/// invocation) first, so that work already half done is finished before new work starts;
/// then by `first`'s rank (the `--first` runs, in their order); then by seed, so that every
/// dataset × method has its first seed (a whole, if thin, figure) before any has its second;
/// plan order breaks ties.
fn next_ready(plan: &Plan, m: &Manifest, first: &FirstRuns) -> Option<usize> {
    plan.steps
        .iter()
        .enumerate()
        .filter(|(i, s)| {
            matches!(m.steps[*i].state, State::NotStarted)
                && s.deps.iter().all(|d| m.record(d).is_some_and(|r| r.state == State::Done))
        })
        .min_by_key(|(i, s)| {
            let online = s.kind == StepKind::Online;
            let fresh = !matches!(m.steps[*i].progress, Status::Partial { .. });
            let rank = if online { first.rank(s) } else { 0 };
            (online, fresh, rank, if online { s.seed } else { None }, *i)
        })
        .map(|(i, _)| i)
}

/// Marks every not-started step with a failed or blocked dependency as blocked; whether
/// anything changed.
fn block_dependents(plan: &Plan, m: &mut Manifest) -> bool {
    let mut changed = false;
    for (i, s) in plan.steps.iter().enumerate() {
        if m.steps[i].state != State::NotStarted {
            continue;
        }
        let by = s.deps.iter().find_map(|d| match &m.record(d)?.state {
            State::Failed { .. } => Some(d.clone()),
            State::Blocked { by } => Some(by.clone()),
            _ => None,
        });
        if let Some(by) = by {
            m.steps[i].state = State::Blocked { by };
            changed = true;
        }
    }
    changed
}

/// Reads the files of the running steps that report a position (pretraining, online).
fn look_at_running(plan: &Plan, m: &mut Manifest, running: &[Running], workdir: &Path) -> Vec<(String, u64, u64)> {
    let mut out = Vec::new();
    for r in running {
        let step = &plan.steps[r.index];
        if !matches!(step.kind, StepKind::Pretrain | StepKind::Online) {
            continue;
        }
        if let Ok(s) = status(&step.done_when, workdir) {
            m.steps[r.index].progress = s;
            if let Status::Partial { at, total } = s {
                // The checkpoint is where it resumes; its log says how far it is now.
                let logged = logged_step(&step.done_when, workdir).unwrap_or(at);
                out.push((step.id.clone(), logged.clamp(at, total), total));
            }
        }
    }
    out
}

fn verb(s: &State) -> &'static str {
    match s {
        State::Done => "done",
        State::Interrupted { .. } => "stopped",
        _ => "FAILED",
    }
}
