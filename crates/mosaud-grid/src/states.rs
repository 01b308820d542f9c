//! `<out>/states/<step id>.json`: the state of one step as the task that ran it last wrote
//! it, for runners whose steps end on other machines (Slurm array tasks). Each task writes
//! only its own file (temporary file + rename), so concurrent tasks never race on
//! `manifest.json`; [`merge_states`] folds the files into a [`Manifest`] (the one format),
//! which `cargo xtask reproduce-figure1 --dry-run` and `--emit slurm` then write.
//!
//! The Slurm scripts write these files with `printf` (`slurm/lib.sh`): no Rust runs on a
//! compute node.

use crate::manifest::{MANIFEST_FILE, Manifest, ManifestError, State};
use crate::status::status;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Folder of the state files inside the grid's output folder.
pub const STATES_DIR: &str = "states";
/// Version tag of a state file.
pub const STATE_FORMAT: &str = "mosaud-grid-state/1";

/// One state file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateFile {
    pub format: String,
    /// The step id (the file's name without `.json`).
    pub id: String,
    /// `running`, `done`, `failed` (with `exit_code`, `detail`) or `interrupted` (with
    /// `exit_code`), as in the manifest.
    #[serde(flatten)]
    pub state: State,
    /// The last task found the step done and ran nothing; the times are those of the run
    /// that did it (absent when no task of this grid ran it).
    #[serde(default)]
    pub skipped: bool,
    pub started_unix_s: Option<u64>,
    pub finished_unix_s: Option<u64>,
    /// `<array job id>_<array task id>` of the last task.
    #[serde(default)]
    pub slurm_job: Option<String>,
    /// The node the last task ran on.
    #[serde(default)]
    pub host: Option<String>,
}

/// `<out>/states/<id>.json`.
pub fn state_path(out: &Path, id: &str) -> PathBuf {
    out.join(STATES_DIR).join(format!("{id}.json"))
}

/// The state file at `path`, or `None` when there is none.
pub fn read_state(path: &Path) -> Result<Option<StateFile>, ManifestError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(ManifestError::Invalid { path: path.into(), detail: format!("cannot be read: {e}") }),
    };
    let s: StateFile = serde_json::from_slice(&bytes).map_err(|e| ManifestError::Invalid {
        path: path.into(),
        detail: format!("not a step state file ({e}); delete it, the step's files decide"),
    })?;
    if s.format != STATE_FORMAT {
        return Err(ManifestError::Invalid {
            path: path.into(),
            detail: format!("format `{}`, this build reads `{STATE_FORMAT}`", s.format),
        });
    }
    Ok(Some(s))
}

/// Folds the state files under `out` (the grid's output folder as seen from here) into
/// `manifest`: a file replaces a record's state and times when it is at least as recent as
/// the record (by the later of start and end); a step whose files say done stays done
/// (compute `progress` first). Returns how many records a file changed.
pub fn merge_states(manifest: &mut Manifest, out: &Path) -> Result<usize, ManifestError> {
    let mut merged = 0;
    for rec in &mut manifest.steps {
        let Some(file) = read_state(&state_path(out, &rec.id))? else { continue };
        let latest = |a: Option<u64>, b: Option<u64>| a.max(b).unwrap_or(0);
        if latest(file.started_unix_s, file.finished_unix_s) < latest(rec.started_unix_s, rec.finished_unix_s) {
            continue;
        }
        let before = (rec.state.clone(), rec.started_unix_s, rec.finished_unix_s);
        rec.state = file.state;
        if file.started_unix_s.is_some() || file.finished_unix_s.is_some() {
            (rec.started_unix_s, rec.finished_unix_s) = (file.started_unix_s, file.finished_unix_s);
        }
        if rec.progress.is_done() {
            rec.state = State::Done;
        }
        if before != (rec.state.clone(), rec.started_unix_s, rec.finished_unix_s) {
            merged += 1;
        }
    }
    Ok(merged)
}

/// `<out>/manifest.json` brought up to date: each record's progress from its files (relative
/// paths from `workdir`), then the state files folded in; written back when that changed
/// anything. `None` when there is no manifest. Returns how many records a state file changed.
pub fn refresh_manifest(out: &Path, workdir: &Path) -> Result<Option<(Manifest, usize)>, ManifestError> {
    let path = out.join(MANIFEST_FILE);
    let Some(mut m) = Manifest::read(&path)? else { return Ok(None) };
    let before = m.steps.clone();
    for rec in &mut m.steps {
        rec.progress =
            status(&rec.done_when, workdir).map_err(|e| ManifestError::Invalid { path: e.path, detail: e.detail })?;
    }
    let merged = merge_states(&mut m, out)?;
    if m.steps != before {
        m.write(&path)?;
    }
    Ok(Some((m, merged)))
}

/// Whether `out` has a states folder (a grid emitted for Slurm).
pub fn has_states(out: &Path) -> bool {
    out.join(STATES_DIR).is_dir()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shell_layout_parses() {
        let text = r#"{"format": "mosaud-grid-state/1", "id": "data-kitchen-mixed", "state": "failed", "exit_code": 3, "detail": "exited 3", "skipped": false, "started_unix_s": 10, "finished_unix_s": 12, "slurm_job": "7_0", "host": "vm"}"#;
        let s: StateFile = serde_json::from_str(text).unwrap();
        assert_eq!(s.state, State::Failed { exit_code: Some(3), detail: "exited 3".into() });
        let text = r#"{"format": "mosaud-grid-state/1", "id": "x", "state": "done", "skipped": true, "started_unix_s": null, "finished_unix_s": null, "slurm_job": "7_1", "host": "vm"}"#;
        let s: StateFile = serde_json::from_str(text).unwrap();
        assert!(s.skipped && s.state == State::Done && s.started_unix_s.is_none());
        let text = r#"{"format": "mosaud-grid-state/1", "id": "x", "state": "failed", "exit_code": null, "detail": "killed by signal 9", "started_unix_s": 1, "finished_unix_s": 2}"#;
        let s: StateFile = serde_json::from_str(text).unwrap();
        assert_eq!(s.state, State::Failed { exit_code: None, detail: "killed by signal 9".into() });
    }
}
