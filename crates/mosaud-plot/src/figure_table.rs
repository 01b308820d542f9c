//! The markdown table beside the figure: per dataset and method the seeds found, the return
//! and the area under the curve at the dataset's common env step (mean over seeds with its
//! 95% percentile-bootstrap interval), the env steps to reach 1, 2 and 3 tasks, the last
//! env step reached, the skill pretraining the runs used (shared by the seeds or one per
//! seed) and the skill weights each seed's run was trained on; then every run to its own last
//! evaluation ([`crate::run_table`]), and the missing and the unfinished runs.
//!
//! A grid still running has curves of different lengths; comparing each run at its own last
//! evaluation would compare a run at 40k steps with one at 60k. So the return and the area
//! are taken at the **common step**: the last env step that every run of the dataset has
//! reached (a run's value there is its evaluation, or the interpolation between the two
//! around it). Steps to reach k tasks use each run's whole curve and say how many seeds got
//! there.
//!
//! Before a planner switches on, a planning method trains as SUPE does, so the whole-run area
//! mixes that stretch with the one the planner acts in. The table therefore also gives the
//! area **after switch-on**: from the dataset's (earliest) `online.planner_start` to the
//! common step, for every method alike, SUPE included.

use crate::EvalPoint;
use crate::bootstrap::{Interval, RESAMPLES, mean_interval, value_at};
use crate::grid_manifest::MANIFEST_FILE;
use crate::grid_runs::{DatasetRuns, Gap, GridRuns, MethodRuns};
use crate::summary::{REACH_TASKS, area_under_curve, steps_to_reach};

/// One row: a method on a dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    pub dataset: String,
    pub method: String,
    pub seeds: usize,
    /// The dataset's common step.
    pub compared_at: u64,
    /// The return at `compared_at`, over the seeds.
    pub final_return: Option<Interval>,
    /// [`area_under_curve`] of each run up to `compared_at`, over the seeds (runs with two
    /// evaluations or more there).
    pub auc: Option<Interval>,
    /// [`area_under_curve`] of each run between the dataset's planner switch-on step and
    /// `compared_at`, over the seeds; `None` without a planner or before it switched on.
    pub auc_after_switch_on: Option<Interval>,
    /// Per [`REACH_TASKS`] entry: the mean env steps over the seeds that reached it, and how many did.
    pub reach: [(Option<f64>, usize); 3],
    /// The smallest and the largest last env step over the seeds.
    pub last_env_step: (u64, u64),
    /// The skill pretraining folders the seeds used, distinct, in seed order.
    pub pretrainings: Vec<String>,
    /// Each seed with the skill weights' SHA-256 its run used (`None`: unknown), in seed order.
    pub skills_weights: Vec<(u64, Option<String>)>,
}

impl TableRow {
    /// See [`pretraining_cell`].
    pub fn pretraining_cell(&self) -> String {
        pretraining_cell(&self.pretrainings, self.seeds)
    }

    /// See [`weights_cell`].
    pub fn weights_cell(&self) -> String {
        weights_cell(&self.skills_weights)
    }
}

/// The skill weights of the seeds: `8592fde9` (the first 8 hex digits; one seed, or `(all)`
/// when every seed's run used them), else each distinct value with its seeds, e.g.
/// `8592fde9 (seeds 2, 3), unknown (seed 1)`; `–` without seeds.
pub fn weights_cell(weights: &[(u64, Option<String>)]) -> String {
    let mut groups: Vec<(String, Vec<u64>)> = Vec::new();
    for (seed, w) in weights {
        let name = w.as_deref().map_or("unknown".to_string(), |h| h.chars().take(8).collect());
        match groups.iter_mut().find(|(n, _)| *n == name) {
            Some((_, seeds)) => seeds.push(*seed),
            None => groups.push((name, vec![*seed])),
        }
    }
    match groups.as_slice() {
        [] => "–".into(),
        [(name, seeds)] if seeds.len() == 1 => name.clone(),
        [(name, _)] if name != "unknown" => format!("{name} (all)"),
        _ => {
            let part = |(name, seeds): &(String, Vec<u64>)| {
                let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
                let noun = if seeds.len() == 1 { "seed" } else { "seeds" };
                format!("{name} ({noun} {})", list.join(", "))
            };
            groups.iter().map(part).collect::<Vec<_>>().join(", ")
        }
    }
}

/// `kitchen-mixed/pretrain-seed1` (one folder; `(shared)` when `seeds` runs used it),
/// `one per seed`, or the folders; `–` when no run's config names one.
pub fn pretraining_cell(pretrainings: &[String], seeds: usize) -> String {
    match pretrainings.len() {
        0 => "–".into(),
        1 if seeds > 1 => format!("{} (shared)", pretrainings[0]),
        n if n == seeds && n > 1 => "one per seed".into(),
        _ => pretrainings.join(", "),
    }
}

/// `run` up to `step`: its evaluations before it and its value at it (interpolated if it
/// has no evaluation there); empty when `step` is outside the run's span.
pub fn truncate_at(run: &[EvalPoint], step: u64) -> Vec<EvalPoint> {
    let Some(ret) = value_at(run, step) else { return Vec::new() };
    let mut out: Vec<EvalPoint> = run.iter().copied().filter(|p| p.env_step < step).collect();
    let skill_step = run.iter().find(|p| p.env_step >= step).map_or(0, |p| p.skill_step);
    out.push(EvalPoint { env_step: step, skill_step, ret });
    out
}

/// `run` between `from` and `to`: its evaluations strictly inside and its values at both ends
/// (interpolated where it has no evaluation); empty when either end is outside its span.
pub fn window(run: &[EvalPoint], from: u64, to: u64) -> Vec<EvalPoint> {
    let Some(ret) = value_at(run, from) else { return Vec::new() };
    let mut out = truncate_at(run, to);
    out.retain(|p| p.env_step > from);
    if out.is_empty() {
        return out;
    }
    let skill_step = run.iter().find(|p| p.env_step >= from).map_or(0, |p| p.skill_step);
    out.insert(0, EvalPoint { env_step: from, skill_step, ret });
    out
}

/// The row of `method` on a dataset whose common step is `at`.
pub fn row(dataset: &DatasetRuns, method: &MethodRuns, at: u64) -> TableRow {
    let curves = method.curves();
    let finals: Vec<f64> = curves.iter().filter_map(|r| value_at(r, at)).collect();
    let aucs: Vec<f64> = curves.iter().filter_map(|r| area_under_curve(&truncate_at(r, at))).collect();
    let after: Vec<f64> = match dataset.planner_start() {
        Some(start) if start < at => curves.iter().filter_map(|r| area_under_curve(&window(r, start, at))).collect(),
        _ => Vec::new(),
    };
    let reach = REACH_TASKS.map(|k| {
        let steps: Vec<f64> = curves.iter().filter_map(|r| steps_to_reach(r, k)).map(|s| s as f64).collect();
        ((!steps.is_empty()).then(|| steps.iter().sum::<f64>() / steps.len() as f64), steps.len())
    });
    let lasts = method.runs.iter().map(|r| r.last_env_step());
    let last_env_step = (lasts.clone().min().unwrap_or(0), lasts.max().unwrap_or(0));
    let mut pretrainings: Vec<String> = Vec::new();
    for p in method.runs.iter().filter_map(|r| r.pretraining.clone()) {
        if !pretrainings.contains(&p) {
            pretrainings.push(p);
        }
    }
    TableRow {
        dataset: dataset.dataset.clone(),
        method: method.method.clone(),
        seeds: method.runs.len(),
        compared_at: at,
        final_return: mean_interval(&finals),
        auc: mean_interval(&aucs),
        auc_after_switch_on: mean_interval(&after),
        reach,
        last_env_step,
        pretrainings,
        skills_weights: method.runs.iter().map(|r| (r.seed, r.skills_weights.clone())).collect(),
    }
}

/// Every row of the grid, in panel and method order.
pub fn table_rows(grid: &GridRuns) -> Vec<TableRow> {
    grid.datasets.iter().flat_map(|d| d.methods.iter().map(move |m| row(d, m, d.common_step()))).collect()
}

/// `text` as a markdown table cell (its `|` escaped).
pub(crate) fn markdown_cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// `1.33 [0.67, 2.00]`, or `–`.
fn interval_cell(i: Option<Interval>) -> String {
    i.map_or("–".into(), |i| format!("{:.2} [{:.2}, {:.2}]", i.mean, i.lo, i.hi))
}

fn gap_lines(gaps: &[Gap]) -> String {
    if gaps.is_empty() {
        return "none\n".into();
    }
    gaps.iter().map(|g| format!("- {} / {} / seed {}: {}\n", g.dataset, g.method, g.seed, g.why)).collect()
}

/// The markdown of the table, its explanation and the lists of missing and unfinished runs.
pub fn figure_table(grid: &GridRuns) -> String {
    let mut s = format!(
        "Return and AUC are compared at each dataset's common env step (the last env step that all of \
         its runs have reached), as mean over seeds [95% percentile-bootstrap interval of that mean, \
         {RESAMPLES} resamples]. AUC: the area under the eval curve up to that step divided by its span \
         (the mean return over the run, in tasks). AUC after switch-on: the same from the dataset's \
         planner switch-on step (`online.planner_start`, the earliest of its runs) to the common step, \
         for every method alike; – before a planner has acted. Env steps to k tasks: the first evaluation with a \
         return of k or more on each run's whole curve, mean over the seeds that reached it (k/n reached). \
         Skill pretraining: the `pretrain.out_dir` the runs used (one for all seeds with \
         `--share-pretraining`; kitchen-partial's runs use kitchen-mixed's, the same episodes). \
         Skill weights: the first 8 hex digits of the SHA-256 of the skill weights each seed's run was \
         trained on (from its checkpoint, or the record's `provenance.json`); one pretraining folder with \
         two values means the pretraining ran again in between (after a lost machine); unknown: a run \
         copied into the record before it kept `provenance.json`.\n\n\
         | dataset | method | seeds | compared at env step | return (mean [95% CI]) | AUC (mean [95% CI]) \
         | AUC after switch-on | env steps to 1 task | to 2 tasks | to 3 tasks | last env step | skill pretraining \
         | skill weights |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n"
    );
    for r in table_rows(grid) {
        let reach: Vec<String> = r
            .reach
            .iter()
            .map(|(m, k)| match m {
                Some(m) => format!("{m:.0} ({k}/{})", r.seeds),
                None => format!("– (0/{})", r.seeds),
            })
            .collect();
        let last = match r.last_env_step {
            (lo, hi) if lo == hi => lo.to_string(),
            (lo, hi) => format!("{lo}–{hi}"),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {last} | {} | {} |\n",
            markdown_cell(&r.dataset),
            markdown_cell(&r.method),
            r.seeds,
            r.compared_at,
            interval_cell(r.final_return),
            interval_cell(r.auc),
            interval_cell(r.auc_after_switch_on),
            reach.join(" | "),
            markdown_cell(&r.pretraining_cell()),
            markdown_cell(&r.weights_cell())
        ));
    }
    s.push_str(&crate::run_table::run_table(grid));
    let source = if grid.from_manifest {
        format!("expected from {MANIFEST_FILE}")
    } else {
        format!("no {MANIFEST_FILE}: expected every dataset × method × seed found in the folders")
    };
    s.push_str(&format!("\n### Missing runs ({source})\n\n{}", gap_lines(&grid.missing)));
    if grid.from_manifest {
        s.push_str(&format!("\n### Unfinished runs (partial curves)\n\n{}", gap_lines(&grid.unfinished)));
    }
    if !grid.notes.is_empty() {
        s.push_str("\n### Notes\n\n");
        for n in &grid.notes {
            s.push_str(&format!("- {n}\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pretraining_cell_says_shared_or_one_per_seed() {
        let p = |names: &[&str]| names.iter().map(|n| n.to_string()).collect::<Vec<_>>();
        assert_eq!(pretraining_cell(&[], 3), "–");
        assert_eq!(pretraining_cell(&p(&["m/pretrain-seed1"]), 1), "m/pretrain-seed1");
        assert_eq!(pretraining_cell(&p(&["m/pretrain-seed1"]), 3), "m/pretrain-seed1 (shared)");
        assert_eq!(pretraining_cell(&p(&["a", "b", "c"]), 3), "one per seed");
        assert_eq!(pretraining_cell(&p(&["a", "b"]), 3), "a, b");
    }

    #[test]
    fn the_weights_cell_groups_the_seeds_by_weights() {
        let (a, b) = (Some("8592fde99a2b".to_string()), Some("596cfbaea62b".to_string()));
        assert_eq!(weights_cell(&[]), "–");
        assert_eq!(weights_cell(&[(1, a.clone())]), "8592fde9");
        assert_eq!(weights_cell(&[(1, None)]), "unknown");
        assert_eq!(weights_cell(&[(1, a.clone()), (2, a.clone())]), "8592fde9 (all)");
        assert_eq!(weights_cell(&[(1, None), (2, None)]), "unknown (seeds 1, 2)");
        assert_eq!(
            weights_cell(&[(1, None), (2, a.clone()), (3, b), (4, a)]),
            "unknown (seed 1), 8592fde9 (seeds 2, 4), 596cfbae (seed 3)"
        );
    }

    #[test]
    fn truncation_interpolates_the_end() {
        let p = |env_step, ret| EvalPoint { env_step, skill_step: env_step / 100, ret };
        let run = vec![p(0, 0.0), p(1000, 1.0), p(2000, 3.0)];
        assert_eq!(truncate_at(&run, 1000), vec![p(0, 0.0), p(1000, 1.0)]);
        let half = truncate_at(&run, 1500);
        assert_eq!(half.last().map(|q| (q.env_step, q.ret)), Some((1500, 2.0)));
        assert!(truncate_at(&run, 2500).is_empty());
    }

    #[test]
    fn a_window_interpolates_both_ends() {
        let p = |env_step, ret| EvalPoint { env_step, skill_step: env_step / 100, ret };
        let run = vec![p(0, 0.0), p(1000, 1.0), p(2000, 3.0), p(3000, 3.0)];
        let w: Vec<(u64, f64)> = window(&run, 500, 2500).iter().map(|q| (q.env_step, q.ret)).collect();
        assert_eq!(w, vec![(500, 0.5), (1000, 1.0), (2000, 3.0), (2500, 3.0)]);
        let exact: Vec<u64> = window(&run, 1000, 2000).iter().map(|q| q.env_step).collect();
        assert_eq!(exact, vec![1000, 2000]);
        // (0.5 + 1) / 2 · 500 + (1 + 3) / 2 · 1000 + 3 · 500 = 3875, over 2000 steps.
        assert!((area_under_curve(&window(&run, 500, 2500)).unwrap() - 3875.0 / 2000.0).abs() < 1e-12);
        assert!(window(&run, 2500, 3500).is_empty());
        assert!(window(&run, 3000, 3000).is_empty());
    }
}
