//! `mosaud curves` end to end on two tiny run folders: the PNG and the markdown table are
//! written, the table is printed, and a folder that has not evaluated yet is named.

use std::path::{Path, PathBuf};
use std::process::Command;

fn mosaud(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mosaud"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("cannot run mosaud");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// `root/name/online/eval.csv` with `rets` every 2000 env steps; returns the `online` folder.
fn run_folder(root: &Path, name: &str, rets: &[f64]) -> PathBuf {
    let dir = root.join(name).join("online");
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = String::from("env_step,skill_step,return,microwave,kettle\n");
    for (i, r) in rets.iter().enumerate() {
        text.push_str(&format!("{},{},{r},{},\n", 2000 * (i + 1), 20 * (i + 1), r / 4.0));
    }
    std::fs::write(dir.join("eval.csv"), text).unwrap();
    dir
}

#[test]
fn two_runs_give_a_png_and_a_table() {
    let tmp = tempfile::tempdir().unwrap();
    let a = run_folder(tmp.path(), "s0", &[0.0, 1.0, 2.0, 3.0]);
    let b = run_folder(tmp.path(), "s1", &[0.0, 2.0, 2.0, 4.0]);
    let (png, md) = (tmp.path().join("out/curves.png"), tmp.path().join("out/table.md"));
    let (ok, stdout, stderr) = mosaud(&[
        "curves",
        "--run",
        &format!("{}=SUPE", a.display()),
        "--run",
        &format!("{}=SUPE", b.display()),
        "--out",
        png.to_str().unwrap(),
        "--title",
        "two seeds",
        "--table",
        md.to_str().unwrap(),
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 5_000, "{} bytes", bytes.len());
    let table = std::fs::read_to_string(&md).unwrap();
    // Finals 3 and 4: 3.50 ± 0.71; last three 2 and 8/3: 2.33 ± 0.47; areas over the span
    // (0.5 + 1.5 + 2.5)/3 = 1.5 and (1 + 2 + 3)/3 = 2: 1.75 ± 0.35; 1 task at 4000 and 4000,
    // 2 at 6000 and 4000, 3 at 8000 and 8000.
    assert!(
        table.contains("| SUPE | 2 | 3.50 ± 0.71 | 2.33 ± 0.47 | 1.75 ± 0.35 | 4000 / 5000 / 8000 | 8000 |"),
        "{table}"
    );
    assert_eq!(stdout, table);

    // --until 6000: finals 2 and 2; last three 1 and 4/3; areas 1 and 1.5; nobody reaches 3.
    let (ok, stdout, stderr) = mosaud(&[
        "curves",
        "--run",
        &format!("{}=SUPE", a.display()),
        "--run",
        &format!("{}=SUPE", b.display()),
        "--out",
        png.to_str().unwrap(),
        "--until",
        "6000",
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("| SUPE | 2 | 2.00 ± 0.00 | 1.17 ± 0.24 | 1.25 ± 0.35 | 4000 / 5000 / – | 6000 |"),
        "{stdout}"
    );
}

#[test]
fn a_run_without_evaluations_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let fresh = tmp.path().join("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    let png = tmp.path().join("c.png");
    let (ok, _, stderr) = mosaud(&["curves", "--run", fresh.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert!(!ok);
    assert!(stderr.contains(&fresh.display().to_string()) && stderr.contains("not evaluated yet"), "{stderr}");
    assert!(!png.exists());
}

#[test]
fn help_explains_every_flag_with_an_example() {
    let (ok, stdout, _) = mosaud(&["curves", "--help"]);
    assert!(ok);
    for flag in ["--run <DIR[=LABEL]>", "--out <FILE.png>", "--title <TEXT>", "--table <FILE.md>", "Examples:"] {
        assert!(stdout.contains(flag), "`{flag}` missing from:\n{stdout}");
    }
    let (ok, _, stderr) = mosaud(&["curves", "--out", "x.png"]);
    assert!(!ok && stderr.contains("--run"), "{stderr}");
}
