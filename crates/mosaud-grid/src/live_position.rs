//! Where a running step is between its checkpoints, for the progress line only: the step
//! column of the last row of its `metrics.csv` (an online run logs a row every
//! `online.log_every` skill steps, a pretraining every `pretrain.log_every` steps, both far
//! more often than they checkpoint). Whether a step is done and where it resumes stay
//! [`crate::status`]'s, read from the checkpoints: a row after the last checkpoint is work
//! that an interruption would redo.

use crate::plan::DoneWhen;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The log both `mosaud pretrain` and `mosaud train` write, first column the step
/// (pretraining steps, env steps).
const METRICS_FILE: &str = "metrics.csv";
/// Bytes read from the end of the file: several rows of either log.
const TAIL_BYTES: u64 = 4096;

/// The step of the last complete row of the step's `metrics.csv`, or `None` for a step that
/// logs none, a missing or unreadable file, or one with no complete row yet.
pub fn logged_step(done: &DoneWhen, workdir: &Path) -> Option<u64> {
    let path = metrics_path(done)?;
    last_row_step(&workdir.join(path))
}

/// `<pretrain dir>/metrics.csv` (the skill checkpoint is `<pretrain dir>/checkpoint`) and
/// `<run dir>/metrics.csv`.
fn metrics_path(done: &DoneWhen) -> Option<PathBuf> {
    match done {
        DoneWhen::SkillSteps { dir, .. } => Some(dir.parent()?.join(METRICS_FILE)),
        DoneWhen::OnlineRun { run_dir, .. } => Some(run_dir.join(METRICS_FILE)),
        DoneWhen::FileExists { .. } | DoneWhen::Labels { .. } | DoneWhen::Dynamics { .. } => None,
    }
}

/// The first field of the last newline-terminated line of the file, as a step number (the
/// header and a row being written have none).
fn last_row_step(path: &Path) -> Option<u64> {
    let mut file = std::fs::File::open(path).ok()?;
    let len = file.metadata().ok()?.len();
    file.seek(SeekFrom::Start(len.saturating_sub(TAIL_BYTES))).ok()?;
    let mut tail = Vec::new();
    file.read_to_end(&mut tail).ok()?;
    let complete = &tail[..tail.iter().rposition(|&b| b == b'\n')?];
    let last_line = complete.rsplit(|&b| b == b'\n').next()?;
    let first_field = last_line.split(|&b| b == b',').next()?;
    std::str::from_utf8(first_field).ok()?.trim().parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn online(run_dir: &Path) -> DoneWhen {
        DoneWhen::OnlineRun { run_dir: run_dir.to_path_buf(), max_env_steps: 60_000 }
    }

    #[test]
    fn reads_the_last_complete_row_of_an_online_run() {
        let dir = tempfile::tempdir().unwrap();
        let rows =
            "env_step,skill_step,name,value\n400,100,training/critic_loss,1.5\n800,200,training/critic_loss,1.2\n";
        let run = dir.path().join("run");
        std::fs::create_dir(&run).unwrap();
        std::fs::write(run.join(METRICS_FILE), rows).unwrap();
        assert_eq!(logged_step(&online(Path::new("run")), dir.path()), Some(800));
        std::fs::write(run.join(METRICS_FILE), format!("{rows}1200,300,training/cri")).unwrap();
        assert_eq!(logged_step(&online(Path::new("run")), dir.path()), Some(800), "a row being written is not read");
    }

    #[test]
    fn reads_a_pretraining_log_beside_its_checkpoint_folder() {
        let dir = tempfile::tempdir().unwrap();
        let pretrain = dir.path().join("pretrain-seed1");
        std::fs::create_dir(&pretrain).unwrap();
        std::fs::write(pretrain.join(METRICS_FILE), "step,train_loss\n0,NaN\n500,-3.25\n").unwrap();
        let done = DoneWhen::SkillSteps { dir: PathBuf::from("pretrain-seed1/checkpoint"), steps: 25_000 };
        assert_eq!(logged_step(&done, dir.path()), Some(500));
    }

    #[test]
    fn reads_only_the_tail_of_a_long_log() {
        let dir = tempfile::tempdir().unwrap();
        let mut rows = String::from("env_step,skill_step,name,value\n");
        for k in 1..=5_000u64 {
            rows.push_str(&format!("{},{k},training/actor_loss,-0.5\n", 4 * k));
        }
        assert!(rows.len() as u64 > 20 * TAIL_BYTES);
        std::fs::write(dir.path().join(METRICS_FILE), rows).unwrap();
        assert_eq!(last_row_step(&dir.path().join(METRICS_FILE)), Some(20_000));
    }

    #[test]
    fn has_no_position_without_a_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(METRICS_FILE);
        assert_eq!(last_row_step(&path), None, "missing file");
        std::fs::write(&path, "").unwrap();
        assert_eq!(last_row_step(&path), None, "empty file");
        std::fs::write(&path, "env_step,skill_step,name,value\n").unwrap();
        assert_eq!(last_row_step(&path), None, "header only");
        let labels = DoneWhen::Labels { checkpoint_dir: PathBuf::from("pretrain-seed1/checkpoint") };
        assert_eq!(logged_step(&labels, dir.path()), None, "a step without a log");
    }
}
