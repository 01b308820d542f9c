//! A grid's record: the small files the figure is drawn from (each run's `eval.csv`,
//! `config.toml` and `provenance.json`, the skill weights it was trained on, and the grid's
//! `manifest.json`), copied into another folder in the same layout. A results folder holds
//! checkpoints and replays of many megabytes and lives outside version control; the record is
//! a few kilobytes per run and can be committed beside the figure, so that
//! `mosaud figure --runs <record>` redraws it (and recomputes its table) after the results
//! folder is gone. A copy never shortens a curve the record has.

use crate::PlotError;
use crate::grid_manifest::MANIFEST_FILE;
use crate::grid_runs::{CONFIG_FILE, GridRuns};
use crate::run_provenance::{PROVENANCE_FILE, provenance_json};
use crate::runs::EVAL_FILE;
use std::path::{Path, PathBuf};

/// A run whose curve in the record is longer than the grid's, left as the record has it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeptRun {
    /// `<dataset>/<method>-seed<S>`.
    pub run: String,
    pub record_evaluations: usize,
    pub grid_evaluations: usize,
}

/// What [`copy_grid_record`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecordCopy {
    pub written: Vec<PathBuf>,
    pub kept: Vec<KeptRun>,
}

/// Copies the record of `grid` (loaded from `grid.dir`) into `dest`, atomically file by file.
/// Only the runs with a curve are copied; files already in `dest` for other runs are left
/// alone, and so is a run whose curve in `dest` is longer than the grid's (listed in `kept`):
/// a run started again from env step 0, its checkpoint lost with a machine, would otherwise
/// replace the longer curve, which may be the only copy left. `dest` must not be the grid's
/// own folder.
pub fn copy_grid_record(grid: &GridRuns, dest: &Path) -> Result<RecordCopy, PlotError> {
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if same(&grid.dir, dest) {
        return Err(PlotError::Invalid(format!(
            "the record folder {} is the grid's own folder: name another one, e.g. docs/figure1-runs",
            dest.display()
        )));
    }
    let mut copy = RecordCopy::default();
    let mut write = |to: PathBuf, bytes: &[u8]| -> Result<(), PlotError> {
        mosaud_base::atomic::atomic_write(&to, bytes)?;
        copy.written.push(to);
        Ok(())
    };
    let read = |from: PathBuf| std::fs::read(&from).map_err(|source| PlotError::Read { path: from, source });
    for dataset in &grid.datasets {
        for method in &dataset.methods {
            for run in &method.runs {
                let name = format!("{}/{}-seed{}", dataset.dataset, method.method, run.seed);
                let to = dest.join(&name);
                let record_evaluations = evaluations_in(&to.join(EVAL_FILE));
                if record_evaluations > run.points.len() {
                    copy.kept.push(KeptRun { run: name, record_evaluations, grid_evaluations: run.points.len() });
                    continue;
                }
                write(to.join(EVAL_FILE), &read(run.dir.join(EVAL_FILE))?)?;
                if run.dir.join(CONFIG_FILE).is_file() {
                    write(to.join(CONFIG_FILE), &read(run.dir.join(CONFIG_FILE))?)?;
                }
                if let Some(bytes) = provenance_json(&run.dir).map_err(PlotError::Invalid)? {
                    write(to.join(PROVENANCE_FILE), &bytes)?;
                }
            }
        }
    }
    if grid.dir.join(MANIFEST_FILE).is_file() {
        let mut manifest = read(grid.dir.join(MANIFEST_FILE))?;
        let kept = dest.join(MANIFEST_FILE);
        if kept.is_file() {
            manifest = merge_manifests(&manifest, &read(kept.clone())?).map_err(|e| {
                PlotError::Invalid(format!("{} and {}: {e}", grid.dir.join(MANIFEST_FILE).display(), kept.display()))
            })?;
        }
        write(dest.join(MANIFEST_FILE), &manifest)?;
    }
    Ok(copy)
}

/// The grid's manifest with the steps that only the record's lists appended (as the record
/// has them): a grid invoked for fewer methods or datasets since (after a lost machine, say)
/// does not drop the record's other expected runs.
fn merge_manifests(grid: &[u8], record: &[u8]) -> Result<Vec<u8>, String> {
    let parse = |b: &[u8]| serde_json::from_slice::<serde_json::Value>(b).map_err(|e| format!("not JSON: {e}"));
    let (mut grid, record) = (parse(grid)?, parse(record)?);
    let id = |s: &serde_json::Value| s.get("id").and_then(|v| v.as_str()).map(String::from);
    let Some(steps) = grid.get_mut("steps").and_then(|v| v.as_array_mut()) else {
        return Err("the grid's manifest has no `steps` list".into());
    };
    let known: Vec<String> = steps.iter().filter_map(id).collect();
    let extra = record.get("steps").and_then(|v| v.as_array()).into_iter().flatten();
    steps.extend(extra.filter(|s| id(s).is_some_and(|i| !known.contains(&i))).cloned());
    let text = serde_json::to_string_pretty(&grid).expect("a JSON value serializes");
    Ok(format!("{text}\n").into_bytes())
}

/// The evaluations in the record's `eval.csv` at `path` (its rows after the header; 0 when
/// there is none).
fn evaluations_in(path: &Path) -> usize {
    let Ok(text) = std::fs::read_to_string(path) else { return 0 };
    text.lines().skip(1).filter(|l| !l.trim().is_empty()).count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid_runs::load_grid;

    fn run(root: &Path, dataset: &str, name: &str, eval: &str) {
        let dir = root.join(dataset).join(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(EVAL_FILE), eval).unwrap();
        std::fs::write(dir.join(CONFIG_FILE), "[online]\nplanner = \"none\"\n").unwrap();
        std::fs::write(dir.join("online_state.bin"), vec![0u8; 4096]).unwrap();
    }

    #[test]
    fn the_record_holds_the_curves_and_configs_only_and_loads_as_the_same_grid() {
        let tmp = tempfile::tempdir().unwrap();
        let (grid_dir, dest) = (tmp.path().join("grid"), tmp.path().join("record"));
        run(&grid_dir, "kitchen-mixed", "supe-seed1", "env_step,skill_step,return\n0,1,0\n5000,1251,1.5\n");
        run(&grid_dir, "kitchen-mixed", "supe-seed2", "env_step,skill_step,return\n0,1,0.5\n");
        std::fs::create_dir_all(grid_dir.join("kitchen-mixed/pretrain-seed1")).unwrap();
        let checkpoint = grid_dir.join("kitchen-mixed/supe-seed1/checkpoint");
        std::fs::create_dir_all(&checkpoint).unwrap();
        let json = r#"{"env_step":5000,"provenance":{"skills_weights_sha256":"8592fde9aa"}}"#;
        std::fs::write(checkpoint.join("checkpoint.json"), json).unwrap();
        let grid = load_grid(&grid_dir).unwrap();
        let written = copy_grid_record(&grid, &dest).unwrap().written;
        assert_eq!(written.len(), 5, "{written:?}");
        assert!(!dest.join("kitchen-mixed/supe-seed1/online_state.bin").exists());
        assert!(!dest.join("kitchen-mixed/supe-seed1/checkpoint").exists());
        assert!(!dest.join("kitchen-mixed/supe-seed2").join(PROVENANCE_FILE).exists(), "none without a checkpoint");
        assert!(!dest.join("kitchen-mixed/pretrain-seed1").exists());
        let again = load_grid(&dest).unwrap();
        assert_eq!(again.datasets.len(), 1);
        let (a, b) = (&grid.datasets[0].methods[0], &again.datasets[0].methods[0]);
        assert_eq!(a.curves(), b.curves());
        assert_eq!(a.planner_starts(), b.planner_starts());
        let weights =
            |m: &crate::grid_runs::MethodRuns| m.runs.iter().map(|r| r.skills_weights.clone()).collect::<Vec<_>>();
        assert_eq!(weights(b), vec![Some("8592fde9aa".to_string()), None], "the record keeps the weights");
        assert_eq!(weights(a), weights(b));

        let e = copy_grid_record(&grid, &grid_dir).unwrap_err().to_string();
        assert!(e.contains("the grid's own folder"), "{e}");
    }

    #[test]
    fn a_longer_curve_in_the_record_is_kept_and_the_other_runs_are_copied() {
        let tmp = tempfile::tempdir().unwrap();
        let (grid_dir, dest) = (tmp.path().join("grid"), tmp.path().join("record"));
        let long = "env_step,skill_step,return\n0,1,0\n5000,1251,0.5\n10000,2501,1\n";
        run(&dest, "kitchen-mixed", "supe-seed1", long);
        std::fs::write(dest.join("kitchen-mixed/supe-seed1/config.toml"), "kept").unwrap();
        run(&grid_dir, "kitchen-mixed", "supe-seed1", "env_step,skill_step,return\n0,1,0\n");
        run(&grid_dir, "kitchen-mixed", "supe-seed2", "env_step,skill_step,return\n0,1,0.5\n");
        let grid = load_grid(&grid_dir).unwrap();
        let copy = copy_grid_record(&grid, &dest).unwrap();
        let kept = KeptRun { run: "kitchen-mixed/supe-seed1".into(), record_evaluations: 3, grid_evaluations: 1 };
        assert_eq!(copy.kept, vec![kept]);
        let record_file = |f: &str| std::fs::read_to_string(dest.join("kitchen-mixed/supe-seed1").join(f)).unwrap();
        assert_eq!((record_file("eval.csv").as_str(), record_file("config.toml").as_str()), (long, "kept"));
        assert!(dest.join("kitchen-mixed/supe-seed2/eval.csv").is_file(), "the other run is copied");

        run(&grid_dir, "kitchen-mixed", "supe-seed1", &format!("{long}15000,3751,2\n"));
        let grid = load_grid(&grid_dir).unwrap();
        assert!(copy_grid_record(&grid, &dest).unwrap().kept.is_empty());
        assert!(record_file("eval.csv").ends_with("15000,3751,2\n"), "a curve that caught up is copied");
        assert!(record_file("config.toml").contains("planner"), "with its config");
    }

    #[test]
    fn the_records_manifest_keeps_the_steps_the_grids_lacks() {
        let grid = br#"{"format":"mosaud-grid/1","steps":[{"id":"a","state":"running"}]}"#;
        let record = br#"{"format":"mosaud-grid/1","steps":[{"id":"a","state":"done"},{"id":"b","state":"done"}]}"#;
        let merged: serde_json::Value = serde_json::from_slice(&merge_manifests(grid, record).unwrap()).unwrap();
        let steps = serde_json::json!([{"id": "a", "state": "running"}, {"id": "b", "state": "done"}]);
        assert_eq!(merged["steps"], steps, "the grid's state wins, the record's other step stays");
        assert!(merge_manifests(b"{}", record).unwrap_err().contains("steps"));
        assert!(merge_manifests(grid, b"{").unwrap_err().contains("not JSON"));
    }
}
