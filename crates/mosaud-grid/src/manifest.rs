//! `<out>/manifest.json`: every step of the grid with its command, dependencies, state,
//! progress, log file, config fingerprint and timestamps. Rewritten atomically
//! ([`mosaud_base::atomic`]) on every change, so a reader (a person, `mosaud figure`, a cluster
//! collect step) never sees half a file.

use crate::grid::{Dataset, GridSpec, Preset};
use crate::plan::{DoneWhen, Plan, Step, StepKind};
use crate::status::{Status, StatusError, status};
use mosaud_base::hash::Hasher;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Version tag of the manifest layout.
pub const FORMAT: &str = "mosaud-grid/1";
/// File name of the manifest inside the grid's output folder.
pub const MANIFEST_FILE: &str = "manifest.json";

/// What happened to a step in the last invocation that touched it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum State {
    NotStarted,
    Running,
    Done,
    /// Stopped by SIGINT/SIGTERM (exit 130 or 143: `mosaud train` at a checkpoint; other
    /// commands end on the signal, `exit_code` 128 + signal); the next invocation resumes it.
    Interrupted {
        exit_code: i32,
    },
    /// Exited with an error (`exit_code` is absent when a signal killed it or it did not
    /// start); the log says why. Its dependents are blocked.
    Failed {
        exit_code: Option<i32>,
        detail: String,
    },
    /// Not run because the step `by` (or one of its own dependencies) failed.
    Blocked {
        by: String,
    },
}

/// One step in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub id: String,
    pub kind: StepKind,
    pub dataset: Dataset,
    /// The method (online steps).
    pub method: Option<String>,
    /// The online seed (online steps) or the pretraining seed.
    pub seed: Option<u64>,
    pub argv: Vec<String>,
    pub env: Vec<(String, String)>,
    pub deps: Vec<String>,
    #[serde(flatten)]
    pub state: State,
    /// What the files said when last looked at.
    pub progress: Status,
    /// The files that say the step is done (an online run's folder: `run_dir`).
    pub done_when: DoneWhen,
    /// Where the command's stdout and stderr are appended.
    pub log: PathBuf,
    /// SHA-256 over the command, its environment, its generated inputs and the run config
    /// with its `extends` chain; absent when the config cannot be read.
    pub fingerprint: Option<String>,
    /// Unix seconds of the last start and end in this grid.
    pub started_unix_s: Option<u64>,
    pub finished_unix_s: Option<u64>,
}

/// The whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub spec: GridSpec,
    pub updated_unix_s: u64,
    pub steps: Vec<StepRecord>,
}

/// A manifest that cannot be read or written; names the file.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("{}: {detail}", path.display())]
    Invalid { path: PathBuf, detail: String },
    #[error(transparent)]
    Write(#[from] mosaud_base::CheckpointError),
}

/// Unix seconds now.
pub fn now_unix_s() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// The log file of a step: `<out>/logs/<id>.log`.
pub fn log_path(out: &Path, id: &str) -> PathBuf {
    out.join("logs").join(format!("{id}.log"))
}

impl Manifest {
    /// Every step of `plan`, not started, with its fingerprint (config files read from
    /// `workdir`).
    pub fn new(plan: &Plan, workdir: &Path) -> Self {
        let steps = plan
            .steps
            .iter()
            .map(|s| StepRecord {
                id: s.id.clone(),
                kind: s.kind,
                dataset: s.dataset,
                method: s.method.clone(),
                seed: s.seed,
                argv: s.argv.clone(),
                env: s.env.clone(),
                deps: s.deps.clone(),
                state: State::NotStarted,
                progress: Status::NotStarted,
                done_when: s.done_when.clone(),
                log: log_path(&plan.spec.out, &s.id),
                fingerprint: fingerprint(s, workdir),
                started_unix_s: None,
                finished_unix_s: None,
            })
            .collect();
        Self { format: FORMAT.into(), spec: plan.spec.clone(), updated_unix_s: now_unix_s(), steps }
    }

    /// The manifest a new invocation of `plan` starts from: each step's progress from its
    /// files (`done` when they say so) and its last start and end times from `old`, the
    /// folder's previous manifest; then `old`'s steps of other specs
    /// ([`Self::keep_other_specs`]).
    pub fn resumed(plan: &Plan, old: Option<&Manifest>, workdir: &Path) -> Result<Self, StatusError> {
        let mut m = Self::new(plan, workdir);
        for (step, rec) in plan.steps.iter().zip(m.steps.iter_mut()) {
            rec.progress = status(&step.done_when, workdir)?;
            if let Some(o) = old.and_then(|o| o.record(&step.id)) {
                (rec.started_unix_s, rec.finished_unix_s) = (o.started_unix_s, o.finished_unix_s);
            }
            if rec.progress.is_done() {
                rec.state = State::Done;
            }
        }
        if let Some(old) = old {
            m.keep_other_specs(old, workdir);
        }
        Ok(m)
    }

    /// Appends the records of `old` (the folder's previous manifest) whose steps this
    /// manifest lacks, after its own: a grid run into the folder with another spec (other
    /// methods, datasets or seeds) stays listed, so that `mosaud figure` still expects its
    /// runs. Their progress is re-read from the files (kept as it was when they cannot be
    /// read). A record whose files say done becomes `done`, and a `running` one (its scheduler
    /// was killed) `not_started`: no local scheduler runs it now, since the caller holds the
    /// folder's lock, and on Slurm the states its tasks wrote are merged in afterwards. The
    /// plan's steps keep their indices: they come first.
    pub fn keep_other_specs(&mut self, old: &Manifest, workdir: &Path) {
        let others: Vec<StepRecord> = old.steps.iter().filter(|o| self.record(&o.id).is_none()).cloned().collect();
        for mut rec in others {
            if let Ok(progress) = status(&rec.done_when, workdir) {
                rec.progress = progress;
            }
            if rec.progress.is_done() {
                rec.state = State::Done;
            } else if rec.state == State::Running {
                rec.state = State::NotStarted;
            }
            self.steps.push(rec);
        }
    }

    /// The record of step `id`.
    pub fn record_mut(&mut self, id: &str) -> Option<&mut StepRecord> {
        self.steps.iter_mut().find(|r| r.id == id)
    }

    /// The record of step `id`.
    pub fn record(&self, id: &str) -> Option<&StepRecord> {
        self.steps.iter().find(|r| r.id == id)
    }

    /// Writes the manifest to `path` atomically.
    pub fn write(&mut self, path: &Path) -> Result<(), ManifestError> {
        self.updated_unix_s = now_unix_s();
        let json = serde_json::to_vec_pretty(self).expect("the manifest serialises");
        mosaud_base::atomic::atomic_write(path, &json)?;
        Ok(())
    }

    /// Reads the manifest at `path`, or `None` when there is none.
    pub fn read(path: &Path) -> Result<Option<Self>, ManifestError> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(ManifestError::Invalid { path: path.into(), detail: format!("cannot be read: {e}") }),
        };
        let m: Manifest = serde_json::from_slice(&bytes).map_err(|e| ManifestError::Invalid {
            path: path.into(),
            detail: format!("not a grid manifest ({e}); delete it to start a new one"),
        })?;
        if m.format != FORMAT {
            return Err(ManifestError::Invalid {
                path: path.into(),
                detail: format!("format `{}`, this build writes `{FORMAT}`", m.format),
            });
        }
        Ok(Some(m))
    }

    /// Refuses to run a grid of `preset` into a folder whose manifest was written for another
    /// preset: the data and checkpoints there are of another size (the smoke preset's tiny
    /// datasets would count as done).
    pub fn check_preset(&self, path: &Path, preset: Preset) -> Result<(), ManifestError> {
        if self.spec.preset == preset {
            return Ok(());
        }
        Err(ManifestError::Invalid {
            path: path.into(),
            detail: format!(
                "this folder holds a `{}` grid, not `{preset}`: choose another --out (or delete the folder)",
                self.spec.preset
            ),
        })
    }
}

/// The fingerprint of a step: SHA-256 over its arguments, environment, generated inputs and
/// the bytes of its run config and of every file it `extends` (inputs count as written).
/// `None` when a config file of the chain cannot be read.
pub fn fingerprint(step: &Step, workdir: &Path) -> Option<String> {
    let mut h = Hasher::new();
    let mut part = |label: &str, bytes: &[u8]| {
        h.update(label.as_bytes());
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    for a in &step.argv {
        part("arg", a.as_bytes());
    }
    for (k, v) in &step.env {
        part("env", format!("{k}={v}").as_bytes());
    }
    for f in &step.inputs {
        part("input", f.path.display().to_string().as_bytes());
        part("contents", f.contents.as_bytes());
    }
    let mut next = step.config.clone();
    let mut depth = 0;
    while let Some(path) = next.take() {
        depth += 1;
        if depth > 16 {
            return None;
        }
        let text = match step.inputs.iter().find(|f| f.path == path) {
            Some(f) => f.contents.clone(),
            None => std::fs::read_to_string(workdir.join(&path)).ok()?,
        };
        part("config", text.as_bytes());
        let table: toml::Table = toml::from_str(&text).ok()?;
        if let Some(toml::Value::String(base)) = table.get("extends") {
            next = Some(path.parent().unwrap_or(Path::new("")).join(base));
        }
    }
    Some(h.finish_hex())
}
