//! `cargo xtask setup` on an installation that is already complete changes nothing.

use std::process::Command;
use std::time::SystemTime;

fn mtime(p: &std::path::Path) -> SystemTime {
    std::fs::symlink_metadata(p).and_then(|m| m.modified()).unwrap()
}

#[test]
fn second_setup_run_is_a_no_op() {
    let root = mosaud_tests::repo_root();
    let watched =
        [root.join(".deps/kitchen_franka"), root.join(".deps/libtorch"), root.join(".deps/mujoco/libmujoco.so")];
    let before: Vec<SystemTime> = watched.iter().map(|p| mtime(p)).collect();

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo).current_dir(&root).args(["xtask", "setup"]).output().expect("cannot run cargo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "setup failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("nothing changed"), "setup changed something on a complete installation:\n{stdout}");
    for step in ["[1/4] venv", "[2/4] python packages", "[3/4] kitchen assets", "[4/4] links"] {
        assert!(stdout.contains(step) && !stdout.contains("creating") && !stdout.contains("installing"), "{stdout}");
    }
    let after: Vec<SystemTime> = watched.iter().map(|p| mtime(p)).collect();
    assert_eq!(before, after, "setup touched {watched:?}");
}
