//! The Figure 1 grid end to end on the smoke preset: all three datasets, SUPE and MoSAUD,
//! two seeds (one pretraining per dataset, shared by the seeds; kitchen-partial's is
//! kitchen-mixed's), run by `mosaud-grid`'s local
//! scheduler with this build's `mosaud`, then `mosaud figure`. The table's numbers are checked
//! against a computation straight from the runs' `eval.csv` files, written here without the
//! plotting crate.

use mosaud_grid::{Dataset, GridSpec, LocalOptions, Method, Preset, expand, run_local};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// (env step, return) per evaluation.
type Curve = Vec<(u64, f64)>;

/// (env step, return) of every row of `dir/eval.csv`, by the header's column names.
fn eval_curve(dir: &Path) -> Curve {
    let text = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (step, ret) = (col("env_step"), col("return"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[step].parse().unwrap(), f[ret].parse().unwrap())
        })
        .collect()
}

/// The return at `step` (every run of the smoke grid evaluates at the same steps).
fn return_at(curve: &[(u64, f64)], step: u64) -> f64 {
    curve.iter().find(|(s, _)| *s == step).map(|(_, r)| *r).expect("an evaluation at the compared step")
}

/// Trapezoidal area under the curve from `from` to `to`, divided by its span: the mean return
/// (the smoke runs evaluate at both ends).
fn auc(curve: &[(u64, f64)], from: u64, to: u64) -> f64 {
    let pts: Vec<_> = curve.iter().filter(|(s, _)| (from..=to).contains(s)).collect();
    let area: f64 = pts.windows(2).map(|w| (w[1].0 - w[0].0) as f64 * (w[0].1 + w[1].1) / 2.0).sum();
    area / (pts.last().unwrap().0 - pts[0].0) as f64
}

/// The leading number of a table cell such as `1.25 [0.50, 2.00]`.
fn lead(cell: &str) -> f64 {
    cell.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn the_smoke_grid_gives_the_figure_and_a_table_that_matches_the_csvs() {
    let root = repo_root();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("figure1");
    let mut spec = GridSpec::new(&out);
    spec.preset = Preset::Smoke;
    spec.datasets = Dataset::ALL.to_vec();
    spec.methods = vec![Method::builtin("supe").unwrap(), Method::builtin("mosaud").unwrap()];
    spec.seeds = vec![1, 2];
    spec.share_pretraining = true;
    spec.config_dir = root.join("configs");
    let plan = expand(&spec).unwrap();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut opts = LocalOptions::new(env!("CARGO_BIN_EXE_mosaud"), cores.min(2));
    opts.workdir = root.clone();
    opts.progress = false;
    let summary = run_local(&plan, &opts).unwrap();
    assert!(
        summary.failed.is_empty() && summary.blocked.is_empty() && summary.left.is_empty(),
        "{summary:?}; logs in {}",
        out.join("logs").display()
    );
    // kitchen-partial trained on kitchen-mixed's skills, which the check let through.
    assert!(plan.step("pretrain-kitchen-partial-seed1").is_none());
    let log = std::fs::read_to_string(out.join("logs/online-kitchen-partial-supe-seed1.log")).unwrap();
    assert!(log.contains("the same observations, actions and episodes"), "{log}");

    let fig = Command::new(env!("CARGO_BIN_EXE_mosaud"))
        .args(["figure", "--runs", out.to_str().unwrap()])
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&fig.stdout);
    assert!(fig.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&fig.stderr));
    for ext in ["png", "svg", "md"] {
        let path = out.join(format!("figure1.{ext}"));
        assert!(std::fs::metadata(&path).is_ok_and(|m| m.len() > 500), "{} missing or tiny", path.display());
    }

    // The table, row by row, against the CSVs.
    let md = std::fs::read_to_string(out.join("figure1.md")).unwrap();
    let (method_table, run_table) = md.split_once("### Runs").expect("a per-run section after the method table");
    let mut rows = BTreeMap::new();
    for line in method_table.lines().filter(|l| l.starts_with("| kitchen-")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        rows.insert(
            (cells[0].to_string(), cells[1].to_string()),
            cells.iter().map(|c| c.to_string()).collect::<Vec<_>>(),
        );
    }
    assert_eq!(rows.len(), 6, "one row per dataset and method:\n{md}");
    for dataset in Dataset::ALL {
        let curves: BTreeMap<(&str, u64), Curve> = ["supe", "mosaud"]
            .iter()
            .flat_map(|m| [1, 2].map(|s| ((*m, s), eval_curve(&out.join(dataset.name()).join(format!("{m}-seed{s}"))))))
            .collect();
        let common = curves.values().map(|c| c.last().unwrap().0).min().unwrap();
        assert_eq!(common, Preset::Smoke.max_env_steps(), "every smoke run finishes");
        for method in ["supe", "mosaud"] {
            let row = &rows[&(dataset.name().to_string(), method.to_string())];
            let runs: Vec<_> = [1, 2].map(|s| &curves[&(method, s)]).to_vec();
            let mean = |f: &dyn Fn(&Curve) -> f64| runs.iter().map(|c| f(c)).sum::<f64>() / runs.len() as f64;
            assert_eq!(row[2], "2", "seeds: {row:?}");
            assert_eq!(row[3], common.to_string(), "compared at: {row:?}");
            let ret = mean(&|c| return_at(c, common));
            let area = mean(&|c| auc(c, 0, common));
            // From MoSAUD's planner switch-on (the smoke preset's `online.planner_start`), SUPE too.
            let after = mean(&|c| auc(c, 600, common));
            assert!((lead(&row[4]) - ret).abs() <= 0.005 + 1e-9, "return {ret:.4} vs {row:?}");
            assert!((lead(&row[5]) - area).abs() <= 0.005 + 1e-9, "AUC {area:.4} vs {row:?}");
            assert!((lead(&row[6]) - after).abs() <= 0.005 + 1e-9, "AUC after switch-on {after:.4} vs {row:?}");
            // Env steps to 1 task: the first evaluation with return ≥ 1, over the seeds that got there.
            let reached: Vec<u64> =
                runs.iter().filter_map(|c| c.iter().find(|(_, r)| *r >= 1.0).map(|(s, _)| *s)).collect();
            let expect = if reached.is_empty() {
                "– (0/2)".to_string()
            } else {
                format!("{:.0} ({}/2)", reached.iter().sum::<u64>() as f64 / reached.len() as f64, reached.len())
            };
            assert_eq!(row[7], expect, "env steps to 1 task: {row:?}");
            // The pretraining the runs used: one per dataset for both seeds, mixed's for partial.
            let pretrained = if dataset == Dataset::Partial { Dataset::Mixed } else { dataset };
            assert_eq!(row[11], format!("{}/pretrain-seed1 (shared)", pretrained.name()), "{row:?}");
            // The skill weights both seeds were trained on: that pretraining's checkpoint.
            let weights = skills_weights(&out.join(pretrained.name()).join("pretrain-seed1"));
            assert_eq!(row[12], format!("{} (all)", &weights[..8]), "{row:?}");
        }
    }

    // The per-run table: each run to its own last evaluation, all of them finished.
    let mut runs_seen = 0;
    for line in run_table.lines().filter(|l| l.starts_with("| kitchen-")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let curve = eval_curve(&out.join(cells[0]).join(format!("{}-seed{}", cells[1], cells[2])));
        let &(last, final_return) = curve.last().unwrap();
        assert_eq!(cells[3], last.to_string(), "last env step: {cells:?}");
        assert_eq!(cells[4], format!("{final_return:.1}"), "final return: {cells:?}");
        let tail = &curve[curve.len().saturating_sub(3)..];
        let last3 = tail.iter().map(|(_, r)| r).sum::<f64>() / tail.len() as f64;
        assert!((lead(cells[5]) - last3).abs() <= 0.005 + 1e-9, "mean of the last 3 {last3:.4}: {cells:?}");
        assert!((lead(cells[6]) - auc(&curve, 0, last)).abs() <= 0.005 + 1e-9, "AUC: {cells:?}");
        assert!((lead(cells[7]) - auc(&curve, 600, last)).abs() <= 0.005 + 1e-9, "AUC after switch-on: {cells:?}");
        assert_eq!(cells[8], "finished", "{cells:?}");
        runs_seen += 1;
    }
    assert_eq!(runs_seen, 12, "one row per dataset, method and seed:\n{md}");

    // The record keeps each run's provenance: the pretraining's weights, as the checkpoint has it.
    let record = tmp.path().join("record");
    let copy = Command::new(env!("CARGO_BIN_EXE_mosaud"))
        .args(["figure", "--runs", out.to_str().unwrap(), "--out", tmp.path().join("f.png").to_str().unwrap()])
        .args(["--copy-runs", record.to_str().unwrap()])
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(copy.status.success(), "{}", String::from_utf8_lossy(&copy.stderr));
    let provenance = |dataset: Dataset| -> serde_json::Value {
        let path = record.join(dataset.name()).join("mosaud-seed2/provenance.json");
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap()
    };
    let mixed = skills_weights(&out.join("kitchen-mixed/pretrain-seed1"));
    assert_eq!(provenance(Dataset::Partial)["skills_weights_sha256"], serde_json::json!(mixed));
}

/// The `weights_sha256` of the skill checkpoint in a pretraining folder.
fn skills_weights(pretraining: &Path) -> String {
    let json = std::fs::read(pretraining.join("checkpoint/checkpoint.json")).unwrap();
    let value: serde_json::Value = serde_json::from_slice(&json).unwrap();
    value["weights_sha256"].as_str().unwrap().to_string()
}
