//! `mosaud figure` end to end: a tiny grid gives the PNG, the SVG and the table at the
//! default place; a bad `--out` and a folder without runs are refused naming the flag, the
//! folder and the layout expected.

use std::path::Path;
use std::process::Command;

fn mosaud(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mosaud"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("cannot run mosaud");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// `root/kitchen-mixed/<method>-seed<seed>/eval.csv` with `rets` every 5000 env steps.
fn run(root: &Path, method: &str, seed: u64, rets: &[f64]) {
    let dir = root.join("kitchen-mixed").join(format!("{method}-seed{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = String::from("env_step,skill_step,return,microwave,kettle\n");
    for (i, r) in rets.iter().enumerate() {
        text.push_str(&format!("{},{},{r},{},\n", 5000 * i, 1 + 1250 * i, r / 4.0));
    }
    std::fs::write(dir.join("eval.csv"), text).unwrap();
    std::fs::write(dir.join("config.toml"), "[online]\nplanner = \"cem\"\nplanner_start = 5000\n").unwrap();
}

#[test]
fn a_tiny_grid_gives_the_three_files() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid");
    run(&grid, "mosaud", 1, &[0.0, 1.0, 2.0]);
    run(&grid, "mosaud", 2, &[0.0, 1.0, 3.0]);
    let (ok, stdout, stderr) = mosaud(&["figure", "--runs", grid.to_str().unwrap()]);
    assert!(ok, "{stdout}\n{stderr}");
    for ext in ["png", "svg", "md"] {
        let path = grid.join(format!("figure1.{ext}"));
        assert!(std::fs::metadata(&path).is_ok_and(|m| m.len() > 500), "{} missing or tiny", path.display());
        assert!(stdout.contains(&path.display().to_string()), "{stdout}");
    }
    // Finals 2 and 3 at the common step 10000: mean 2.50, interval [2.00, 3.00].
    assert!(stdout.contains("| kitchen-mixed | mosaud | 2 | 10000 | 2.50 [2.00, 3.00] |"), "{stdout}");
    let md = std::fs::read_to_string(grid.join("figure1.md")).unwrap();
    assert!(stdout.ends_with(&md), "the printed table is the file's");

    // The record: the figure redraws from the copied eval.csv and config.toml alone.
    let record = tmp.path().join("record");
    let out = tmp.path().join("first.png");
    let (ok, stdout, stderr) = mosaud(&[
        "figure",
        "--runs",
        grid.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--copy-runs",
        record.to_str().unwrap(),
    ]);
    assert!(ok && stdout.contains("copied the record (4 files)"), "{stdout}\n{stderr}");
    std::fs::remove_dir_all(&grid).unwrap();
    let (ok, stdout, stderr) = mosaud(&["figure", "--runs", record.to_str().unwrap()]);
    assert!(ok, "{stdout}\n{stderr}");
    let redrawn = std::fs::read_to_string(record.join("figure1.md")).unwrap();
    assert_eq!(redrawn, std::fs::read_to_string(tmp.path().join("first.md")).unwrap(), "the same table");
    assert_eq!(redrawn, md);

    let (ok, stdout, _) = mosaud(&["figure", "--help"]);
    assert!(ok && stdout.contains("--runs <DIR>") && stdout.contains("bootstrap"), "{stdout}");
}

#[test]
fn a_bad_out_and_an_empty_folder_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_str().unwrap();
    let (ok, _, stderr) = mosaud(&["figure", "--runs", dir, "--out", "fig.jpg"]);
    assert!(!ok && stderr.contains("--out fig.jpg") && stderr.contains("PATH.png"), "{stderr}");
    let (ok, _, stderr) = mosaud(&["figure", "--runs", dir]);
    assert!(!ok, "{stderr}");
    assert!(
        stderr.contains("--runs") && stderr.contains(dir) && stderr.contains("<dataset>/<method>-seed<S>/eval.csv"),
        "{stderr}"
    );
    assert!(!tmp.path().join("figure1.png").exists(), "nothing written on an error");
}

#[test]
fn with_copy_runs_the_figure_is_drawn_from_the_record_which_keeps_a_longer_curve() {
    let tmp = tempfile::tempdir().unwrap();
    let (grid, record) = (tmp.path().join("grid"), tmp.path().join("record"));
    run(&grid, "supe", 1, &[0.0, 1.0, 2.0]);
    run(&grid, "mosaud", 1, &[0.0, 1.0]); // started again: shorter than the record's
    run(&record, "mosaud", 1, &[0.0, 1.0, 2.0, 3.0]);
    let out = tmp.path().join("fig.png");
    let args = ["figure", "--runs", grid.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let (ok, stdout, stderr) = mosaud(&[&args[..], &["--copy-runs", record.to_str().unwrap()]].concat());
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("kept the record's kitchen-mixed/mosaud-seed1: 4 evaluations there, 2 in the grid"),
        "{stdout}"
    );
    let md = std::fs::read_to_string(tmp.path().join("fig.md")).unwrap();
    // The record's mosaud curve reaches 15000, the grid's SUPE 10000: the common step is 10000.
    assert!(md.contains("| kitchen-mixed | mosaud | 1 | 10000 | 2.00 [2.00, 2.00] |"), "{md}");
    let kept = std::fs::read_to_string(record.join("kitchen-mixed/mosaud-seed1/eval.csv")).unwrap();
    assert!(kept.contains("\n15000,"), "the record's curve stays: {kept}");
    assert!(record.join("kitchen-mixed/supe-seed1/eval.csv").is_file(), "the other run is copied");
}
