//! `mosaud dynamics pretrain --preset smoke`: makes the data and the skills it needs, trains D
//! offline on held-out-split labelled chunks and writes a checkpoint tied to the skill
//! checkpoint's fingerprint.

use std::path::Path;
use std::process::Command;

#[test]
fn smoke_pretraining_writes_a_checkpoint_tied_to_the_skills() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/kitchen-complete.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mosaud"));
    cmd.args(["dynamics", "pretrain", "--config", config.to_str().unwrap(), "--preset", "smoke"]);
    for set in [
        format!("pretrain.dataset={}", root.join("complete.hdf5").display()),
        format!("pretrain.out_dir={}", root.join("pretrain").display()),
        "pretrain.threads=1".into(),
        "online.threads=1".into(),
    ] {
        cmd.args(["--set", &set]);
    }
    let out = cmd.env("MOSAUD_PROGRESS_EVERY_S", "0").output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    // stderr is no terminal here: plain progress lines stand in for both pretrainings' bars.
    assert!(stderr.contains("/30 steps (") && stderr.contains("steps/s, ETA "), "skills: {stderr}");
    assert!(stderr.lines().any(|l| l.contains(" steps (") && l.contains("held-out MSE")), "dynamics: {stderr}");
    assert!(stdout.contains("held-out MSE") && stdout.contains("copy-the-state baseline"), "{stdout}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("pretrain/dynamics/dynamics.json")).unwrap()).unwrap();
    let skills: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("pretrain/checkpoint/checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(meta["skills_fingerprint"], skills["weights_sha256"], "D is tied to the skills it was labelled with");
    assert_eq!(meta["steps_run"], 40, "the smoke schedule");
}
