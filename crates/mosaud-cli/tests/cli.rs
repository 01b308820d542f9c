//! The `mosaud` binary itself: help texts and the short demo.
//!
//! Having an integration test here also makes `cargo test` build the `mosaud` binary, which
//! the doctor test (`tests/tests/doctor.rs`) then reuses instead of building it on its own.

use std::process::Command;

fn mosaud(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mosaud")).args(args).output().expect("cannot run mosaud");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn help_lists_every_command_and_explains_logging() {
    let (ok, stdout, _) = mosaud(&["--help"]);
    assert!(ok);
    for command in ["demo", "doctor", "pretrain", "skills", "data"] {
        assert!(stdout.lines().any(|l| l.trim_start().starts_with(command)), "`{command}` missing from:\n{stdout}");
    }
    assert!(stdout.contains("RUST_LOG"), "{stdout}");
}

#[test]
fn unknown_flags_are_named() {
    let (ok, _, stderr) = mosaud(&["demo", "--episdoes", "1"]);
    assert!(!ok);
    assert!(stderr.contains("--episdoes"), "{stderr}");
}

#[test]
fn demo_simulates_and_the_network_learns() {
    let (ok, stdout, stderr) = mosaud(&["demo", "--episodes", "1", "--train-steps", "300"]);
    assert!(ok, "demo failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("simulated 280 kitchen env steps"), "{stdout}");
    // "loss A → B (R× lower)": the fit must cut the loss at least five-fold.
    let ratio: f64 = stdout
        .split('(')
        .next_back()
        .and_then(|s| s.split('×').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no loss ratio in:\n{stdout}"));
    assert!(ratio > 5.0, "the demo network's loss fell only {ratio}×:\n{stdout}");
}
