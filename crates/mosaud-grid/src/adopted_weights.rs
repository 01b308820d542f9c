//! Whether the adopted runs were trained on the skills this grid's pretraining holds. A
//! record keeps each run's `provenance.json` (the SHA-256 of the skill weights it used, from
//! its checkpoint); adopting copies it into the run folder. After a lost machine the
//! preparation runs again: the same data, seed, thread count and binary give the same weights
//! (pretraining is deterministic there), anything else gives other skills, and then the
//! adopted curves and the new runs come from two pretrainings. This module says which.

use crate::adopt::{ADOPTED_JSON, AdoptError, AdoptedRun};
use crate::plan::{DoneWhen, Plan, StepKind};
use crate::status::{CHECKPOINT_JSON, StatusError, read_json, status};
use std::path::Path;

/// The record's copy of a run's provenance: the file `mosaud figure --copy-runs` writes
/// (`mosaud_plot::run_provenance::PROVENANCE_FILE`; this crate does not link mosaud-plot).
pub const PROVENANCE_JSON: &str = "provenance.json";

/// How an adopted run's skill weights compare with this grid's pretraining.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WeightsCheck {
    /// The same SHA-256.
    Same,
    /// Two pretrainings: the record's run used `record`, this grid's pretraining is `here`.
    Differs { record: String, here: String },
    /// The record has no `provenance.json` for the run (copied before it kept one).
    RecordUnknown,
    /// This grid's pretraining has not finished yet.
    NotPrepared,
}

/// One adopted online step and its [`WeightsCheck`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdoptedWeights {
    pub step: String,
    pub check: WeightsCheck,
}

/// The [`WeightsCheck`] of every adopted online step of `plan` (run folders with
/// `adopted.json`), relative paths taken from `workdir`. Errors name the file that cannot be
/// read.
pub fn check_adopted_weights(plan: &Plan, workdir: &Path) -> Result<Vec<AdoptedWeights>, AdoptError> {
    let mut out = Vec::new();
    for step in plan.steps.iter().filter(|s| s.kind == StepKind::Online) {
        let DoneWhen::OnlineRun { run_dir, .. } = &step.done_when else { continue };
        let run_dir = workdir.join(run_dir);
        let marker = run_dir.join(ADOPTED_JSON);
        let Some(meta) = read_json(&marker).map_err(from_status)? else { continue };
        let adopted: AdoptedRun = serde_json::from_value(meta.value)
            .map_err(|e| AdoptError { path: marker.clone(), detail: format!("not an adopted-run marker: {e}") })?;
        // The copy made on adoption, else the record's own (a run adopted before records had one).
        let record =
            [run_dir.join(PROVENANCE_JSON), adopted.from.join(PROVENANCE_JSON)].into_iter().find(|p| p.is_file());
        let check = match record {
            None => WeightsCheck::RecordUnknown,
            Some(path) => {
                let record = json_string(&path, "skills_weights_sha256")?;
                match pretrained_weights(plan, step, workdir)? {
                    None => WeightsCheck::NotPrepared,
                    Some(here) if here == record => WeightsCheck::Same,
                    Some(here) => WeightsCheck::Differs { record, here },
                }
            }
        };
        out.push(AdoptedWeights { step: step.id.clone(), check });
    }
    Ok(out)
}

/// The weights' SHA-256 of the finished pretraining that `step` (an online step) waits for
/// through its labels step; `None` while that pretraining is not done ([`status`]'s rule).
fn pretrained_weights(plan: &Plan, step: &crate::Step, workdir: &Path) -> Result<Option<String>, AdoptError> {
    let skills_dir = step.deps.iter().find_map(|dep| {
        let dep = plan.steps.iter().find(|s| &s.id == dep)?;
        match &dep.done_when {
            DoneWhen::Labels { checkpoint_dir } => Some(checkpoint_dir.clone()),
            _ => None,
        }
    });
    let Some(skills_dir) = skills_dir else { return Ok(None) };
    let pretraining =
        plan.steps.iter().find(|s| matches!(&s.done_when, DoneWhen::SkillSteps { dir, .. } if *dir == skills_dir));
    let Some(pretraining) = pretraining else { return Ok(None) };
    if !status(&pretraining.done_when, workdir).map_err(from_status)?.is_done() {
        return Ok(None);
    }
    let path = workdir.join(&skills_dir).join(CHECKPOINT_JSON);
    let Some(meta) = read_json(&path).map_err(from_status)? else { return Ok(None) };
    meta.str("weights_sha256").map(|s| Some(s.to_string())).map_err(from_status)
}

fn from_status(e: StatusError) -> AdoptError {
    AdoptError { path: e.path, detail: e.detail }
}

/// The string `key` of the JSON file at `path` (a record's `provenance.json`).
fn json_string(path: &Path, key: &str) -> Result<String, AdoptError> {
    let Some(meta) = read_json(path).map_err(from_status)? else {
        return Err(AdoptError { path: path.to_path_buf(), detail: "cannot be read: it is gone".into() });
    };
    meta.str(key).map(String::from).map_err(from_status)
}
