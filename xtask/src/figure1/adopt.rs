//! `--adopt DIR`: the record's finished runs taken into the grid folder as done steps, with
//! what was adopted and whether their skills match this grid's pretraining said.

use anyhow::{Context, Result};
use std::path::Path;

/// `--adopt DIR`: the record's finished runs become done steps (with `dry_run`: says which would).
pub(super) fn adopt(plan: &mosaud_grid::Plan, record: &Path, workdir: &Path, dry_run: bool) -> Result<()> {
    let a = mosaud_grid::adopt_finished_runs(plan, record, workdir, dry_run).context("--adopt")?;
    let verb = if dry_run { "would adopt" } else { "adopted" };
    eprintln!("{verb} {} finished run(s) from {}", a.adopted.len(), record.display());
    for id in &a.adopted {
        eprintln!("  {verb} {id}");
    }
    for s in &a.skipped {
        eprintln!("  left to run {}: {}", s.step, s.reason);
    }
    report_adopted_weights(&mosaud_grid::check_adopted_weights(plan, workdir).context("--adopt")?);
    Ok(())
}

/// Whether the adopted runs were trained on the skills of this grid's pretraining, grouped.
fn report_adopted_weights(checks: &[mosaud_grid::AdoptedWeights]) {
    use mosaud_grid::WeightsCheck as W;
    let ids = |f: &dyn Fn(&W) -> bool| -> Vec<&str> {
        checks.iter().filter(|c| f(&c.check)).map(|c| c.step.as_str()).collect()
    };
    let same = ids(&|c| *c == W::Same);
    if !same.is_empty() {
        eprintln!("  {} adopted run(s) used the skill weights of this grid's pretraining", same.len());
    }
    for c in checks {
        if let W::Differs { record, here } = &c.check {
            eprintln!(
                "  {} was trained on other skills (weights {:.8}…) than this grid's pretraining ({:.8}…): \
                 its curve and the runs trained here come from two pretrainings",
                c.step, record, here
            );
        }
    }
    let waiting = ids(&|c| *c == W::NotPrepared);
    if !waiting.is_empty() {
        eprintln!("  {} adopted run(s) are compared with this grid's pretraining once it has finished", waiting.len());
    }
    let unknown = ids(&|c| *c == W::RecordUnknown);
    if !unknown.is_empty() {
        eprintln!(
            "  {} adopted run(s) have no provenance.json in the record (copied before it kept one): \
             whether they used this grid's pretraining is unknown ({})",
            unknown.len(),
            unknown.join(", ")
        );
    }
}
