//! The online runs a grid expects, from its `<out>/manifest.json` (written by `mosaud-grid`,
//! format `mosaud-grid/1`): per online step its dataset, method and seed, the env steps it
//! runs to, and what happened to it (state, exit code, log). Only those fields are read, so
//! the figure does not depend on the grid crate and survives fields added later.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The file name of the manifest in a grid's output folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The manifest layout this reader knows.
pub const FORMAT: &str = "mosaud-grid/1";

/// One online run the grid plans.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpectedRun {
    pub dataset: String,
    pub method: String,
    pub seed: u64,
    /// The env steps the run is done at (`done_when.max_env_steps`).
    pub max_env_steps: Option<u64>,
    /// `not_started`, `running`, `done`, `interrupted`, `failed`, `blocked`.
    pub state: Option<String>,
    /// The failure's detail, the exit code or the step blocking it, when there is one.
    pub detail: Option<String>,
    pub log: Option<PathBuf>,
}

impl ExpectedRun {
    /// Every dataset × method × seed among `seen` (the runs expected without a manifest),
    /// sorted, without a run size or state.
    pub fn every_combination<'a>(seen: impl Iterator<Item = (&'a str, &'a str, u64)>) -> Vec<Self> {
        let (mut datasets, mut methods, mut seeds) = (Vec::new(), Vec::new(), Vec::new());
        for (d, m, s) in seen {
            datasets.push(d);
            methods.push(m);
            seeds.push(s);
        }
        for v in [&mut datasets, &mut methods] {
            v.sort_unstable();
            v.dedup();
        }
        seeds.sort_unstable();
        seeds.dedup();
        let mut out = Vec::new();
        for d in &datasets {
            for m in &methods {
                for &seed in &seeds {
                    let (dataset, method) = (d.to_string(), m.to_string());
                    let (max_env_steps, state, detail, log) = (None, None, None, None);
                    out.push(Self { dataset, method, seed, max_env_steps, state, detail, log });
                }
            }
        }
        out
    }

    /// `running`, `failed (exit 1: …; log: logs/….log)`, `blocked by pretrain-…`.
    pub fn describe_state(&self) -> Option<String> {
        let state = self.state.as_deref()?.replace('_', " ");
        let mut extra: Vec<String> = self.detail.iter().cloned().collect();
        if matches!(self.state.as_deref(), Some("failed" | "interrupted"))
            && let Some(log) = &self.log
        {
            extra.push(format!("log: {}", log.display()));
        }
        Some(if extra.is_empty() { state } else { format!("{state} ({})", extra.join("; ")) })
    }
}

#[derive(Deserialize)]
struct File {
    format: String,
    steps: Vec<Step>,
}

#[derive(Deserialize)]
struct Step {
    kind: String,
    dataset: String,
    method: Option<String>,
    seed: Option<u64>,
    state: Option<String>,
    exit_code: Option<i32>,
    detail: Option<String>,
    by: Option<String>,
    done_when: Option<DoneWhen>,
    log: Option<PathBuf>,
}

#[derive(Deserialize)]
struct DoneWhen {
    max_env_steps: Option<u64>,
}

/// The online runs `path` lists, in its order; `Ok(None)` when there is no such file. An
/// error says why the file cannot be used (the figure then infers the expected runs).
pub fn read_manifest(path: &Path) -> Result<Option<Vec<ExpectedRun>>, String> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{} cannot be read: {e}", path.display())),
    };
    let file: File =
        serde_json::from_slice(&bytes).map_err(|e| format!("{} is not a grid manifest ({e})", path.display()))?;
    if file.format != FORMAT {
        return Err(format!("{} has format `{}`; this reader knows `{FORMAT}`", path.display(), file.format));
    }
    let runs = file
        .steps
        .into_iter()
        .filter(|s| s.kind == "online")
        .filter_map(|s| {
            let detail = match (&s.detail, s.exit_code, &s.by) {
                (_, _, Some(by)) => Some(format!("by {by}")),
                (Some(d), Some(c), _) => Some(format!("exit {c}: {d}")),
                (Some(d), None, _) => Some(d.clone()),
                (None, Some(c), _) => Some(format!("exit {c}")),
                (None, None, None) => None,
            };
            Some(ExpectedRun {
                dataset: s.dataset,
                method: s.method?,
                seed: s.seed?,
                max_env_steps: s.done_when.and_then(|d| d.max_env_steps),
                state: s.state,
                detail,
                log: s.log,
            })
        })
        .collect();
    Ok(Some(runs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn online_steps_are_read_with_their_state() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(MANIFEST_FILE);
        assert_eq!(read_manifest(&path), Ok(None));
        let json = r#"{"format": "mosaud-grid/1", "spec": {}, "updated_unix_s": 1, "steps": [
          {"id": "data-kitchen-mixed", "kind": "data", "dataset": "kitchen-mixed", "method": null, "seed": null,
           "state": "done", "done_when": {"check": "file_exists", "path": "x"}},
          {"id": "online-kitchen-mixed-mosaud-seed2", "kind": "online", "dataset": "kitchen-mixed",
           "method": "mosaud", "seed": 2, "argv": [], "state": "failed", "exit_code": 1, "detail": "boom",
           "progress": {"status": "not_started"}, "log": "out/logs/x.log",
           "done_when": {"check": "online_run", "run_dir": "out/kitchen-mixed/mosaud-seed2", "max_env_steps": 60000}}
        ]}"#;
        std::fs::write(&path, json).unwrap();
        let runs = read_manifest(&path).unwrap().unwrap();
        assert_eq!(runs.len(), 1);
        assert_eq!((runs[0].dataset.as_str(), runs[0].method.as_str(), runs[0].seed), ("kitchen-mixed", "mosaud", 2));
        assert_eq!(runs[0].max_env_steps, Some(60000));
        assert_eq!(runs[0].describe_state().unwrap(), "failed (exit 1: boom; log: out/logs/x.log)");
        std::fs::write(&path, r#"{"format": "other/9", "steps": []}"#).unwrap();
        assert!(read_manifest(&path).unwrap_err().contains("other/9"));
        std::fs::write(&path, "{").unwrap();
        assert!(read_manifest(&path).unwrap_err().contains("not a grid manifest"));
    }
}
