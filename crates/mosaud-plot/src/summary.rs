//! The numbers of a results table: per run its final return (the last evaluation), the
//! mean of its last [`LAST_K`] evaluations (less noisy than one evaluation of a few
//! episodes), the area under its curve ([`area_under_curve`], as a mean return) and the env
//! steps it took to reach 1, 2 and 3 tasks ([`steps_to_reach`]); per group (e.g. the seeds of
//! one method) the mean and sample standard deviation of each over its runs, as a markdown
//! table.

use crate::EvalPoint;
use std::fmt;

/// How many of the last evaluations `mean of last k evals` averages.
pub const LAST_K: usize = 3;

/// The return of the run's last evaluation (by env step); `None` for a run without any.
pub fn final_return(run: &[EvalPoint]) -> Option<f64> {
    run.iter().max_by_key(|p| p.env_step).map(|p| p.ret)
}

/// The mean return of the run's last `k` evaluations, or of all of them when it has fewer;
/// `None` when it has none (or `k` is 0). `run` is sorted by env step, as
/// [`read_eval_csv`](crate::read_eval_csv) returns it.
pub fn mean_last(run: &[EvalPoint], k: usize) -> Option<f64> {
    let tail = &run[run.len().saturating_sub(k)..];
    (!tail.is_empty()).then(|| tail.iter().map(|p| p.ret).sum::<f64>() / tail.len() as f64)
}

/// The area under the run's curve (trapezoids between evaluations) divided by its span of
/// env steps: the mean return over the run, in tasks, so that 1.0 is "one task all the
/// way". Comparable between runs over the same span only. `None` for fewer than two
/// evaluations. `run` is sorted by env step.
pub fn area_under_curve(run: &[EvalPoint]) -> Option<f64> {
    let (first, last) = (run.first()?, run.last()?);
    let span = last.env_step.checked_sub(first.env_step).filter(|&d| d > 0)? as f64;
    let area: f64 = run.windows(2).map(|w| (w[1].env_step - w[0].env_step) as f64 * (w[0].ret + w[1].ret) / 2.0).sum();
    Some(area / span)
}

/// The env step of the run's first evaluation with a return of at least `tasks`, if any.
pub fn steps_to_reach(run: &[EvalPoint], tasks: f64) -> Option<u64> {
    run.iter().find(|p| p.ret >= tasks).map(|p| p.env_step)
}

/// The task counts [`GroupSummary::reach`] reports the env steps to.
pub const REACH_TASKS: [f64; 3] = [1.0, 2.0, 3.0];

/// The mean of some values and their sample standard deviation (divisor n − 1), which is
/// `None` for a single value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanStd {
    pub mean: f64,
    pub std: Option<f64>,
    pub n: usize,
}

impl MeanStd {
    /// `None` for no values.
    pub fn of(xs: &[f64]) -> Option<Self> {
        let n = xs.len();
        if n == 0 {
            return None;
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = (n >= 2).then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
        Some(Self { mean, std, n })
    }
}

/// `2.67 ± 1.53`; `3.00 ± –` when there is one value (no standard deviation).
impl fmt::Display for MeanStd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.std {
            Some(s) => write!(f, "{:.2} ± {s:.2}", self.mean),
            None => write!(f, "{:.2} ± –", self.mean),
        }
    }
}

/// One row of the table: a group of runs under one label.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupSummary {
    pub label: String,
    /// Runs with at least one evaluation.
    pub runs: usize,
    pub final_return: MeanStd,
    /// Over the runs' [`mean_last`] with `k` = [`LAST_K`].
    pub mean_last: MeanStd,
    /// Over the runs' [`area_under_curve`] (runs with two evaluations or more).
    pub auc: Option<MeanStd>,
    /// Per [`REACH_TASKS`] entry: the mean env steps over the runs that reached it (with
    /// their count), `None` when none did.
    pub reach: [Option<MeanStd>; 3],
    /// The smallest and the largest last env step over the runs (equal when the runs are
    /// equally far).
    pub last_env_step: (u64, u64),
}

impl GroupSummary {
    /// The summary of `runs` (each sorted by env step); runs without evaluations are left
    /// out, and a group with none gives `None`.
    pub fn of(label: &str, runs: &[Vec<EvalPoint>]) -> Option<Self> {
        let runs: Vec<&Vec<EvalPoint>> = runs.iter().filter(|r| !r.is_empty()).collect();
        let finals: Vec<f64> = runs.iter().filter_map(|r| final_return(r)).collect();
        let lasts: Vec<f64> = runs.iter().filter_map(|r| mean_last(r, LAST_K)).collect();
        let aucs: Vec<f64> = runs.iter().filter_map(|r| area_under_curve(r)).collect();
        let reach = REACH_TASKS.map(|k| {
            let steps: Vec<f64> = runs.iter().filter_map(|r| steps_to_reach(r, k)).map(|s| s as f64).collect();
            MeanStd::of(&steps)
        });
        let steps = runs.iter().filter_map(|r| r.iter().map(|p| p.env_step).max());
        let last_env_step = steps
            .fold(None, |acc: Option<(u64, u64)>, s| Some(acc.map_or((s, s), |(lo, hi)| (lo.min(s), hi.max(s)))))?;
        Some(Self {
            label: label.to_string(),
            runs: runs.len(),
            final_return: MeanStd::of(&finals)?,
            mean_last: MeanStd::of(&lasts)?,
            auc: MeanStd::of(&aucs),
            reach,
            last_env_step,
        })
    }
}

/// The markdown table of `groups`, one row each in the given order, ending with a newline.
/// A steps-to-reach cell is the mean over the runs that reached it, with `(n/m)` when only
/// n of the m runs did, and `–` when none did.
pub fn markdown_table(groups: &[GroupSummary]) -> String {
    let mut s = format!(
        "| group | runs | final return (mean ± std) | mean of last {LAST_K} evals (mean ± std) | area under the curve (mean return) | env steps to 1 / 2 / 3 tasks | last env step |\n\
         |---|---:|---:|---:|---:|---:|---:|\n"
    );
    for g in groups {
        let steps = match g.last_env_step {
            (lo, hi) if lo == hi => lo.to_string(),
            (lo, hi) => format!("{lo}–{hi}"),
        };
        let auc = g.auc.map_or("–".to_string(), |a| a.to_string());
        let reach: Vec<String> = g
            .reach
            .iter()
            .map(|r| match r {
                None => "–".to_string(),
                Some(m) if m.n == g.runs => format!("{:.0}", m.mean),
                Some(m) => format!("{:.0} ({}/{})", m.mean, m.n, g.runs),
            })
            .collect();
        let label = g.label.replace('|', "\\|");
        s.push_str(&format!(
            "| {label} | {} | {} | {} | {auc} | {} | {steps} |\n",
            g.runs,
            g.final_return,
            g.mean_last,
            reach.join(" / ")
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run with evaluations every 1000 env steps (10 skill steps) returning `rets`.
    fn run(rets: &[f64]) -> Vec<EvalPoint> {
        rets.iter()
            .enumerate()
            .map(|(i, &ret)| EvalPoint { env_step: 1000 * (i as u64 + 1), skill_step: 10 * (i as u64 + 1), ret })
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-4
    }

    #[test]
    fn one_run_final_and_mean_of_the_last_three() {
        let a = run(&[0.0, 1.0, 2.0, 3.0]);
        assert_eq!(final_return(&a), Some(3.0));
        assert_eq!(mean_last(&a, 3), Some(2.0)); // (1 + 2 + 3) / 3
        assert_eq!(mean_last(&run(&[1.0, 2.0]), 3), Some(1.5)); // fewer than 3: all of them
        assert_eq!(final_return(&[]), None);
        assert_eq!(mean_last(&[], 3), None);
    }

    #[test]
    fn a_group_of_three_runs_by_hand() {
        // finals 3, 4, 1: mean 8/3 = 2.6667; squared deviations 1/9 + 16/9 + 25/9 = 42/9,
        // / (3 − 1) = 7/3, std = 1.5275. Last three: 2, 8/3, 1: mean 17/9 = 1.8889; squared
        // deviations 1/81 + 49/81 + 64/81 = 114/81, / 2 = 57/81, std = 0.8389.
        let runs = vec![run(&[0.0, 1.0, 2.0, 3.0]), run(&[0.0, 2.0, 2.0, 4.0]), run(&[1.0, 1.0])];
        let g = GroupSummary::of("sac", &runs).unwrap();
        assert_eq!(g.runs, 3);
        assert!(close(g.final_return.mean, 2.6667) && close(g.final_return.std.unwrap(), 1.5275), "{g:?}");
        assert!(close(g.mean_last.mean, 1.8889) && close(g.mean_last.std.unwrap(), 0.8389), "{g:?}");
        assert_eq!(g.last_env_step, (2000, 4000));
        // AUC (trapezoids / span): run 1 (0.5 + 1.5 + 2.5) · 1000 / 3000 = 1.5; run 2
        // (1 + 2 + 3) / 3 = 2; run 3 1. Mean 1.5, std 0.5.
        let auc = g.auc.unwrap();
        assert!(close(auc.mean, 1.5) && close(auc.std.unwrap(), 0.5), "{auc:?}");
        // Reach 1 task: 2000, 2000, 1000 (mean 1666.7); 2 tasks: 3000, 2000 (2 of 3); 3: 4000, 4000 (2 of 3).
        let reach: Vec<(f64, usize)> = g.reach.iter().map(|r| r.map_or((0.0, 0), |m| (m.mean, m.n))).collect();
        assert!(close(reach[0].0, 5000.0 / 3.0) && reach[0].1 == 3, "{reach:?}");
        assert_eq!((reach[1], reach[2]), ((2500.0, 2), (4000.0, 2)));
        let table = markdown_table(&[g]);
        assert!(
            table.contains(
                "| sac | 3 | 2.67 ± 1.53 | 1.89 ± 0.84 | 1.50 ± 0.50 | 1667 / 2500 (2/3) / 4000 (2/3) | 2000–4000 |"
            ),
            "{table}"
        );
    }

    #[test]
    fn a_group_of_one_run_has_no_std() {
        let g = GroupSummary::of("solo|x", &[run(&[0.0, 1.0, 2.0, 3.0]), Vec::new()]).unwrap();
        assert_eq!(g.runs, 1);
        assert_eq!(g.final_return, MeanStd { mean: 3.0, std: None, n: 1 });
        let table = markdown_table(&[g]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[0],
            "| group | runs | final return (mean ± std) | mean of last 3 evals (mean ± std) | area under the curve (mean return) | env steps to 1 / 2 / 3 tasks | last env step |"
        );
        assert_eq!(lines[2], "| solo\\|x | 1 | 3.00 ± – | 2.00 ± – | 1.50 ± – | 2000 / 3000 / 4000 | 4000 |");
        assert_eq!(area_under_curve(&run(&[2.0])), None, "one evaluation has no area");
        assert_eq!(steps_to_reach(&run(&[0.0, 0.5]), 1.0), None);
        assert_eq!(GroupSummary::of("empty", &[Vec::new()]), None);
    }
}
