//! The runs of a results grid, as `cargo xtask reproduce-figure1` lays them out:
//! `<out>/<dataset>/<method>-seed<S>/` with `eval.csv` (the curve) and `config.toml` (the
//! resolved config, for the planner and its switch-on step), and the runs that are missing
//! or not finished: expected from `<out>/manifest.json` when there is one, else every
//! dataset × method × seed found anywhere in the grid.
//!
//! A grid still running is normal input: a run folder without evaluations, or whose
//! `eval.csv` cannot be parsed, is listed as missing (with the reason) instead of stopping the
//! figure.

use crate::grid_manifest::{ExpectedRun, MANIFEST_FILE, read_manifest};
pub use crate::run_config::{CONFIG_FILE, Planner};
use crate::run_config::{RunConfig, read_run_config};
use crate::run_provenance::skills_weights_sha256;
use crate::runs::EVAL_FILE;
use crate::{EvalPoint, PlotError, read_eval_csv};
use std::path::{Path, PathBuf};

/// The paper's panel order; other dataset folders follow, by name.
pub const PANEL_ORDER: [&str; 3] = ["kitchen-mixed", "kitchen-partial", "kitchen-complete"];
/// The order of the grid's built-in methods when there is no manifest; others follow, by name.
pub const METHOD_ORDER: [&str; 5] = ["supe", "mosaud", "mosaud-noise-free", "mosaud-tdmpc", "mosaud-mppi"];

/// One seed of a method on a dataset, with at least one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct GridRun {
    pub seed: u64,
    pub dir: PathBuf,
    /// Sorted by env step, never empty.
    pub points: Vec<EvalPoint>,
    /// `None` for `online.planner = "none"` (or a run without a readable config.toml).
    pub planner: Option<Planner>,
    /// The skill pretraining the run used (`pretrain.out_dir`, its last two components:
    /// `kitchen-mixed/pretrain-seed1`); `None` without a readable config.toml.
    pub pretraining: Option<String>,
    /// The SHA-256 (hex) of the skill weights the run used ([`crate::run_provenance`]);
    /// `None` when unknown (a record copied before it kept `provenance.json`).
    pub skills_weights: Option<String>,
}

impl GridRun {
    pub fn last_env_step(&self) -> u64 {
        self.points.last().map_or(0, |p| p.env_step)
    }
}

/// The seeds of one method on one dataset, by seed.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodRuns {
    pub method: String,
    pub runs: Vec<GridRun>,
}

impl MethodRuns {
    /// The distinct planner switch-on steps of the runs, ascending (empty: no planner).
    pub fn planner_starts(&self) -> Vec<u64> {
        let mut s: Vec<u64> = self.runs.iter().filter_map(|r| r.planner.as_ref().map(|p| p.start)).collect();
        s.sort_unstable();
        s.dedup();
        s
    }

    pub fn curves(&self) -> Vec<Vec<EvalPoint>> {
        self.runs.iter().map(|r| r.points.clone()).collect()
    }
}

/// One panel: the methods with runs on one dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetRuns {
    pub dataset: String,
    pub methods: Vec<MethodRuns>,
}

impl DatasetRuns {
    /// The last env step every run of the dataset has reached: where its methods compare.
    pub fn common_step(&self) -> u64 {
        self.methods.iter().flat_map(|m| &m.runs).map(GridRun::last_env_step).min().unwrap_or(0)
    }

    /// The earliest planner switch-on step of the dataset's runs (`None`: no run plans): where
    /// the table's after-switch-on area starts, for every method alike.
    pub fn planner_start(&self) -> Option<u64> {
        self.methods.iter().flat_map(MethodRuns::planner_starts).min()
    }
}

/// A run that is expected but has no curve yet, or has not finished.
#[derive(Clone, Debug, PartialEq)]
pub struct Gap {
    pub dataset: String,
    pub method: String,
    pub seed: u64,
    /// `no run folder`, `no evaluations yet`, `at 40000 of 60000 env steps`, ….
    pub why: String,
}

/// Everything the figure and its table need.
#[derive(Clone, Debug, PartialEq)]
pub struct GridRuns {
    pub dir: PathBuf,
    /// In panel order; only datasets with at least one evaluated run.
    pub datasets: Vec<DatasetRuns>,
    /// Whether the expected runs came from manifest.json (else: inferred from the folders).
    pub from_manifest: bool,
    /// Expected runs without a curve.
    pub missing: Vec<Gap>,
    /// Runs with a curve that the manifest says are not done (partial curves).
    pub unfinished: Vec<Gap>,
    /// Things worth knowing that are no error (an unreadable manifest, a config without a planner).
    pub notes: Vec<String>,
}

/// What was found in one `<dataset>/<method>-seed<S>` folder.
enum Found {
    Run(GridRun),
    Gap(String),
}

/// `mosaud-seed3` → (`mosaud`, 3); `None` for other names (and `pretrain-seed<S>`).
fn parse_run_name(name: &str) -> Option<(String, u64)> {
    let (method, seed) = name.rsplit_once("-seed")?;
    let seed = seed.parse().ok().filter(|_| seed.chars().all(|c| c.is_ascii_digit()))?;
    (!method.is_empty() && method != "pretrain").then(|| (method.to_string(), seed))
}

fn read_run(dir: &Path, seed: u64, notes: &mut Vec<String>) -> Found {
    let csv = dir.join(EVAL_FILE);
    if !csv.is_file() {
        return Found::Gap("no evaluations yet (no eval.csv)".into());
    }
    let points = match read_eval_csv(&csv) {
        Ok(p) if p.is_empty() => return Found::Gap("no evaluations yet (eval.csv has only its header)".into()),
        Ok(p) => p,
        Err(e) => return Found::Gap(format!("unreadable: {e}")),
    };
    let config = read_run_config(dir).unwrap_or_else(|e| {
        notes.push(format!("{e}: no planner switch-on mark for this run"));
        RunConfig::default()
    });
    let RunConfig { planner, pretraining } = config;
    let skills_weights = skills_weights_sha256(dir).unwrap_or_else(|e| {
        notes.push(format!("{e}: its skill weights are shown as unknown"));
        None
    });
    Found::Run(GridRun { seed, dir: dir.to_path_buf(), points, planner, pretraining, skills_weights })
}

/// The sub-folders of `dir`, by name (unreadable entries are skipped).
fn sub_dirs(dir: &Path) -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .collect();
    out.sort();
    out
}

/// The position of `name` in `order`, or after all of them (then by name).
fn rank<'a>(order: &[&str], name: &'a str) -> (usize, &'a str) {
    (order.iter().position(|o| *o == name).unwrap_or(order.len()), name)
}

/// The error for a folder without runs, with the layout it should have.
fn no_runs(dir: &Path, detail: &str) -> PlotError {
    PlotError::NoGridRuns { dir: dir.to_path_buf(), detail: detail.to_string() }
}

/// Loads the grid in `dir`. Fails only when `dir` is no folder or holds no run folder at all;
/// everything else (missing, unreadable or unfinished runs) is reported in the result.
pub fn load_grid(dir: &Path) -> Result<GridRuns, PlotError> {
    if !dir.is_dir() {
        return Err(no_runs(dir, "does not exist or is not a folder"));
    }
    let mut notes = Vec::new();
    let expected = read_manifest(&dir.join(MANIFEST_FILE)).unwrap_or_else(|e| {
        notes.push(format!("{e}: the missing runs below are inferred from the folders instead"));
        None
    });
    // (dataset, method, seed, found) for every run folder.
    let mut found: Vec<(String, String, u64, Found)> = Vec::new();
    for (dataset, ddir) in sub_dirs(dir) {
        for (name, rdir) in sub_dirs(&ddir) {
            let Some((method, seed)) = parse_run_name(&name) else { continue };
            if rdir.join(EVAL_FILE).exists() || rdir.join(CONFIG_FILE).exists() {
                let f = read_run(&rdir, seed, &mut notes);
                found.push((dataset.clone(), method, seed, f));
            }
        }
    }
    if found.is_empty() {
        let own = sub_dirs(dir).iter().any(|(n, d)| parse_run_name(n).is_some() && d.join(EVAL_FILE).is_file());
        let detail = if own {
            "holds run folders itself: pass the grid's folder, the one above the dataset folders"
        } else {
            "holds no run folders"
        };
        return Err(no_runs(dir, detail));
    }

    // The expected runs: the manifest's, or every dataset × method × seed seen.
    let from_manifest = expected.is_some();
    let expected: Vec<ExpectedRun> = expected.unwrap_or_else(|| {
        let keys = found.iter().map(|(d, m, s, _)| (d.as_str(), m.as_str(), *s));
        ExpectedRun::every_combination(keys)
    });
    let method_order: Vec<String> = if from_manifest {
        let mut o: Vec<String> = Vec::new();
        for e in &expected {
            if !o.contains(&e.method) {
                o.push(e.method.clone());
            }
        }
        o
    } else {
        METHOD_ORDER.iter().map(|s| s.to_string()).collect()
    };
    let method_order: Vec<&str> = method_order.iter().map(String::as_str).collect();

    let (mut missing, mut unfinished) = (Vec::new(), Vec::new());
    for e in &expected {
        let hit = found.iter().find(|(d, m, s, _)| *d == e.dataset && *m == e.method && *s == e.seed);
        let state = e.describe_state();
        let gap = |why: String| Gap { dataset: e.dataset.clone(), method: e.method.clone(), seed: e.seed, why };
        match hit.map(|h| &h.3) {
            None => {
                missing.push(gap(state.map_or("no run folder".into(), |s| format!("no run folder; manifest: {s}"))))
            }
            Some(Found::Gap(why)) => {
                missing.push(gap(state.map_or(why.clone(), |s| format!("{why}; manifest: {s}"))));
            }
            Some(Found::Run(run)) => {
                let done = e.state.as_deref() == Some("done");
                if let Some(total) = e.max_env_steps.filter(|&t| !done && run.last_env_step() < t) {
                    let at = format!("at {} of {total} env steps", run.last_env_step());
                    unfinished.push(gap(state.map_or(at.clone(), |s| format!("{at}; manifest: {s}"))));
                }
            }
        }
    }

    // The runs with curves, by panel, method and seed.
    let mut datasets: Vec<DatasetRuns> = Vec::new();
    for (dataset, method, _, f) in found {
        let Found::Run(run) = f else { continue };
        let di = match datasets.iter().position(|d| d.dataset == dataset) {
            Some(i) => i,
            None => {
                datasets.push(DatasetRuns { dataset: dataset.clone(), methods: Vec::new() });
                datasets.len() - 1
            }
        };
        let methods = &mut datasets[di].methods;
        match methods.iter_mut().find(|m| m.method == method) {
            Some(m) => m.runs.push(run),
            None => methods.push(MethodRuns { method, runs: vec![run] }),
        }
    }
    if datasets.is_empty() {
        let list: Vec<String> =
            missing.iter().map(|g| format!("{}/{}-seed{}: {}", g.dataset, g.method, g.seed, g.why)).collect();
        return Err(no_runs(dir, &format!("has run folders but none with evaluations yet ({})", list.join("; "))));
    }
    datasets.sort_by(|a, b| rank(&PANEL_ORDER, &a.dataset).cmp(&rank(&PANEL_ORDER, &b.dataset)));
    for d in &mut datasets {
        d.methods.sort_by(|a, b| rank(&method_order, &a.method).cmp(&rank(&method_order, &b.method)));
        for m in &mut d.methods {
            m.runs.sort_by_key(|r| r.seed);
        }
    }
    fn key<'a>(g: &'a Gap, methods: &[&str]) -> ((usize, &'a str), (usize, &'a str), u64) {
        (rank(&PANEL_ORDER, &g.dataset), rank(methods, &g.method), g.seed)
    }
    missing.sort_by(|a, b| key(a, &method_order).cmp(&key(b, &method_order)));
    unfinished.sort_by(|a, b| key(a, &method_order).cmp(&key(b, &method_order)));
    Ok(GridRuns { dir: dir.to_path_buf(), datasets, from_manifest, missing, unfinished, notes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_folder_names() {
        assert_eq!(parse_run_name("mosaud-tdmpc-seed12"), Some(("mosaud-tdmpc".into(), 12)));
        assert_eq!(parse_run_name("pretrain-seed1"), None);
        assert_eq!(parse_run_name("supe-seed+1"), None);
        assert_eq!(parse_run_name("-seed1"), None);
        assert_eq!(parse_run_name("logs"), None);
    }
}
