//! The done checks of the Slurm scripts (`lib.sh`: shell and awk, no Rust on a compute node)
//! against `mosaud_grid::status` on hand-written run folders: the same answer (done, not
//! done, unreadable) for every rule, with nested keys of the same name, escaped quotes,
//! numbers written as strings, missing fields and label caches older than the checkpoint.

use mosaud_grid::slurm::{LIB_SH, done_check_words};
use mosaud_grid::{DoneWhen, Status, status};
use std::path::Path;
use std::process::Command;

/// The exit code of `lib.sh`'s check for `done` run in `root`: 0 done, 1 not, 2 unreadable.
fn shell_check(root: &Path, done: &DoneWhen) -> i32 {
    let lib = root.join("lib.sh");
    std::fs::write(&lib, LIB_SH).unwrap();
    let words = done_check_words(done);
    let o = Command::new("bash")
        .arg("-c")
        .arg(". \"$0\"; \"$@\"")
        .arg(&lib)
        .args(&words)
        .current_dir(root)
        .output()
        .unwrap();
    o.status.code().unwrap()
}

fn rust_check(root: &Path, done: &DoneWhen) -> i32 {
    match status(done, root) {
        Ok(Status::Done) => 0,
        Ok(_) => 1,
        Err(_) => 2,
    }
}

#[test]
fn the_shell_done_checks_agree_with_status() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let write = |p: &str, t: &str| {
        let p = root.join(p);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, t).unwrap();
    };
    let agree = |what: &str, done: &DoneWhen, want: i32| {
        assert_eq!((rust_check(root, done), shell_check(root, done)), (want, want), "{what}: {done:?}");
    };

    let data = DoneWhen::FileExists { path: "data/d.hdf5".into() };
    agree("no file", &data, 1);
    std::fs::create_dir_all(root.join("data/d.hdf5")).unwrap();
    agree("a folder", &data, 1);
    std::fs::remove_dir(root.join("data/d.hdf5")).unwrap();
    write("data/d.hdf5", "x");
    agree("the file", &data, 0);

    let skills = DoneWhen::SkillSteps { dir: "pre/checkpoint".into(), steps: 30 };
    let meta = "pre/checkpoint/checkpoint.json";
    agree("no checkpoint", &skills, 1);
    let pretty = serde_json::json!({"format": "mosaud-skills/1", "pretrain": {"step": 99, "steps": 30}, "step": 29});
    write(meta, &serde_json::to_string_pretty(&pretty).unwrap());
    agree("nested step, pretty", &skills, 1);
    write(meta, r#"{"skills": {"step": 5}, "note": "x\"step\": 99", "step": 30, "weights_sha256": "w"}"#);
    agree("top-level step, escaped quotes", &skills, 0);
    for bad in [r#"{"steps": 250}"#, r#"{"step": "30"}"#, r#"{"step": 31.5}"#, r#"{"step": -1}"#, "[30]"] {
        write(meta, bad);
        agree(bad, &skills, 2);
    }

    let online = DoneWhen::OnlineRun { run_dir: "run".into(), max_env_steps: 1200 };
    let ck = "run/checkpoint/checkpoint.json";
    agree("no run", &online, 1);
    write("run/adopted.json", r#"{"from": "record/run", "last_env_step": 1200, "evaluations": 3}"#);
    agree("an adopted curve", &online, 0);
    for (t, want) in [
        (r#"{"env_step": 1201}"#, 0),
        (r#"{"env_step": 1200}"#, 1),
        ("{\n  \"online\": {\"env_step\": 5000, \"max_env_steps\": 1200},\n  \"env_step\": 600\n}", 1),
        (r#"{"episode": 3}"#, 2),
    ] {
        write(ck, t);
        agree(t, &online, want);
    }

    let dynamics = DoneWhen::Dynamics { dir: "pre/dynamics".into(), skills_dir: "pre/checkpoint".into() };
    std::fs::remove_file(root.join(meta)).unwrap();
    agree("no dynamics", &dynamics, 1);
    write("pre/dynamics/dynamics.json", r#"{"config": {"skills_fingerprint": "v"}, "skills_fingerprint": "w"}"#);
    agree("no skills", &dynamics, 1);
    for (t, want) in [(r#"{"weights_sha256": "w"}"#, 0), (r#"{"weights_sha256": "v"}"#, 1), (r#"{"step": 1}"#, 2)] {
        write(meta, t);
        agree(t, &dynamics, want);
    }
    write("pre/dynamics/dynamics.json", r#"{"skills_fingerprint": 7}"#);
    agree("a number for a fingerprint", &dynamics, 2);

    let labels = DoneWhen::Labels { checkpoint_dir: "pre/checkpoint".into() };
    std::fs::remove_file(root.join(meta)).unwrap();
    write("pre/checkpoint/labels/labels-00.safetensors", "x");
    agree("no checkpoint", &labels, 1);
    write(meta, r#"{"step": 30}"#);
    let cache = root.join("pre/checkpoint/labels/labels-00.safetensors");
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    std::fs::File::options().write(true).open(&cache).unwrap().set_modified(old).unwrap();
    write("pre/checkpoint/labels/other-01.safetensors", "x");
    agree("labels of older weights", &labels, 1);
    write("pre/checkpoint/labels/labels-01.safetensors", "x");
    agree("fresh labels", &labels, 0);
}
