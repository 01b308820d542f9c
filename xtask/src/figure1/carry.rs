//! `--carry DIR` and `--save-carry`: the grid's unfinished work kept in a folder for the next
//! machine ([`mosaud_grid::carry`]), with what was saved or restored said step by step.

use anyhow::{Context, Result};
use mosaud_grid::{CarryReport, Plan, restore_carry, save_carry};
use std::path::Path;

/// Copies the carried checkpoints into the grid folder; a missing carry folder is a first run.
/// With `dry_run`, checks the carried files and says what would be restored.
pub(super) fn restore(plan: &Plan, root: &Path, carry: &Path, dry_run: bool) -> Result<()> {
    if !carry.join(mosaud_grid::carry::CARRY_JSON).is_file() {
        eprintln!("--carry {}: nothing carried yet; it is written when this invocation ends", carry.display());
        return Ok(());
    }
    let report = restore_carry(plan, root, carry, dry_run).context("--carry: restoring")?;
    print_report(if dry_run { "would restore" } else { "restored" }, carry, &report);
    Ok(())
}

/// Saves the started work into the carry folder.
pub(super) fn save(plan: &Plan, root: &Path, carry: &Path, record: Option<&Path>) -> Result<()> {
    let report = save_carry(plan, root, carry, record).context("--carry: saving")?;
    print_report("saved", carry, &report);
    eprintln!("  commit {} to take them to the next machine", carry.display());
    Ok(())
}

fn print_report(verb: &str, carry: &Path, report: &CarryReport) {
    let mib: f64 = report.carried.iter().map(|c| c.bytes as f64).sum::<f64>() / (1u64 << 20) as f64;
    eprintln!("--carry {}: {verb} {} step(s), {mib:.1} MiB", carry.display(), report.carried.len());
    for c in &report.carried {
        eprintln!("  {verb}: {} ({})", c.id, c.status);
    }
    for (id, why) in report.left.iter().filter(|(_, why)| why != "not started") {
        eprintln!("  left: {id} ({why})");
    }
}
