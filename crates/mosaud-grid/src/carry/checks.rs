//! The checks of [`super`]: a carried file against its JSON's SHA-256 before a restore, and whether a
//! finished run's curve is in the record, so that a save may leave the run out.

use super::checkpoint_of;
use super::files::{checked_checkpoint, io_err};
use crate::plan::StepKind;
use crate::{CarryError, Step};
use std::path::Path;

/// The carried weights or state file matches its JSON's SHA-256 (a damaged carry stops here,
/// before anything is written, not in the step that loads it hours later).
pub(super) fn verify_carried(step: &Step, step_folder: &Path) -> Result<(), CarryError> {
    let ckpt = checkpoint_of(&step.done_when).expect("only checkpointed steps are carried");
    let folder = if step.kind == StepKind::Online { step_folder.join("checkpoint") } else { step_folder.to_path_buf() };
    let damaged = "does not match the SHA-256 in its JSON: the carry is damaged";
    checked_checkpoint(&folder, ckpt.json, ckpt.file_key, ckpt.sha_key, damaged).map(|_| ())
}

/// Whether a finished run's curve is in `record` (the same `eval.csv`), so that its folder may
/// be left out of the carry.
pub(super) fn curve_in_record(step: &Step, run_dir: &Path, record: Option<&Path>) -> Result<bool, CarryError> {
    let Some(record) = record else { return Ok(false) };
    let name = run_dir.file_name().unwrap_or_default();
    let eval = record.join(step.dataset.name()).join(name).join("eval.csv");
    let ours = std::fs::read(run_dir.join("eval.csv")).map_err(|e| io_err(&run_dir.join("eval.csv"), e))?;
    Ok(std::fs::read(&eval).is_ok_and(|theirs| theirs == ours))
}
