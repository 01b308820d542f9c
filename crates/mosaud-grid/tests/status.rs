//! Status from hand-written run folders: done, partial, not started, malformed.

use mosaud_grid::{DoneWhen, Status, status};
use std::path::Path;
use std::time::{Duration, SystemTime};

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

#[test]
fn data_is_done_when_the_file_exists() {
    let dir = tempfile::tempdir().unwrap();
    let check = DoneWhen::FileExists { path: "data/kitchen-mixed.hdf5".into() };
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted);
    write(&dir.path().join("data/kitchen-mixed.hdf5"), "x");
    assert_eq!(status(&check, dir.path()).unwrap(), Status::Done);
}

#[test]
fn skills_are_done_at_the_preset_steps() {
    let dir = tempfile::tempdir().unwrap();
    let check = DoneWhen::SkillSteps { dir: "pre/checkpoint".into(), steps: 25_000 };
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted);
    let meta = dir.path().join("pre/checkpoint/checkpoint.json");
    write(&meta, r#"{"format": "mosaud-skills/1", "step": 24000, "weights_sha256": "aa"}"#);
    assert_eq!(status(&check, dir.path()).unwrap(), Status::Partial { at: 24_000, total: 25_000 });
    write(&meta, r#"{"step": 25000}"#);
    assert_eq!(status(&check, dir.path()).unwrap(), Status::Done);
    write(&meta, r#"{"step": 250"#);
    let e = status(&check, dir.path()).unwrap_err().to_string();
    assert!(e.contains("pre/checkpoint/checkpoint.json") && e.contains("not valid JSON"), "{e}");
    write(&meta, r#"{"steps": 250}"#);
    let e = status(&check, dir.path()).unwrap_err().to_string();
    assert!(e.contains("checkpoint.json") && e.contains("`step`"), "{e}");
}

#[test]
fn labels_are_done_when_a_cache_file_is_no_older_than_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let check = DoneWhen::Labels { checkpoint_dir: "pre/checkpoint".into() };
    write(&dir.path().join("pre/checkpoint/labels/labels-00ff.safetensors"), "x");
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted, "no checkpoint");
    write(&dir.path().join("pre/checkpoint/checkpoint.json"), r#"{"step": 1}"#);
    let cache = dir.path().join("pre/checkpoint/labels/labels-00ff.safetensors");
    let f = std::fs::File::options().write(true).open(&cache).unwrap();
    f.set_modified(SystemTime::now() - Duration::from_secs(3600)).unwrap();
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted, "labels of older weights");
    write(&cache, "y");
    assert_eq!(status(&check, dir.path()).unwrap(), Status::Done);
}

#[test]
fn dynamics_is_done_when_it_was_trained_on_the_current_skills() {
    let dir = tempfile::tempdir().unwrap();
    let check = DoneWhen::Dynamics { dir: "pre/dynamics".into(), skills_dir: "pre/checkpoint".into() };
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted);
    write(&dir.path().join("pre/checkpoint/checkpoint.json"), r#"{"step": 30, "weights_sha256": "abc"}"#);
    write(&dir.path().join("pre/dynamics/dynamics.json"), r#"{"skills_fingerprint": "old"}"#);
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted, "trained on other skills");
    write(&dir.path().join("pre/dynamics/dynamics.json"), r#"{"skills_fingerprint": "abc"}"#);
    assert_eq!(status(&check, dir.path()).unwrap(), Status::Done);
    write(&dir.path().join("pre/dynamics/dynamics.json"), "[]");
    let e = status(&check, dir.path()).unwrap_err().to_string();
    assert!(e.contains("dynamics.json"), "{e}");
}

#[test]
fn an_online_run_is_done_past_its_last_env_step() {
    let dir = tempfile::tempdir().unwrap();
    let check = DoneWhen::OnlineRun { run_dir: "run".into(), max_env_steps: 1200 };
    assert_eq!(status(&check, dir.path()).unwrap(), Status::NotStarted);
    let meta = dir.path().join("run/checkpoint/checkpoint.json");
    for (env_step, want) in [
        (600, Status::Partial { at: 600, total: 1200 }),
        (1200, Status::Partial { at: 1200, total: 1200 }),
        (1201, Status::Done),
    ] {
        write(
            &meta,
            &format!(r#"{{"format": "mosaud-online/1", "env_step": {env_step}, "online": {{"max_env_steps": 1200}}}}"#),
        );
        assert_eq!(status(&check, dir.path()).unwrap(), want, "env step {env_step}");
    }
    write(&meta, r#"{"env_step": "many"}"#);
    let e = status(&check, dir.path()).unwrap_err().to_string();
    assert!(e.contains("run/checkpoint/checkpoint.json") && e.contains("env_step"), "{e}");
}
