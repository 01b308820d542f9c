//! Adopting finished runs from a record: the folder that `mosaud figure --copy-runs` writes
//! (each drawn run's `eval.csv` and `config.toml` in the grid's layout, kept in git). When a
//! machine is lost with `results/`, the finished runs' curves survive in the record; adopting
//! them makes the grid count those runs as done instead of training them again.
//!
//! An online step is adopted when its run folder has no checkpoint yet and the record holds
//! the same run (same dataset folder and `<method>-seed<S>` name) with
//! - a `config.toml` whose `[online]` `seed` and `max_env_steps` are the step's, and
//! - an `eval.csv` whose last evaluation is at `max_env_steps` or later (a finished curve).
//!
//! The run folder then gets the two files, the record's `provenance.json` when it has one
//! (the skill weights the run used, see [`crate::adopted_weights`]) and `adopted.json` (where
//! they came from), which [`crate::status`] reads as done. An adopted run has no checkpoint:
//! it cannot be resumed, extended or evaluated again, only drawn.

use crate::adopted_weights::PROVENANCE_JSON;
use crate::plan::{DoneWhen, Plan, StepKind};
use mosaud_base::atomic::atomic_write;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the marker of an adopted run, in its run folder.
pub const ADOPTED_JSON: &str = "adopted.json";

/// What `adopted.json` holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AdoptedRun {
    /// The record's run folder the files came from.
    pub from: PathBuf,
    /// The env step of the curve's last evaluation.
    pub last_env_step: u64,
    /// Evaluations in the curve.
    pub evaluations: usize,
}

/// A run of the record that was not adopted, and why (a curve still running, another seed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    pub step: String,
    pub reason: String,
}

/// What [`adopt_finished_runs`] did (or, with `dry_run`, would do).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Adoption {
    /// Ids of the online steps adopted.
    pub adopted: Vec<String>,
    /// Runs present in the record that were left to run.
    pub skipped: Vec<Skipped>,
}

/// A record that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("{}: {detail}", path.display())]
pub struct AdoptError {
    pub path: PathBuf,
    pub detail: String,
}

/// Adopts every online step of `plan` whose finished curve is in `record` (see the module
/// documentation); relative paths of the plan are taken from `workdir`. Steps with a
/// checkpoint of their own are left alone. With `dry_run` nothing is written.
pub fn adopt_finished_runs(plan: &Plan, record: &Path, workdir: &Path, dry_run: bool) -> Result<Adoption, AdoptError> {
    if !record.is_dir() {
        return Err(AdoptError {
            path: record.to_path_buf(),
            detail: "no such folder: give the folder `mosaud figure --copy-runs` wrote (e.g. docs/figure1-runs)".into(),
        });
    }
    let mut adoption = Adoption::default();
    for step in plan.steps.iter().filter(|s| s.kind == StepKind::Online) {
        let DoneWhen::OnlineRun { run_dir, max_env_steps } = &step.done_when else { continue };
        let run_dir = workdir.join(run_dir);
        let name = run_dir.file_name().map(PathBuf::from).unwrap_or_default();
        let from = record.join(step.dataset.name()).join(name);
        if !from.join("eval.csv").is_file() {
            continue;
        }
        let skip = |reason: String| Skipped { step: step.id.clone(), reason };
        if run_dir.join(ADOPTED_JSON).exists() {
            continue; // adopted by an earlier invocation: done
        }
        if run_dir.join("checkpoint").exists() {
            if crate::status::status(&step.done_when, workdir).is_ok_and(|s| s.is_done()) {
                continue; // trained here to the end: nothing to adopt, nothing left to run
            }
            adoption.skipped.push(skip("its run folder here has a checkpoint (the run resumes from it)".into()));
            continue;
        }
        let seed = step.seed.unwrap_or_default();
        if let Some(reason) = config_mismatch(&from.join("config.toml"), seed, *max_env_steps)? {
            adoption.skipped.push(skip(reason));
            continue;
        }
        let (last_env_step, evaluations) = last_evaluation(&from.join("eval.csv"))?;
        if last_env_step < *max_env_steps {
            adoption.skipped.push(skip(format!("unfinished in the record (last evaluation at {last_env_step})")));
            continue;
        }
        if !dry_run {
            copy_into(&from, &run_dir, &["eval.csv", "config.toml"])?;
            if from.join(PROVENANCE_JSON).is_file() {
                copy_into(&from, &run_dir, &[PROVENANCE_JSON])?;
            }
            let marker = AdoptedRun { from: from.clone(), last_env_step, evaluations };
            let json = serde_json::to_string_pretty(&marker).expect("a plain struct serializes");
            let path = run_dir.join(ADOPTED_JSON);
            atomic_write(&path, json.as_bytes()).map_err(|e| AdoptError { path, detail: e.to_string() })?;
        }
        adoption.adopted.push(step.id.clone());
    }
    Ok(adoption)
}

/// Why the record's `config.toml` is not this step's run, or `None` when it is.
fn config_mismatch(path: &Path, seed: u64, max_env_steps: u64) -> Result<Option<String>, AdoptError> {
    let err = |detail: String| AdoptError { path: path.to_path_buf(), detail };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot be read: {e}")))?;
    let value: toml::Table = toml::from_str(&text).map_err(|e| err(format!("not valid TOML: {e}")))?;
    let online = value.get("online").and_then(|v| v.as_table()).ok_or_else(|| err("no [online] table".into()))?;
    let int = |key: &str| online.get(key).and_then(|v| v.as_integer());
    let (Some(run_seed), Some(run_max)) = (int("seed"), int("max_env_steps")) else {
        return Err(err("[online] lacks `seed` or `max_env_steps`".into()));
    };
    if run_seed != seed as i64 {
        return Ok(Some(format!("the record's run has online.seed = {run_seed}, the step {seed}")));
    }
    if run_max != max_env_steps as i64 {
        return Ok(Some(format!("the record's run has online.max_env_steps = {run_max}, this preset {max_env_steps}")));
    }
    Ok(None)
}

/// The env step of the last row of an `eval.csv` (first column `env_step`) and the row count.
fn last_evaluation(path: &Path) -> Result<(u64, usize), AdoptError> {
    let err = |detail: String| AdoptError { path: path.to_path_buf(), detail };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot be read: {e}")))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    if !lines.next().is_some_and(|h| h.starts_with("env_step,")) {
        return Err(err("no `env_step,…` header: not an eval.csv of `mosaud train`".into()));
    }
    let mut last = None;
    let mut rows = 0;
    for (i, line) in lines.enumerate() {
        let field = line.split(',').next().unwrap_or_default();
        let step =
            field.parse::<u64>().map_err(|_| err(format!("row {}: env_step `{field}` is not an integer", i + 1)))?;
        last = Some(step);
        rows += 1;
    }
    Ok((last.unwrap_or(0), rows))
}

fn copy_into(from: &Path, to: &Path, files: &[&str]) -> Result<(), AdoptError> {
    for f in files {
        let (src, dst) = (from.join(f), to.join(f));
        let bytes = std::fs::read(&src).map_err(|e| AdoptError { path: src.clone(), detail: e.to_string() })?;
        atomic_write(&dst, &bytes).map_err(|e| AdoptError { path: dst, detail: e.to_string() })?;
    }
    Ok(())
}
