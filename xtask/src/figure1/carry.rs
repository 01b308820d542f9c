//! `--carry DIR` and `--save-carry`: the grid's unfinished work kept in a folder for the next
//! machine ([`mosaud_grid::carry`]), with what was saved or restored said step by step.

use anyhow::{Context, Result};
use mosaud_grid::{CarryReport, Plan, restore_carry, save_carry, save_carry_while_running};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Copies the carried checkpoints into the grid folder; a missing carry folder is a first run.
/// With `dry_run`, checks the carried files and says what would be restored.
pub(super) fn restore(plan: &Plan, root: &Path, carry: &Path, dry_run: bool) -> Result<()> {
    if !mosaud_grid::carry::readable(carry).join(mosaud_grid::carry::CARRY_JSON).is_file() {
        eprintln!(
            "--carry {}: nothing carried yet; it is written while the grid runs and when this invocation ends",
            carry.display()
        );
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

/// Saves the carry every `every` while the grid runs beside it (this process holds the grid
/// folder's lock), so that a machine lost without warning costs only the time since.
pub(super) struct PeriodicSave {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl PeriodicSave {
    pub(super) fn start(plan: &Plan, root: &Path, carry: &Path, record: Option<&Path>, every: Duration) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (plan, root, carry) = (plan.clone(), root.to_path_buf(), carry.to_path_buf());
        let record: Option<PathBuf> = record.map(Path::to_path_buf);
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut last = Instant::now();
            while !flag.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(200));
                if last.elapsed() < every {
                    continue;
                }
                last = Instant::now();
                // A checkpoint written mid-copy fails its SHA-256 check: tried again shortly.
                let tries =
                    save_carry_while_running(&plan, &root, &carry, record.as_deref(), 5, Duration::from_secs(20));
                match tries {
                    Ok(r) => eprintln!("--carry {}: saved {} step(s) while running", carry.display(), r.carried.len()),
                    Err(e) => eprintln!("--carry: a save while running failed (the last carry stays): {e}"),
                }
            }
        });
        Self { stop, thread: Some(thread) }
    }

    /// Stops the saving; a save under way is finished first.
    pub(super) fn stop(mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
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
