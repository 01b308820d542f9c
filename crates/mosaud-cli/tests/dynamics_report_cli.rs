//! `mosaud dynamics report` on the smoke preset: after `dynamics pretrain`, the tables have
//! one row per k = 1..5 (with the env columns: the generated dataset stores its noise seeds),
//! the PNG and the markdown file are written, several labelled models give one column each,
//! and a bad `--checkpoint` is refused naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/kitchen-complete.toml")
}

/// `mosaud dynamics <sub> --config … --preset smoke` with the data and the skills in `root`.
fn mosaud(root: &Path, sub: &str, extra: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mosaud"));
    cmd.args(["dynamics", sub, "--config", config().to_str().unwrap(), "--preset", "smoke"]);
    for set in [
        format!("pretrain.dataset={}", root.join("complete.hdf5").display()),
        format!("pretrain.out_dir={}", root.join("pretrain").display()),
        "pretrain.threads=1".into(),
        "online.threads=1".into(),
    ] {
        cmd.args(["--set", &set]);
    }
    cmd.args(extra).output().unwrap()
}

fn ok(out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

/// The rows of the table under `### {section}`, as their cells.
fn section(table: &str, title: &str) -> Vec<Vec<String>> {
    let rest = table.split(&format!("### {title}\n")).nth(1).unwrap_or_else(|| panic!("no `{title}`:\n{table}"));
    rest.lines()
        .skip(1)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

#[test]
fn smoke_report_has_a_row_per_k_and_writes_the_png() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    ok(&mosaud(root, "pretrain", &[]));
    let (png, md) = (root.join("plots/dyn.png"), root.join("plots/dyn.md"));
    let stdout =
        ok(&mosaud(root, "report", &["--out-png", png.to_str().unwrap(), "--out-table", md.to_str().unwrap()]));
    let rows = section(&stdout, "all 30 dims");
    assert_eq!(rows[0], ["k", "windows", "env windows", "copy state", "offline", "env vs recorded", "env: offline"]);
    let ks: Vec<&str> = rows[2..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(ks, ["1", "2", "3", "4", "5"], "{stdout}");
    for r in &rows[2..] {
        assert!(r[1].parse::<usize>().unwrap() > 0 && r[2].parse::<usize>().unwrap() > 0, "{r:?}");
        assert!(r[3..].iter().all(|v| v.parse::<f64>().is_ok_and(|x| x.is_finite() && x >= 0.0)), "{r:?}");
    }
    for group in ["robot (9)", "microwave (1)", "kettle (7)", "hinge_cabinet (2)"] {
        assert_eq!(section(&stdout, group).len(), 2 + 5, "{group}");
    }
    assert_eq!(std::fs::read_to_string(&md).unwrap(), stdout, "the table file is what was printed");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");

    // Two labelled models (here the same folder twice) give two equal columns.
    let d = root.join("pretrain/dynamics");
    let (a, b) = (format!("a={}", d.display()), format!("b={}", d.display()));
    let stdout = ok(&mosaud(root, "report", &["--checkpoint", &a, "--checkpoint", &b, "--no-env", "--max-k", "3"]));
    let rows = section(&stdout, "kettle (7)");
    assert_eq!(rows[0], ["k", "windows", "copy state", "a", "b"]);
    assert_eq!(rows.len(), 2 + 3);
    assert!(rows[2..].iter().all(|r| r[3] == r[4]), "{stdout}");
    assert!(stdout.contains("no `env` columns: --no-env"), "{stdout}");
}

#[test]
fn a_bad_checkpoint_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-run");
    let out = mosaud(dir.path(), "report", &["--checkpoint", &format!("mine={}", missing.display())]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains(&missing.display().to_string()) && stderr.contains("no such file or folder"), "{stderr}");
    // A folder that is neither kind of checkpoint.
    let out = mosaud(dir.path(), "report", &["--checkpoint", dir.path().to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&dir.path().display().to_string()) && stderr.contains("dynamics.json"), "{stderr}");
    // No --checkpoint and no offline checkpoint of the config.
    let out = mosaud(dir.path(), "report", &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("mosaud dynamics pretrain"), "{stderr}");
}
