//! `cargo xtask doctor` on the real installation, and on a broken one.
//!
//! The probe is the `mosaud` this test run built (`--probe`): the doctor's own `cargo run -p
//! mosaud-cli` would resolve other dependency features than `cargo test --workspace` and
//! recompile half the workspace (a plain `cargo xtask doctor` builds its probe that way).

use serde_json::Value;
use std::process::Command;

fn doctor(extra_env: &[(&str, &str)]) -> (i32, Value) {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    cmd.current_dir(root).args(["xtask", "doctor", "--json", "--probe", env!("CARGO_BIN_EXE_mosaud")]);
    for (k, v) in extra_env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("cannot run cargo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!("doctor printed no JSON ({e}):\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr))
    });
    (out.status.code().unwrap_or(-1), json)
}

fn check<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no check `{name}` in {report}"))
}

#[test]
fn doctor_passes_and_reports_the_linked_versions() {
    let (code, report) = doctor(&[]);
    assert_eq!(code, 0, "doctor failed: {report:#}");
    assert_eq!(report["ok"], true);
    let rt = &report["runtime"];
    assert!(rt["libtorch_version"].as_str().unwrap().starts_with("2.15.0"), "{rt}");
    assert_eq!(rt["mujoco_version"], "3.17.0");
    assert_eq!(rt["tensor_check"], true);
    assert_eq!(rt["kitchen"]["nq"], 30);
    assert!(rt["torch_threads"].as_i64().unwrap() >= 1);
    assert!(rt["cuda_available"].is_boolean());
    assert!(check(&report, "kitchen assets")["detail"].as_str().unwrap().contains("80 files"));
}

#[test]
fn doctor_fails_with_the_fix_when_assets_are_missing() {
    let empty = tempfile::tempdir().unwrap();
    let (code, report) = doctor(&[("MOSAUD_ASSETS", empty.path().to_str().unwrap())]);
    assert_ne!(code, 0, "doctor passed on an empty asset folder: {report:#}");
    assert_eq!(report["ok"], false);
    let assets = check(&report, "kitchen assets");
    assert_eq!(assets["ok"], false);
    assert!(assets["fix"].as_str().unwrap().contains("cargo xtask setup"), "{assets}");
}
