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
//! Data and labels are not carried: they are recomputed in minutes, to the same bytes. Finished
//! runs are not carried either: their curves belong in the record, and saving fails while one
//! is missing there. Each named file is checked against the SHA-256 in its JSON, the new copy
//! is written beside the old one and swapped in by renames, and `carry.json` lists it all.
//!
//! [`restore_carry`] copies the carried checkpoints into the grid's folder where that folder
//! has none or an older one (the JSON last, so a restore cut short leaves no half checkpoint),
//! after which the grid resumes them as its own.

use crate::plan::{DoneWhen, Plan, StepKind};
use crate::status::{CHECKPOINT_JSON, DYNAMICS_JSON, Status, status};
use mosaud_base::atomic::atomic_write;
use mosaud_base::dir_lock::DirLock;
use mosaud_base::hash::sha256_file;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod files;
pub use files::CarryError;
use files::{copy_checkpoint, copy_plain_files, io_err, replace_dir};

/// Name of the carry folder's index.
pub const CARRY_JSON: &str = "carry.json";
/// Version tag of the carry layout.
pub const FORMAT: &str = "mosaud-grid-carry/1";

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
struct Checkpoint {
    folder: PathBuf,
    json: &'static str,
    file_key: &'static str,
    sha_key: &'static str,
}

fn checkpoint_of(done: &DoneWhen) -> Option<Checkpoint> {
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
/// finished run whose curve is not there makes the save fail, naming the command that copies
/// it. Holds the grid folder's lock, so it fails while the grid runs.
pub fn save_carry(plan: &Plan, workdir: &Path, carry: &Path, record: Option<&Path>) -> Result<CarryReport, CarryError> {
    let out = workdir.join(&plan.spec.out);
    let _lock = DirLock::acquire(&out, "cargo xtask reproduce-figure1 --save-carry")
        .map_err(|e| CarryError::new(&out, e.to_string()))?;
    let staging = sibling(carry, "partial");
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(|e| io_err(&staging, e))?;
    }
    let report = stage(plan, workdir, carry, &staging, record);
    if report.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    let report = report?;
    replace_dir(&staging, carry, &sibling(carry, "old"))?;
    Ok(report)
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
    for step in &plan.steps {
        let Some(ckpt) = checkpoint_of(&step.done_when) else { continue };
        let state = status(&step.done_when, workdir).map_err(|e| CarryError::new(&e.path, e.detail))?;
        let leave = |why: &str| (step.id.clone(), why.to_string());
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
                } else {
                    check_in_record(step, run_dir, record)?;
                    report.left.push(leave("finished: its curve is in the record"));
                }
                continue;
            }
            _ => {}
        }
        let folder = rel(&ckpt.folder, &plan.spec.out)?;
        let step_folder = if step.kind == StepKind::Online { folder.parent().unwrap().to_path_buf() } else { folder };
        let mut files = Vec::new();
        let mut bytes = 0;
        if let Some(run_dir) = &run_dir {
            let (names, n) = copy_plain_files(run_dir, &staging.join(&step_folder))?;
            files.extend(names);
            bytes += n;
        }
        let from = workdir.join(&ckpt.folder);
        let to = staging.join(rel(&ckpt.folder, &plan.spec.out)?);
        let (names, n) = copy_checkpoint(&from, &to, ckpt.json, ckpt.file_key, Some(ckpt.sha_key))?;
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
    for kept in read_index(carry)?.map(|i| i.steps).unwrap_or_default() {
        if plan.step(&kept.id).is_some() {
            continue;
        }
        for f in &kept.files {
            let (from, to) = (carry.join(&kept.folder).join(f), staging.join(&kept.folder).join(f));
            let bytes = std::fs::read(&from).map_err(|e| io_err(&from, e))?;
            atomic_write(&to, &bytes).map_err(|e| CarryError::new(&to, e.to_string()))?;
        }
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

/// Copies the checkpoints of `carry` into the grid folder of `plan` where the grid's own
/// are missing or behind. A carried step the plan does not have is left (another grid's).
/// With `dry_run` the carried files are checked and nothing is written.
pub fn restore_carry(plan: &Plan, workdir: &Path, carry: &Path, dry_run: bool) -> Result<CarryReport, CarryError> {
    let index_path = carry.join(CARRY_JSON);
    let Some(index) = read_index(carry)? else {
        return Err(CarryError::new(&index_path, "no such file: nothing has been carried into this folder".into()));
    };
    let out = workdir.join(&plan.spec.out);
    // A dry run reads only: it may look at a running grid, and it creates no folder.
    let _lock = match dry_run {
        true => None,
        false => Some(
            DirLock::acquire(&out, "cargo xtask reproduce-figure1 --carry (restoring)")
                .map_err(|e| CarryError::new(&out, e.to_string()))?,
        ),
    };
    let mut report = CarryReport::default();
    for carried in index.steps {
        let Some(step) = plan.step(&carried.id) else {
            report.left.push((carried.id.clone(), "not a step of this grid".into()));
            continue;
        };
        let here = status(&step.done_when, workdir).map_err(|e| CarryError::new(&e.path, e.detail))?;
        if !behind(here, carried.status) {
            report.left.push((carried.id.clone(), format!("{here} here, {} carried", carried.status)));
            continue;
        }
        let (from, to) = (carry.join(&carried.folder), out.join(&carried.folder));
        verify_carried(step, &from)?;
        if dry_run {
            report.carried.push(carried);
            continue;
        }
        // Plain files first, the checkpoint's JSON last: it is what makes the step count as started.
        let (last, rest): (Vec<&PathBuf>, Vec<&PathBuf>) = carried
            .files
            .iter()
            .partition(|f| f.file_name().is_some_and(|n| n == CHECKPOINT_JSON || n == DYNAMICS_JSON));
        for f in rest.into_iter().chain(last) {
            let bytes = std::fs::read(from.join(f)).map_err(|e| io_err(&from.join(f), e))?;
            atomic_write(&to.join(f), &bytes).map_err(|e| CarryError::new(&to.join(f), e.to_string()))?;
        }
        report.carried.push(carried);
    }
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
fn behind(here: Status, carried: Status) -> bool {
    match (here, carried) {
        (Status::NotStarted, Status::NotStarted) => false,
        (Status::NotStarted, _) => true,
        (Status::Partial { at, .. }, Status::Partial { at: c, .. }) => at < c,
        (Status::Partial { .. }, Status::Done) => true,
        _ => false,
    }
}

/// The carried weights or state file matches its JSON's SHA-256 (a damaged carry stops here,
/// before anything is written, not in the step that loads it hours later).
fn verify_carried(step: &crate::Step, step_folder: &Path) -> Result<(), CarryError> {
    let ckpt = checkpoint_of(&step.done_when).expect("only checkpointed steps are carried");
    let folder = if step.kind == StepKind::Online { step_folder.join("checkpoint") } else { step_folder.to_path_buf() };
    let json_path = folder.join(ckpt.json);
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json_path).map_err(|e| io_err(&json_path, e))?)
            .map_err(|e| CarryError::new(&json_path, format!("not JSON: {e}")))?;
    let (Some(file), Some(sha)) = (meta[ckpt.file_key].as_str(), meta[ckpt.sha_key].as_str()) else {
        return Err(CarryError::new(&json_path, format!("no `{}`/`{}` strings", ckpt.file_key, ckpt.sha_key)));
    };
    let path = folder.join(file);
    if sha256_file(&path).map_err(|e| io_err(&path, e))? != sha {
        return Err(CarryError::new(&path, "does not match the SHA-256 in its JSON: the carry is damaged".into()));
    }
    Ok(())
}

/// A finished run's curve must be in `record` before its folder may be left out of the carry.
fn check_in_record(step: &crate::Step, run_dir: &Path, record: Option<&Path>) -> Result<(), CarryError> {
    let name = run_dir.file_name().unwrap_or_default();
    let copy = "copy it with `mosaud figure --runs <grid folder> --copy-runs <record>` and save again";
    let Some(record) = record else {
        return Err(CarryError::new(
            run_dir,
            format!("{} has finished; name its record with --adopt ({copy})", step.id),
        ));
    };
    let eval = record.join(step.dataset.name()).join(name).join("eval.csv");
    let ours = std::fs::read(run_dir.join("eval.csv")).map_err(|e| io_err(&run_dir.join("eval.csv"), e))?;
    match std::fs::read(&eval) {
        Ok(theirs) if theirs == ours => Ok(()),
        Ok(_) => Err(CarryError::new(&eval, format!("differs from the finished run's eval.csv: {copy}"))),
        Err(_) => Err(CarryError::new(&eval, format!("missing, and {} has finished: {copy}", step.id))),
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
