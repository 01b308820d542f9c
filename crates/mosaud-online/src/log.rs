//! The run's logs: `metrics.csv` (long format, `env_step,skill_step,name,value`: every
//! metric under its namespace), `eval.csv` (one row per evaluation) and the same scalars as
//! TensorBoard event files in `tensorboard/` (x = env step); wall times go to `perf.csv`. The CSV files are deterministic
//! (no timings), so a resumed run writes exactly the rows an uninterrupted one does; on
//! resume their rows after the checkpoint are dropped (evaluation videos, `online.video_every`,
//! go into the event file as animated GIF images). TensorBoard files are append-only: a
//! resumed run starts a new one, and TensorBoard shows the newest value of a repeated step.

use crate::eval::EvalOutcome;
use mosaud_core::atomic::rewrite_rows;
use mosaud_core::dir_lock::DirLock;
use mosaud_core::{CheckpointError, Metrics};
use mosaud_env::KitchenTask;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use syntaxdot_summary::SummaryWriter;

pub const METRICS_FILE: &str = "metrics.csv";
pub const EVAL_FILE: &str = "eval.csv";
/// Wall times (`perf/*`), same layout as `metrics.csv`; not deterministic.
pub const PERF_FILE: &str = "perf.csv";
const METRICS_HEADER: &str = "env_step,skill_step,name,value";

pub const TENSORBOARD_DIR: &str = "tensorboard";

/// Appends to the run folder's logs.
pub struct RunLog {
    dir: PathBuf,
    /// Unbuffered, so every event is in the file once written (the crate has no flush).
    tensorboard: SummaryWriter<File>,
    /// The same file (a shared offset), for the image events the crate cannot write.
    tensorboard_raw: File,
    /// The run folder's one-writer lock, held while the run writes.
    _lock: DirLock,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Write { path: path.to_path_buf(), reason: source }
}

impl RunLog {
    /// Opens the log of `dir`, whose `lock` the caller holds; keeps the rows up to
    /// `skill_step` (0: a fresh run, empty files).
    pub fn open(dir: &Path, skill_step: u64, lock: DirLock) -> Result<Self, CheckpointError> {
        for (file, header) in
            [(METRICS_FILE, METRICS_HEADER), (PERF_FILE, METRICS_HEADER), (EVAL_FILE, eval_header().as_str())]
        {
            // Complete rows (a killed run may leave half a line) at or before the step.
            let columns = header.split(',').count();
            let step_of = |l: &str| l.split(',').nth(1).and_then(|s| s.parse::<u64>().ok());
            rewrite_rows(&dir.join(file), header, |l| {
                skill_step > 0 && l.split(',').count() == columns && step_of(l).is_some_and(|s| s <= skill_step)
            })?;
        }
        // TensorBoard reads every `*.tfevents.*` file of the folder; one per session.
        let tb_dir = dir.join(TENSORBOARD_DIR);
        std::fs::create_dir_all(&tb_dir).map_err(io_err(&tb_dir))?;
        let stamp = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros());
        let path = tb_dir.join(format!("events.out.tfevents.{stamp}.mosaud"));
        let file = File::create(&path).map_err(io_err(&path))?;
        let tensorboard_raw = file.try_clone().map_err(io_err(&path))?;
        let tensorboard = SummaryWriter::new(file).map_err(io_err(&path))?;
        Ok(Self { dir: dir.to_path_buf(), tensorboard, tensorboard_raw, _lock: lock })
    }

    /// The return of the last row of `eval.csv` (`None` before the first evaluation): what a
    /// resumed run's progress line shows until it evaluates again.
    pub fn last_eval_return(&self) -> Option<f64> {
        let text = std::fs::read_to_string(self.dir.join(EVAL_FILE)).ok()?;
        text.lines().skip(1).last()?.split(',').nth(2)?.parse().ok()
    }

    fn append(&self, file: &str, text: &str) -> Result<(), CheckpointError> {
        let path = self.dir.join(file);
        let err = io_err(&path);
        let mut f = OpenOptions::new().append(true).open(&path).map_err(&err)?;
        f.write_all(text.as_bytes()).map_err(&err)
    }

    /// One row per metric, and each as a TensorBoard scalar.
    pub fn metrics(&mut self, env_step: u64, skill_step: u64, m: &Metrics) -> Result<(), CheckpointError> {
        self.rows(METRICS_FILE, env_step, skill_step, m)
    }

    /// Wall-time metrics (`perf/*`) into `perf.csv` and TensorBoard.
    pub fn perf(&mut self, env_step: u64, skill_step: u64, m: &Metrics) -> Result<(), CheckpointError> {
        self.rows(PERF_FILE, env_step, skill_step, m)
    }

    fn rows(&mut self, file: &str, env_step: u64, skill_step: u64, m: &Metrics) -> Result<(), CheckpointError> {
        let text: String = m.iter().map(|(k, v)| format!("{env_step},{skill_step},{k},{v}\n")).collect();
        self.append(file, &text)?;
        let tb = self.dir.join(TENSORBOARD_DIR);
        for (k, v) in m.iter() {
            self.tensorboard.write_scalar(k.as_str(), env_step as i64, *v as f32).map_err(io_err(&tb))?;
        }
        Ok(())
    }

    /// An animated GIF (`width`×`height`) as the TensorBoard image `tag` at `env_step`.
    pub fn image(
        &mut self,
        tag: &str,
        env_step: u64,
        width: u32,
        height: u32,
        gif: &[u8],
    ) -> Result<(), CheckpointError> {
        let record = mosaud_render::tensorboard::image_record(tag, env_step as i64, width, height, gif);
        let tb = self.dir.join(TENSORBOARD_DIR);
        self.tensorboard_raw.write_all(&record).map_err(io_err(&tb))
    }

    /// One evaluation row (and its metrics in `metrics.csv`), taken at `env_step`.
    pub fn eval(&mut self, env_step: u64, skill_step: u64, e: &EvalOutcome) -> Result<(), CheckpointError> {
        let rates: Vec<String> = KitchenTask::ALL
            .iter()
            .map(|t| e.task_rates.iter().find(|(x, _)| x == t).map_or(String::new(), |(_, r)| r.to_string()))
            .collect();
        self.append(EVAL_FILE, &format!("{env_step},{skill_step},{},{}\n", e.mean_return, rates.join(",")))?;
        self.metrics(env_step, skill_step, &e.metrics())
    }
}

/// `env_step,skill_step,return` and each task's completion rate (empty for non-targets).
fn eval_header() -> String {
    let tasks: Vec<String> = KitchenTask::ALL.iter().map(|t| t.name().replace(' ', "_")).collect();
    format!("env_step,skill_step,return,{}", tasks.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_log_knows_the_last_kept_evaluation() {
        let dir = tempfile::tempdir().unwrap();
        let lock = || DirLock::acquire(dir.path(), "the test run").unwrap();
        let fresh = RunLog::open(dir.path(), 0, lock()).unwrap();
        assert_eq!(fresh.last_eval_return(), None, "a fresh run has not evaluated");
        drop(fresh);
        // Evaluations at skill steps 1, 1251 and 2501; the checkpoint is at 2000, so the last
        // row is dropped and 1251's is the one a resume shows.
        let pad = ",".repeat(KitchenTask::ALL.len());
        let rows = format!("{}\n0,1,0.1{pad}\n5000,1251,0.7{pad}\n10000,2501,1.2{pad}\n", eval_header());
        std::fs::write(dir.path().join(EVAL_FILE), rows).unwrap();
        let resumed = RunLog::open(dir.path(), 2000, lock()).unwrap();
        assert_eq!(resumed.last_eval_return(), Some(0.7));
    }
}
