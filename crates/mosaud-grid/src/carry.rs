//! Carrying a grid's unfinished work to another machine: a folder kept in git (e.g.
//! `checkpoints/figure1`) that holds the checkpoints a new machine would otherwise recompute.
//! A machine that is lost with `results/` costs the preparation (hours of pretraining) and
//! every run in flight; the record ([`crate::adopt`]) keeps only finished curves.
//!
//! [`save_carry`] copies, for every step of the plan that has started:
//! - a pretraining's `checkpoint.json` and the weights file it names (finished or not: a
//!   pretraining resumes exactly);
//! - a finished dynamics model's `dynamics.json` and its weights file;
//! - an unfinished online run's own files (`eval.csv`, `metrics.csv`, `config.toml`, …) and
//!   `checkpoint/checkpoint.json` with the state file it names.
//!
//! Data and labels are not carried: they are recomputed in minutes, to the same bytes. A
//! finished run is carried only until its curve is in the record (which is where it belongs).
//! Each named file is checked against the SHA-256 in its JSON, the new copy is written beside
//! the old one and swapped in by renames, and `carry.json` lists it all.
//! [`save_carry_while_running`] does the same from the scheduler's process while steps run,
//! so that a machine lost without warning costs only the time since the last save.
//!
//! [`restore_carry`] copies the carried checkpoints into the grid's folder where that folder
//! has none or an older one (the JSON last, so a restore cut short leaves no half checkpoint),
//! after which the grid resumes them as its own.

use crate::plan::{DoneWhen, Plan, StepKind};
use crate::status::{CHECKPOINT_JSON, DYNAMICS_JSON, Status, status};
use mosaud_base::atomic::atomic_write;
use mosaud_base::dir_lock::DirLock;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod checks;
mod files;
mod restore;
use checks::curve_in_record;
pub use files::CarryError;
use files::{copy_checkpoint, copy_plain_files, io_err, keep_carried, replace_dir};
pub use restore::restore_carry;

/// Name of the carry folder's index.
pub const CARRY_JSON: &str = "carry.json";
/// Version tag of the carry layout.
pub const FORMAT: &str = "mosaud-grid-carry/1";
/// What a save says of a finished run whose curve the record lacks (the run is carried).
pub const NOT_IN_RECORD: &str =
    "finished, its curve not in the record: carried until `mosaud figure --copy-runs` puts it there";

/// One carried step: where its files sit (relative to the grid's folder and to the carry) and
/// how far it had got.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CarriedStep {
    pub id: String,
    pub kind: StepKind,
    /// The step's folder relative to the grid's output folder.
    pub folder: PathBuf,
    pub status: Status,
    /// Files carried, relative to `folder`, in the order a restore writes them.
    pub files: Vec<PathBuf>,
    pub bytes: u64,
}

/// `carry.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarryIndex {
    pub format: String,
    pub steps: Vec<CarriedStep>,
}

/// What a save or restore did with each step it looked at.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CarryReport {
    pub carried: Vec<CarriedStep>,
    /// Steps left as they were, and why.
    pub left: Vec<(String, String)>,
}

/// The folder of `step`'s checkpoint, the JSON in it, and the JSON's file and SHA-256 keys.
pub(crate) struct Checkpoint {
    folder: PathBuf,
    json: &'static str,
    file_key: &'static str,
    sha_key: &'static str,
}

pub(crate) fn checkpoint_of(done: &DoneWhen) -> Option<Checkpoint> {
    let (folder, json, file_key, sha_key) = match done {
        DoneWhen::SkillSteps { dir, .. } => (dir.clone(), CHECKPOINT_JSON, "weights_file", "weights_sha256"),
        DoneWhen::Dynamics { dir, .. } => (dir.clone(), DYNAMICS_JSON, "weights_file", "weights_sha256"),
        DoneWhen::OnlineRun { run_dir, .. } => {
            (run_dir.join("checkpoint"), CHECKPOINT_JSON, "state_file", "state_sha256")
        }
        DoneWhen::FileExists { .. } | DoneWhen::Labels { .. } => return None,
    };
    Some(Checkpoint { folder, json, file_key, sha_key })
}

/// Saves the started work of `plan` (paths relative to `workdir`) into `carry`, replacing
/// what it held. `record` is the folder the finished curves are copied to (`--adopt`): a
/// finished run whose curve is there is left out, one whose curve is not is carried. Holds the
/// grid folder's lock, so it fails while the grid runs (see [`save_carry_while_running`]).
pub fn save_carry(plan: &Plan, workdir: &Path, carry: &Path, record: Option<&Path>) -> Result<CarryReport, CarryError> {
    let out = workdir.join(&plan.spec.out);
    let _lock = DirLock::acquire(&out, "cargo xtask reproduce-figure1 --save-carry")
        .map_err(|e| CarryError::new(&out, e.to_string()))?;
    save_unlocked(plan, workdir, carry, record)
}

/// [`save_carry`] for the process whose scheduler holds the grid folder's lock, while its steps
/// run: a checkpoint written during the copy fails that copy's SHA-256 check, and the save is
/// tried again, `tries` times in all, `pause` apart. The carry in place stays whole until a
/// save succeeds. Another process must not call this (it would copy a grid it does not own).
pub fn save_carry_while_running(
    plan: &Plan,
    workdir: &Path,
    carry: &Path,
    record: Option<&Path>,
    tries: usize,
    pause: std::time::Duration,
) -> Result<CarryReport, CarryError> {
    let mut last = None;
    for attempt in 0..tries.max(1) {
        if attempt > 0 {
            std::thread::sleep(pause);
        }
        match save_unlocked(plan, workdir, carry, record) {
            Ok(report) => return Ok(report),
            Err(e) => last = Some(e),
        }
    }
    Err(last.expect("at least one try"))
}

fn save_unlocked(plan: &Plan, workdir: &Path, carry: &Path, record: Option<&Path>) -> Result<CarryReport, CarryError> {
    let staging = sibling(carry, "partial");
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(|e| io_err(&staging, e))?;
    }
    let report = stage(plan, workdir, &readable(carry), &staging, record);
    if report.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    let report = report?;
    replace_dir(&staging, carry, &sibling(carry, "old"))?;
    Ok(report)
}

/// The folder that holds the carry named `carry`: itself, or `<carry>.old` where a save was cut
/// off between its two renames (the old carry set aside, the new one not yet in place).
pub fn readable(carry: &Path) -> PathBuf {
    let old = sibling(carry, "old");
    match !carry.join(CARRY_JSON).is_file() && old.join(CARRY_JSON).is_file() {
        true => old,
        false => carry.to_path_buf(),
    }
}

/// Writes the new carry into `staging`: every started step's files, the other grids' steps of
/// the old carry, and the index.
fn stage(
    plan: &Plan,
    workdir: &Path,
    carry: &Path,
    staging: &Path,
    record: Option<&Path>,
) -> Result<CarryReport, CarryError> {
    let mut report = CarryReport::default();
    let old = read_index(carry)?.map(|i| i.steps).unwrap_or_default();
    for step in &plan.steps {
        let Some(ckpt) = checkpoint_of(&step.done_when) else { continue };
        let state = status(&step.done_when, workdir).map_err(|e| CarryError::new(&e.path, e.detail))?;
        let leave = |why: &str| (step.id.clone(), why.to_string());
        // A save never moves a step back (a grid folder that was not restored, say).
        if let Some(prev) = old.iter().find(|c| c.id == step.id).filter(|c| behind(state, c.status)) {
            keep_carried(prev, carry, staging)?;
            report.left.push(leave(&format!("{state} here, {} carried: the carry's kept", prev.status)));
            report.carried.push(prev.clone());
            continue;
        }
        let run_dir = match &step.done_when {
            DoneWhen::OnlineRun { run_dir, .. } => Some(workdir.join(run_dir)),
            _ => None,
        };
        match (step.kind, state) {
            (_, Status::NotStarted) => {
                report.left.push(leave("not started"));
                continue;
            }
            (StepKind::Online, Status::Done) => {
                let run_dir = run_dir.as_deref().expect("an online step has a run folder");
                if run_dir.join(crate::adopt::ADOPTED_JSON).is_file() {
                    report.left.push(leave("adopted from the record"));
                    continue;
                }
                if curve_in_record(step, run_dir, record)? {
                    report.left.push(leave("finished: its curve is in the record"));
                    continue;
                }
                // Carried until the record has it, so that no finished curve is lost meanwhile.
                report.left.push(leave(NOT_IN_RECORD));
            }
            _ => {}
        }
        let ckpt_folder = rel(&ckpt.folder, &plan.spec.out)?;
        let step_folder = match step.kind {
            StepKind::Online => ckpt_folder.parent().expect("a run's checkpoint is in its folder").to_path_buf(),
            _ => ckpt_folder.clone(),
        };
        let mut files = Vec::new();
        let mut bytes = 0;
        if let Some(run_dir) = &run_dir {
            let (names, n) = copy_plain_files(run_dir, &staging.join(&step_folder))?;
            files.extend(names);
            bytes += n;
        }
        let (from, to) = (workdir.join(&ckpt.folder), staging.join(&ckpt_folder));
        let (names, n) = copy_checkpoint(&from, &to, ckpt.json, ckpt.file_key, ckpt.sha_key)?;
        let prefix = if step.kind == StepKind::Online { PathBuf::from("checkpoint") } else { PathBuf::new() };
        files.extend(names.into_iter().map(|n| prefix.join(n)));
        bytes += n;
        report.carried.push(CarriedStep {
            id: step.id.clone(),
            kind: step.kind,
            folder: step_folder,
            status: state,
            files,
            bytes,
        });
    }
    // Steps of other grids carried here before (invoked with other datasets, say) stay.
    for kept in old.into_iter().filter(|c| plan.step(&c.id).is_none()) {
        keep_carried(&kept, carry, staging)?;
        report.left.push((kept.id.clone(), "not a step of this grid: kept as carried".into()));
        report.carried.push(kept);
    }
    let index = CarryIndex { format: FORMAT.into(), steps: report.carried.clone() };
    let json = serde_json::to_vec_pretty(&index).expect("a plain struct serialises");
    std::fs::create_dir_all(staging).map_err(|e| io_err(staging, e))?;
    let index_path = staging.join(CARRY_JSON);
    atomic_write(&index_path, &json).map_err(|e| CarryError::new(&index_path, e.to_string()))?;
    Ok(report)
}

/// The carry folder's index, or `None` when it has none.
pub fn read_index(carry: &Path) -> Result<Option<CarryIndex>, CarryError> {
    let path = carry.join(CARRY_JSON);
    let text = match std::fs::read(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(&path, e)),
    };
    let index: CarryIndex =
        serde_json::from_slice(&text).map_err(|e| CarryError::new(&path, format!("not a carry index: {e}")))?;
    if index.format != FORMAT {
        return Err(CarryError::new(&path, format!("format `{}`, this build reads `{FORMAT}`", index.format)));
    }
    Ok(Some(index))
}

/// Whether the grid's own `here` is behind the `carried` state (so the carry replaces it).
pub(crate) fn behind(here: Status, carried: Status) -> bool {
    match (here, carried) {
        (Status::NotStarted, Status::NotStarted) => false,
        (Status::NotStarted, _) => true,
        (Status::Partial { at, .. }, Status::Partial { at: c, .. }) => at < c,
        (Status::Partial { .. }, Status::Done) => true,
        _ => false,
    }
}

fn rel(path: &Path, out: &Path) -> Result<PathBuf, CarryError> {
    path.strip_prefix(out)
        .map(Path::to_path_buf)
        .map_err(|_| CarryError::new(path, format!("not inside the grid folder {}", out.display())))
}

/// `<carry>.<what>` beside `carry`.
fn sibling(carry: &Path, what: &str) -> PathBuf {
    let mut name = carry.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{what}"));
    carry.with_file_name(name)
}
