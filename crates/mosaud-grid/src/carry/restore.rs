//! Restoring a carry ([`super`]) into a grid's folder.

use super::checks::verify_carried;
use super::files::{io_err, write};
use super::{CARRY_JSON, CarryError, CarryReport, behind, read_index, readable};
use crate::plan::Plan;
use crate::status::{CHECKPOINT_JSON, DYNAMICS_JSON, status};
use mosaud_base::dir_lock::DirLock;
use std::path::{Path, PathBuf};

/// Copies the checkpoints of `carry` into the grid folder of `plan` where the grid's own
/// are missing or behind. A carried step the plan does not have is left (another grid's).
/// With `dry_run` the carried files are checked and nothing is written.
pub fn restore_carry(plan: &Plan, workdir: &Path, carry: &Path, dry_run: bool) -> Result<CarryReport, CarryError> {
    let carry = &readable(carry);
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
            write(&to.join(f), &std::fs::read(from.join(f)).map_err(|e| io_err(&from.join(f), e))?)?;
        }
        report.carried.push(carried);
    }
    Ok(report)
}
