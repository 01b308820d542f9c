//! The spec checks of plan expansion: non-empty lists without repeats, a method's datasets
//! within the grid's, a thread per job.

use super::PlanError;
use crate::grid::GridSpec;

/// Refuses a spec that cannot be planned, naming the flag.
pub(super) fn check(spec: &GridSpec) -> Result<(), PlanError> {
    if spec.datasets.is_empty() {
        return Err(PlanError::Empty("--datasets"));
    }
    if spec.methods.is_empty() {
        return Err(PlanError::Empty("--methods"));
    }
    if spec.seeds.is_empty() {
        return Err(PlanError::Empty("--seeds"));
    }
    if spec.threads_per_job == 0 {
        return Err(PlanError::NoThreads);
    }
    let dup = |flag, names: Vec<String>| {
        let mut seen = std::collections::BTreeSet::new();
        names
            .into_iter()
            .find(|n| !seen.insert(n.clone()))
            .map_or(Ok(()), |value| Err(PlanError::Duplicate { flag, value }))
    };
    dup("--datasets", spec.datasets.iter().map(|d| d.name().to_string()).collect())?;
    dup("--methods", spec.methods.iter().map(|m| m.name.clone()).collect())?;
    for m in &spec.methods {
        if let Some(d) = m.only_on.iter().find(|d| !spec.datasets.contains(d)) {
            return Err(PlanError::OutsideGrid { method: m.name.clone(), dataset: d.name().into() });
        }
        dup("--methods", m.only_on.iter().map(|d| format!("{}@{}", m.name, d.name())).collect())?;
    }
    dup("--seeds", spec.seeds.iter().map(u64::to_string).collect())
}
