//! The per-run table below the figure's table: every run with a curve, each to its own last
//! evaluation. The method table compares the seeds at the dataset's common step, which a
//! run that has just started pulls down to its own; this table keeps every run's whole
//! curve in view: final return, mean of the last [`LAST_K`] evaluations, area under the
//! curve, area after switch-on (from the dataset's earliest `online.planner_start` to the
//! run's last evaluation, for every method alike) and whether the run has finished.

use crate::figure_table::{markdown_cell, window};
use crate::grid_runs::{GridRun, GridRuns};
use crate::summary::{LAST_K, area_under_curve, final_return, mean_last};

/// One run, to its last evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRow {
    pub dataset: String,
    pub method: String,
    pub seed: u64,
    pub last_env_step: u64,
    pub final_return: Option<f64>,
    pub mean_last: Option<f64>,
    pub auc: Option<f64>,
    /// `None` when the dataset has no planner or the run has not passed its switch-on step.
    pub auc_after_switch_on: Option<f64>,
    /// `Some(true)`: the manifest's unfinished runs do not list it; `None`: no manifest.
    pub finished: Option<bool>,
}

/// Every run of the grid, in panel, method and seed order.
pub fn run_rows(grid: &GridRuns) -> Vec<RunRow> {
    let mut rows = Vec::new();
    for d in &grid.datasets {
        let start = d.planner_start();
        for m in &d.methods {
            for run @ GridRun { seed, points, .. } in &m.runs {
                let last_env_step = run.last_env_step();
                let unfinished =
                    grid.unfinished.iter().any(|g| g.dataset == d.dataset && g.method == m.method && g.seed == *seed);
                rows.push(RunRow {
                    dataset: d.dataset.clone(),
                    method: m.method.clone(),
                    seed: *seed,
                    last_env_step,
                    final_return: final_return(points),
                    mean_last: mean_last(points, LAST_K),
                    auc: area_under_curve(points),
                    auc_after_switch_on: start.and_then(|s| area_under_curve(&window(points, s, last_env_step))),
                    finished: grid.from_manifest.then_some(!unfinished),
                });
            }
        }
    }
    rows
}

/// The section's markdown: a heading, one sentence on what it shows, the table.
pub fn run_table(grid: &GridRuns) -> String {
    let mut s = format!(
        "\n### Runs, each to its last evaluation\n\n\
         Each run's own curve, however far it has got (the table above compares the seeds at the common \
         step): final return, mean of the last {LAST_K} evaluations, AUC to the run's last evaluation, AUC \
         after switch-on from the dataset's switch-on step to it.\n\n\
         | dataset | method | seed | last env step | final return | mean of last {LAST_K} | AUC | AUC after switch-on | state |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---|\n"
    );
    let num = |x: Option<f64>, digits: usize| x.map_or("–".into(), |x| format!("{x:.digits$}"));
    for r in run_rows(grid) {
        let state = match r.finished {
            Some(true) => "finished",
            Some(false) => "unfinished",
            None => "–",
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {state} |\n",
            markdown_cell(&r.dataset),
            markdown_cell(&r.method),
            r.seed,
            r.last_env_step,
            num(r.final_return, 1),
            num(r.mean_last, 2),
            num(r.auc, 2),
            num(r.auc_after_switch_on, 2),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EvalPoint;
    use crate::grid_runs::{DatasetRuns, Gap, MethodRuns, Planner};
    use std::path::PathBuf;

    fn run(seed: u64, rets: &[f64], planner_start: Option<u64>) -> GridRun {
        let points = rets
            .iter()
            .enumerate()
            .map(|(k, &ret)| EvalPoint { env_step: 1000 * k as u64, skill_step: 250 * k as u64 + 1, ret })
            .collect();
        let planner = planner_start.map(|start| Planner { name: "cem".into(), start });
        GridRun { seed, dir: PathBuf::new(), points, planner, pretraining: None, skills_weights: None }
    }

    fn grid(from_manifest: bool) -> GridRuns {
        let supe = MethodRuns { method: "supe".into(), runs: vec![run(1, &[0.0, 1.0, 2.0, 2.0], None)] };
        let mosaud = MethodRuns { method: "mosaud".into(), runs: vec![run(2, &[0.0, 0.0, 3.0], Some(1000))] };
        let unfinished = vec![Gap { dataset: "d".into(), method: "mosaud".into(), seed: 2, why: "at 2000".into() }];
        GridRuns {
            dir: PathBuf::new(),
            datasets: vec![DatasetRuns { dataset: "d".into(), methods: vec![supe, mosaud] }],
            from_manifest,
            missing: Vec::new(),
            unfinished: if from_manifest { unfinished } else { Vec::new() },
            notes: Vec::new(),
        }
    }

    #[test]
    fn each_run_is_taken_to_its_own_last_evaluation() {
        let rows = run_rows(&grid(true));
        let supe = &rows[0];
        assert_eq!((supe.method.as_str(), supe.seed, supe.last_env_step), ("supe", 1, 3000));
        assert_eq!((supe.final_return, supe.mean_last, supe.finished), (Some(2.0), Some(5.0 / 3.0), Some(true)));
        // (0.5 + 1.5 + 2) · 1000 / 3000, and from the switch-on step 1000: (1.5 + 2) · 1000 / 2000.
        assert!((supe.auc.unwrap() - 4.0 / 3.0).abs() < 1e-12);
        assert!((supe.auc_after_switch_on.unwrap() - 1.75).abs() < 1e-12);
        let mosaud = &rows[1];
        assert_eq!((mosaud.last_env_step, mosaud.final_return, mosaud.finished), (2000, Some(3.0), Some(false)));
        assert!((mosaud.auc.unwrap() - 0.75).abs() < 1e-12);
        assert!((mosaud.auc_after_switch_on.unwrap() - 1.5).abs() < 1e-12);
    }

    #[test]
    fn the_markdown_has_a_row_per_run_and_no_state_without_a_manifest() {
        let md = run_table(&grid(true));
        assert!(md.contains("| d | supe | 1 | 3000 | 2.0 | 1.67 | 1.33 | 1.75 | finished |"), "{md}");
        assert!(md.contains("| d | mosaud | 2 | 2000 | 3.0 | 1.00 | 0.75 | 1.50 | unfinished |"), "{md}");
        let md = run_table(&grid(false));
        assert!(md.contains("| d | mosaud | 2 | 2000 | 3.0 | 1.00 | 0.75 | 1.50 | – |"), "{md}");
    }
}
