//! Whether a step is done, read from the files its command writes (nothing is run): the
//! dataset file, the skill checkpoint's `checkpoint.json` (`step`), the label cache, the
//! dynamics checkpoint's `dynamics.json` (`skills_fingerprint`) and the online run's
//! `checkpoint/checkpoint.json` (`env_step`). The rules are those of the commands
//! themselves: `mosaud train` pretrains skills with fewer than the preset's steps, and an
//! online run is finished once `env_step > max_env_steps` (`OnlineRun::finished`). An online
//! run without a checkpoint whose finished curve was adopted from a record
//! ([`crate::adopt`]: `adopted.json`) is done as well.

use crate::plan::DoneWhen;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the metadata file of skill and online checkpoints.
pub const CHECKPOINT_JSON: &str = "checkpoint.json";
/// Name of the metadata file of the dynamics checkpoint.
pub const DYNAMICS_JSON: &str = "dynamics.json";

/// How far a step got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Status {
    /// Nothing usable there (or outputs of other inputs, which the step replaces).
    NotStarted,
    /// A checkpoint at `at` of `total` (pretraining steps, env steps); running the step again
    /// resumes it.
    Partial {
        at: u64,
        total: u64,
    },
    Done,
}

impl Status {
    pub fn is_done(self) -> bool {
        self == Status::Done
    }
}

/// `not started`, `at 300/1200`, `done`.
impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::NotStarted => f.write_str("not started"),
            Status::Partial { at, total } => write!(f, "at {at}/{total}"),
            Status::Done => f.write_str("done"),
        }
    }
}

/// A file that exists but cannot be read or is not what its name says.
#[derive(Debug, thiserror::Error)]
#[error("{}: {detail}", path.display())]
pub struct StatusError {
    pub path: PathBuf,
    pub detail: String,
}

/// The status of a step whose outputs `done` describes; relative paths are taken from
/// `workdir` (where the commands run).
pub fn status(done: &DoneWhen, workdir: &Path) -> Result<Status, StatusError> {
    let at = |p: &Path| workdir.join(p);
    match done {
        DoneWhen::FileExists { path } => Ok(if at(path).is_file() { Status::Done } else { Status::NotStarted }),
        DoneWhen::SkillSteps { dir, steps } => {
            let Some(meta) = read_json(&at(dir).join(CHECKPOINT_JSON))? else { return Ok(Status::NotStarted) };
            let step = meta.u64("step")?;
            Ok(if step >= *steps { Status::Done } else { Status::Partial { at: step, total: *steps } })
        }
        DoneWhen::Labels { checkpoint_dir } => labels(&at(checkpoint_dir)),
        DoneWhen::Dynamics { dir, skills_dir } => {
            let Some(meta) = read_json(&at(dir).join(DYNAMICS_JSON))? else { return Ok(Status::NotStarted) };
            let trained_on = meta.str("skills_fingerprint")?;
            let Some(skills) = read_json(&at(skills_dir).join(CHECKPOINT_JSON))? else {
                return Ok(Status::NotStarted);
            };
            // A model of other skills (the skills were pretrained anew) is trained again.
            Ok(if skills.str("weights_sha256")? == trained_on { Status::Done } else { Status::NotStarted })
        }
        DoneWhen::OnlineRun { run_dir, max_env_steps } => {
            let path = at(run_dir).join("checkpoint").join(CHECKPOINT_JSON);
            let Some(meta) = read_json(&path)? else {
                // A finished curve adopted from a record (crate::adopt) has no checkpoint.
                let adopted = at(run_dir).join(crate::adopt::ADOPTED_JSON).is_file();
                return Ok(if adopted { Status::Done } else { Status::NotStarted });
            };
            let env_step = meta.u64("env_step")?;
            Ok(if env_step > *max_env_steps {
                Status::Done
            } else {
                Status::Partial { at: env_step, total: *max_env_steps }
            })
        }
    }
}

/// Done when `<checkpoint>/labels/` holds a `labels-*.safetensors` file written no earlier
/// than the skill checkpoint's metadata (a cache of older weights has another name and stays).
fn labels(checkpoint_dir: &Path) -> Result<Status, StatusError> {
    let meta = checkpoint_dir.join(CHECKPOINT_JSON);
    let Ok(since) = std::fs::metadata(&meta).and_then(|m| m.modified()) else { return Ok(Status::NotStarted) };
    let dir = checkpoint_dir.join("labels");
    let Ok(entries) = std::fs::read_dir(&dir) else { return Ok(Status::NotStarted) };
    let fresh = entries.flatten().any(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        name.starts_with("labels-")
            && name.ends_with(".safetensors")
            && e.metadata().and_then(|m| m.modified()).is_ok_and(|t| t >= since)
    });
    Ok(if fresh { Status::Done } else { Status::NotStarted })
}

/// A parsed JSON file, for field errors that name it.
pub(crate) struct Json {
    path: PathBuf,
    pub(crate) value: serde_json::Value,
}

impl Json {
    fn field(&self, key: &str) -> Result<&serde_json::Value, StatusError> {
        self.value.get(key).ok_or_else(|| StatusError { path: self.path.clone(), detail: format!("no `{key}` field") })
    }

    fn u64(&self, key: &str) -> Result<u64, StatusError> {
        self.field(key)?.as_u64().ok_or_else(|| StatusError {
            path: self.path.clone(),
            detail: format!("`{key}` is not a non-negative integer"),
        })
    }

    pub(crate) fn str(&self, key: &str) -> Result<&str, StatusError> {
        let path = &self.path;
        self.field(key)?
            .as_str()
            .ok_or_else(|| StatusError { path: path.clone(), detail: format!("`{key}` is not a string") })
    }
}

/// The file parsed as a JSON object, or `None` when it does not exist.
pub(crate) fn read_json(path: &Path) -> Result<Option<Json>, StatusError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(StatusError { path: path.to_path_buf(), detail: format!("cannot be read: {e}") }),
    };
    let value: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| StatusError {
        path: path.to_path_buf(),
        detail: format!("not valid JSON ({e}); delete it (or its run folder) to redo the step"),
    })?;
    if !value.is_object() {
        return Err(StatusError { path: path.to_path_buf(), detail: "not a JSON object".into() });
    }
    Ok(Some(Json { path: path.to_path_buf(), value }))
}
