//! `mosaud train --preset smoke --set online.planner=mppi --set online.eval_policy=planner`
//! end to end: the MPPI planner takes over at env step 600 (in evaluation too) and logs its
//! `planner/` metrics, the finished run's checkpoint
//! (the planner's warm start included) loads again, and other MPPI settings on the same
//! folder are refused by key. About 75 s on 2 cores (data and skills generated first); the
//! kill-and-resume check is the CEM's (`train_resume.rs`): it would cost 2–3 runs more.

use std::path::{Path, PathBuf};
use std::process::Command;

fn mosaud() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mosaud"));
    c.env("OMP_NUM_THREADS", "1").env("RUST_LOG", "warn");
    c
}

/// The smoke run's arguments with everything under `root`, planned by MPPI.
fn train_args(root: &Path, extra: &[&str]) -> Vec<String> {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/kitchen-complete.toml");
    let mut a: Vec<String> =
        vec!["train".into(), "--config".into(), config.display().to_string(), "--preset".into(), "smoke".into()];
    for set in [
        format!("pretrain.dataset={}", root.join("complete.hdf5").display()),
        format!("pretrain.out_dir={}", root.join("pretrain").display()),
        format!("online.out_dir={}", root.join("run").display()),
        "pretrain.threads=1".into(),
        "online.threads=1".into(),
        "online.planner=mppi".into(),
        "online.eval_policy=planner".into(),
    ] {
        a.push("--set".into());
        a.push(set);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn run_to_end(args: &[String]) -> String {
    let out = mosaud().args(args).output().expect("cannot run mosaud");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "mosaud {args:?} failed:\n{stdout}\n{stderr}");
    format!("{stdout}{stderr}")
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_smoke_run_planned_by_mppi_runs_to_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let out = run_to_end(&train_args(root, &[]));
    assert!(out.contains("pretraining D first") && out.contains("finished"), "{out}");
    let run = root.join("run");
    let metrics = read(run.join("metrics.csv"));
    // `planner/weight_ess` is MPPI's own: the rows come from this planner, not the CEM.
    for name in ["planner/elite_value_mean", "planner/std_first", "planner/weight_ess", "planner/warm_started"] {
        let steps: Vec<u64> = metrics
            .lines()
            .filter(|l| l.contains(&format!(",{name},")))
            .filter_map(|l| l.split(',').next()?.parse().ok())
            .collect();
        assert!(!steps.is_empty(), "`{name}` missing from metrics.csv");
        assert!(steps.iter().all(|&i| i >= 600), "{name}: the planner acts from env step 600, logged at {steps:?}");
    }
    let value = |l: &str| l.rsplit(',').next().and_then(|v| v.parse::<f64>().ok());
    assert!(
        metrics.lines().filter(|l| l.contains(",planner/")).all(|l| value(l).is_some_and(f64::is_finite)),
        "every planner/ value is a finite number"
    );
    let eval_csv = read(run.join("eval.csv"));
    let evals: Vec<&str> = eval_csv.lines().skip(1).map(|l| l.split(',').next().unwrap_or("")).collect();
    assert_eq!(evals, ["0", "600", "1200"], "evaluations (the last two planned)");
    let settings = read(run.join("checkpoint/checkpoint.json"));
    assert!(settings.contains("\"mppi\"") && settings.contains("\"policy_trajectories\""), "{settings}");

    // The finished run's checkpoint (planner state included) loads again: nothing left to do.
    let out = run_to_end(&train_args(root, &[]));
    assert!(out.contains("resuming") && out.contains("finished"), "{out}");

    // `mosaud eval`: the actor and the planner (with and without its output noise) on the
    // same two episode seeds, read-only and deterministic (each planned episode seeds torch
    // from its own seed).
    let before = read(run.join("metrics.csv"));
    let table_file = root.join("eval.md");
    let eval = |out: Option<&Path>| {
        let mut c = mosaud();
        c.args(["eval", "--run", run.to_str().unwrap(), "--policy", "both,planner-noise-free", "--episodes", "2"]);
        c.args(["--threads", "1"]);
        if let Some(p) = out {
            c.arg("--out").arg(p);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let table = eval(Some(&table_file));
    assert_eq!(read(table_file), table, "--out holds the printed table");
    for row in [
        "| actor | 2 | ",
        "| planner | 2 | ",
        "| planner_noise_free | 2 | ",
        "planner − actor, paired over the same 2 episode seeds",
        "planner_noise_free − actor, paired over the same 2 episode seeds",
    ] {
        assert!(table.contains(row), "{row:?} missing:\n{table}");
    }
    assert!(table.contains("evaluation round 2's seeds"), "the checkpoint's round (env step 1200):\n{table}");
    assert_eq!(eval(None), table, "the same weights and seeds give the same episodes");
    assert_eq!(read(run.join("metrics.csv")), before, "eval writes nothing into the run");
    let zero = mosaud().args(["eval", "--run", run.to_str().unwrap(), "--episodes", "0"]).output().unwrap();
    assert!(!zero.status.success() && String::from_utf8_lossy(&zero.stderr).contains("--episodes"));

    // Other MPPI settings on the same folder are refused by key.
    let out = mosaud().args(train_args(root, &["--set", "planner.mppi.horizon=3"])).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("planner.mppi.horizon"), "{err}");
}
