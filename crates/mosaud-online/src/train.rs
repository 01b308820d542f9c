//! Driving a run to its end: skill steps, the CSV logs, checkpoints between episodes, a stop
//! request (SIGINT/SIGTERM) honoured at the next episode end, and divergence detection.

use crate::checkpoint::{Provenance, RunCheckpointError, RunMeta};
use crate::log::RunLog;
use crate::run::{Counters, OnlineRun};
use mosaud_core::dir_lock::{DirLock, DirLockError};
use mosaud_core::{CheckpointError, EnvError, Metrics};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Name of the checkpoint folder inside the run folder.
pub const CHECKPOINT_DIR: &str = "checkpoint";

/// Where a diverged run can be continued from.
#[derive(Debug)]
pub struct LastCheckpoint(pub Option<PathBuf>);

impl std::fmt::Display for LastCheckpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(p) => write!(
                f,
                "The last good checkpoint is {} (rerun to continue from it, e.g. with a lower learning rate)",
                p.display()
            ),
            None => write!(f, "No checkpoint was written yet: change the settings and start the run again"),
        }
    }
}

/// Why the run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finish {
    /// `max_env_steps` reached.
    Done,
    /// A stop was requested; the checkpoint of the episode end where it stopped is written.
    Stopped,
}

/// Shown to the progress callback after every skill step.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    pub counters: Counters,
    pub max_env_steps: u64,
    /// The latest `evaluation/return`.
    pub last_eval_return: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Checkpoint(#[from] RunCheckpointError),
    #[error(transparent)]
    Io(#[from] CheckpointError),
    #[error(transparent)]
    Busy(#[from] DirLockError),
    #[error("`online.video_every` records evaluation videos, but {0}")]
    Render(#[from] mosaud_render::RenderError),
    #[error(
        "`{metric}` is {value} at skill step {skill_step} (env step {env_step}): the run diverged and was stopped. {checkpoint}"
    )]
    Diverged { metric: String, value: f64, skill_step: u64, env_step: u64, checkpoint: LastCheckpoint },
}

/// Opens `run_dir` for `run`: takes its one-writer lock (held by the returned log), resumes
/// from its checkpoint when there is one, and opens the logs with the rows up to that point.
pub fn open_run_dir(
    run: &mut OnlineRun,
    run_dir: &Path,
    provenance: &Provenance,
) -> Result<(RunLog, Option<RunMeta>), TrainError> {
    // Before the checkpoint is read: a second `mosaud train` on the folder stops here.
    let lock = DirLock::acquire(run_dir, "mosaud train")?;
    let meta = run.resume(&run_dir.join(CHECKPOINT_DIR), provenance)?;
    let log = RunLog::open(run_dir, meta.as_ref().map_or(0, |m| m.skill_step), lock)?;
    Ok((log, meta))
}

fn first_non_finite(m: &Metrics) -> Option<(String, f64)> {
    m.iter().find(|(_, v)| !v.is_finite()).map(|(k, v)| (k.clone(), *v))
}

/// Runs skill steps until `max_env_steps` or a stop request.
pub fn train(
    run: &mut OnlineRun,
    run_dir: &Path,
    log: &mut RunLog,
    provenance: &Provenance,
    stop: &AtomicBool,
    on_step: &mut dyn FnMut(&Progress),
) -> Result<Finish, TrainError> {
    let ckpt_dir = run_dir.join(CHECKPOINT_DIR);
    let mut last_checkpoint = run.counters().skill_step;
    let mut last_eval_return = log.last_eval_return();
    let log_every = run.config().log_every;
    // Wall time of each part summed over the log window, and the window's start.
    let mut perf = std::collections::BTreeMap::<String, f64>::new();
    let mut window = (std::time::Instant::now(), run.counters());
    // Made before the first step, so that a machine that cannot render says so at once.
    let mut renderer = match run.config().video_every {
        0 => None,
        _ => Some(mosaud_render::KitchenRenderer::new(&mosaud_render::RenderOptions::default())?),
    };
    while !run.finished() {
        let report = run.skill_step()?;
        let c = run.counters();
        for (k, v) in report.perf.iter() {
            *perf.entry(k.clone()).or_default() += v;
        }
        if c.skill_step.is_multiple_of(log_every) {
            let steps = (c.skill_step - window.1.skill_step).max(1) as f64;
            let secs = window.0.elapsed().as_secs_f64();
            let mut m = Metrics::new();
            for (k, v) in std::mem::take(&mut perf) {
                m.insert(k, v / steps);
            }
            m.insert("perf/skill_step_s", secs / steps);
            m.insert("perf/sps", (c.env_step - window.1.env_step) as f64 / secs.max(1e-9));
            log.perf(c.env_step, c.skill_step, &m)?;
            window = (std::time::Instant::now(), c);
        }
        if let Some((metric, value)) = first_non_finite(&report.training) {
            return Err(TrainError::Diverged {
                metric,
                value,
                skill_step: c.skill_step,
                env_step: c.env_step,
                checkpoint: LastCheckpoint(
                    ckpt_dir.join(crate::checkpoint::META_FILE).exists().then(|| ckpt_dir.clone()),
                ),
            });
        }
        if c.skill_step.is_multiple_of(log_every) && !report.training.is_empty() {
            log.metrics(c.env_step, c.skill_step, &report.training)?;
        }
        if let Some(m) = &report.episode {
            log.metrics(c.env_step, c.skill_step, m)?;
        }
        if let Some(e) = &report.eval {
            log.eval(report.eval_env_step, c.skill_step, e)?;
            last_eval_return = Some(e.mean_return);
        }
        if let (Some(v), Some(r)) = (&report.video, renderer.as_mut()) {
            let started = std::time::Instant::now();
            // A video that fails is reported, not fatal: the run goes on.
            if let Err(e) = write_eval_video(r, run_dir, log, report.eval_env_step, v) {
                tracing::warn!(target: "mosaud_online", env_step = report.eval_env_step, "evaluation video not written: {e}");
            }
            *perf.entry("perf/video_s".into()).or_default() += started.elapsed().as_secs_f64();
        }
        on_step(&Progress { counters: c, max_env_steps: run.config().max_env_steps, last_eval_return });
        if run.at_episode_boundary() {
            let stopping = stop.load(Ordering::SeqCst);
            if stopping || c.skill_step - last_checkpoint >= run.config().checkpoint_every {
                run.save_checkpoint(&ckpt_dir, provenance)?;
                last_checkpoint = c.skill_step;
            }
            if stopping {
                return Ok(Finish::Stopped);
            }
        }
    }
    run.save_checkpoint(&ckpt_dir, provenance)?;
    Ok(Finish::Done)
}

/// Draws `video` into `videos/eval-<env step>.gif` and the TensorBoard image
/// `evaluation/video` at `env_step`.
fn write_eval_video(
    renderer: &mut mosaud_render::KitchenRenderer,
    run_dir: &Path,
    log: &mut RunLog,
    env_step: u64,
    video: &crate::video::RecordedEpisode,
) -> Result<(), String> {
    let gif = mosaud_render::gif_bytes(renderer, std::slice::from_ref(&video.shots), 1).map_err(|e| e.to_string())?;
    let path = crate::video::video_path(run_dir, env_step);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    }
    mosaud_core::atomic::atomic_write(&path, &gif).map_err(|e| e.to_string())?;
    let o = renderer.options();
    log.image("evaluation/video", env_step, o.width, o.height, &gif).map_err(|e| e.to_string())
}
