//! The `mosaud` binary itself: help texts and flag errors.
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
    for command in ["train", "doctor", "pretrain", "skills", "sac", "data"] {
        assert!(stdout.lines().any(|l| l.trim_start().starts_with(command)), "`{command}` missing from:\n{stdout}");
    }
    assert!(stdout.contains("RUST_LOG"), "{stdout}");
}

#[test]
fn unknown_flags_are_named() {
    let (ok, _, stderr) = mosaud(&["train", "--confg", "x.toml"]);
    assert!(!ok);
    assert!(stderr.contains("--confg"), "{stderr}");
}
