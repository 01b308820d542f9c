//! Killed at points spread over their progress and run again, `mosaud data generate`,
//! `mosaud pretrain` and `mosaud dynamics pretrain` end with what an uninterrupted run writes
//! (`train` online is `train_resume.rs`'s; its skill pretraining is here), and no kill leaves a half-written file under a name a
//! reader opens. What each promises, and so what is compared:
//!
//! - `data generate` writes its file once, at the end, atomically, and has nothing to resume:
//!   after a kill the old file is still there byte for byte; a rerun writes the same bytes
//!   (same seed → same file). SIGINT/SIGTERM have no handler: nothing to save, it dies.
//! - `pretrain` resumes bit for bit from its last checkpoint (docs/skills.md): same weights
//!   SHA-256, same validation columns; SIGINT/SIGTERM stop at the next checkpoint step, 130/143.
//! - `dynamics pretrain` keeps the skills' checkpoint and labels; D has no intermediate
//!   checkpoint and restarts, seeded, so its checkpoint is byte-identical too.

mod support;

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use support::{Watched, config, dataset, files, mosaud, read_json, run_ok, sets, skill_checkpoint, whole_checkpoint};

/// Rows of a pretraining `metrics.csv` as their cells (none when missing).
fn rows(pretrain_dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(pretrain_dir.join("metrics.csv")).unwrap_or_default();
    text.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

/// The last step logged in a pretraining `metrics.csv` by complete rows.
fn logged_step(pretrain_dir: &Path) -> u64 {
    rows(pretrain_dir).iter().filter(|r| r.len() == 7).filter_map(|r| r[0].parse().ok()).max().unwrap_or(0)
}

fn step(meta: &Option<serde_json::Value>) -> u64 {
    meta.as_ref().map_or(0, |m| m["step"].as_u64().unwrap())
}

/// The step of the skill checkpoint while its run goes on (its weights file may be replaced
/// meanwhile, so only the atomically written JSON is read).
fn checkpoint_step(pretrain_dir: &Path) -> u64 {
    step(&read_json(&pretrain_dir.join("checkpoint/checkpoint.json")))
}

#[test]
fn data_generate_killed_keeps_the_old_file_and_reruns_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    // The generator's debug lines (one per controller phase) measure its progress.
    let generate = |out: &Path| {
        let mut c = mosaud();
        c.env("RUST_LOG", "warn,mosaud_scripted=debug");
        c.args(["data", "generate", "--dataset", "kitchen-complete", "--episodes", "3", "--seed", "1", "--out"])
            .arg(out);
        c
    };
    let reference = dir.path().join("reference.hdf5");
    let (status, lines) = Watched::spawn(&mut generate(&reference)).finish();
    assert!(status.success(), "{}", lines.join("\n"));
    let progress = |lines: &[String]| lines.iter().filter(|l| l.contains("mosaud_scripted")).count();
    let total = progress(&lines);
    assert!(total >= 20, "too few progress lines to place kills on: {total}");

    // An older dataset under the name: every kill must leave it whole and unchanged.
    let out = dir.path().join("kitchen-complete.hdf5");
    std::fs::copy(dataset(), &out).unwrap();
    let old = std::fs::read(&out).unwrap();
    for (fraction, signal) in
        [(0.1, libc::SIGKILL), (0.4, libc::SIGTERM), (0.6, libc::SIGINT), (0.8, libc::SIGKILL), (0.95, libc::SIGKILL)]
    {
        let mut w = Watched::spawn(&mut generate(&out));
        let target = (fraction * total as f64) as usize;
        w.wait_until(&format!("{fraction} of the episodes"), |w| progress(&w.stderr()) >= target);
        let (status, _) = w.signal(signal);
        assert_eq!(status.signal(), Some(signal), "no handler: the signal ends it ({status})");
        assert!(std::fs::read(&out).unwrap() == old, "killed at {fraction}: the old file changed");
        assert_eq!(files(dir.path()), ["kitchen-complete.hdf5", "reference.hdf5"], "only temporary files besides");
    }
    run_ok(&mut generate(&out));
    assert!(std::fs::read(&out).unwrap() == std::fs::read(&reference).unwrap(), "the rerun's file differs");
}

#[test]
fn pretrain_killed_or_stopped_resumes_to_the_uninterrupted_weights() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    // 90 smoke steps: rows every 10, checkpoints every 15, so kills fall between both.
    let pretrain = |out: &Path| {
        let mut c = mosaud();
        c.env("RUST_LOG", "warn,mosaud=info");
        c.args(["pretrain", "--config"]).arg(config()).args(["--preset", "smoke", "--steps", "90", "--dataset"]);
        c.arg(dataset()).arg("--out-dir").arg(out);
        c
    };
    run_ok(&mut pretrain(&a));
    let reference = skill_checkpoint(&a).expect("a checkpoint");
    assert_eq!(reference["step"], 90);

    // Where each run restarted (the windows of rows straddling one are not in the checkpoint).
    let mut resumed_at = Vec::new();
    for (target, signal, code) in [
        (20, libc::SIGINT, Some(130)),
        (40, libc::SIGTERM, Some(143)),
        (55, libc::SIGKILL, None),
        (70, libc::SIGKILL, None),
        (85, libc::SIGKILL, None),
    ] {
        resumed_at.push(step(&skill_checkpoint(&b)));
        let mut w = Watched::spawn(&mut pretrain(&b));
        // After its "pretraining" line the folder is resumed: the rows are this run's.
        w.wait_until(&format!("step {target}"), |w| {
            w.stderr().iter().any(|l| l.contains("start_step")) && logged_step(&b) >= target
        });
        let at = logged_step(&b);
        let (status, err) = w.signal(signal);
        assert_eq!(status.code(), code, "after signal {signal}: {status}\n{}", err.join("\n"));
        let saved = step(&skill_checkpoint(&b));
        assert!(saved.is_multiple_of(15), "a checkpoint only at multiples of checkpoint_every: {saved}");
        if code.is_some() {
            assert!(saved >= at && logged_step(&b) <= saved, "stopped at the next checkpoint: {at} → {saved}");
        }
    }
    resumed_at.push(step(&skill_checkpoint(&b)));
    let out = run_ok(&mut pretrain(&b));
    assert!(out.contains("resumed pretraining"), "{out}");
    assert_eq!(skill_checkpoint(&b).unwrap()["weights_sha256"], reference["weights_sha256"], "final weights");

    // Every row's step and validation terms; the train terms where their window (the steps
    // since the previous row) did not straddle a restart, since the window is not saved.
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra.len(), rb.len(), "rows");
    for (i, (x, y)) in ra.iter().zip(&rb).enumerate() {
        assert_eq!((&x[0], &x[4], &x[5]), (&y[0], &y[4], &y[5]), "step, val_nll, val_kl");
        let (from, to): (u64, u64) = (if i == 0 { 0 } else { ra[i - 1][0].parse().unwrap() }, x[0].parse().unwrap());
        if !resumed_at.iter().any(|&r| from < r && r < to) {
            assert_eq!(&x[1..4], &y[1..4], "train terms of the row at step {to}");
        }
    }
}

/// `mosaud train` pretrains the skills first when they are missing (the README's main
/// command); a SIGINT then stops that pretraining at its next checkpoint step, as `mosaud
/// pretrain` does, and the same command continues from there.
#[test]
fn train_stopped_in_its_skill_pretraining_keeps_the_checkpoint_and_continues() {
    let dir = tempfile::tempdir().unwrap();
    let pretrain_dir = dir.path().join("pretrain");
    let train = || {
        let mut c = mosaud();
        c.env("RUST_LOG", "warn,mosaud=info");
        c.args(["train", "--config"]).arg(config()).args(["--preset", "smoke"]);
        c.args(sets(dataset(), &pretrain_dir));
        for set in ["pretrain.steps=90", "pretrain.checkpoint_every=15", "pretrain.log_every=10"] {
            c.args(["--set", set]);
        }
        c.arg("--set").arg(format!("online.out_dir={}", dir.path().join("run").display()));
        c
    };
    let mut w = Watched::spawn(&mut train());
    w.wait_until("step 20", |w| {
        w.stderr().iter().any(|l| l.contains("start_step")) && logged_step(&pretrain_dir) >= 20
    });
    let at = logged_step(&pretrain_dir);
    let (status, err) = w.signal(libc::SIGINT);
    assert_eq!(status.code(), Some(130), "{status}\n{}", err.join("\n"));
    assert!(err.iter().any(|l| l.contains("pretraining stopped at step")), "{}", err.join("\n"));
    let saved = step(&skill_checkpoint(&pretrain_dir));
    assert!(saved.is_multiple_of(15) && saved >= at && saved < 90, "stopped at the next checkpoint: {at} → {saved}");
    assert!(!dir.path().join("run").exists(), "the online phase had not started");

    let out = run_ok(&mut train());
    assert!(out.contains("resumed pretraining"), "{out}");
    assert_eq!(step(&skill_checkpoint(&pretrain_dir)), 90);
    assert!(dir.path().join("run/eval.csv").exists(), "then it trained online");
}

#[test]
fn dynamics_pretrain_killed_at_each_stage_reruns_to_the_same_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a/pretrain"), dir.path().join("b/pretrain"));
    // 400 steps of D, so that its training is long enough to be killed in.
    let pretrain_d = |out: &Path| {
        let mut c = mosaud();
        c.args(["dynamics", "pretrain", "--config"]).arg(config()).args(["--preset", "smoke"]);
        c.args(sets(dataset(), out)).args(["--set", "dynamics.pretrain.max_steps=400"]);
        c
    };
    let whole_d = |p: &Path| whole_checkpoint(&p.join("dynamics"), "dynamics.json", "weights_file", "weights_sha256");
    run_ok(&mut pretrain_d(&a));
    let reference = whole_d(&a).expect("a dynamics checkpoint");
    let labels = |p: &Path| files(&p.join("checkpoint/labels"));
    assert_eq!(labels(&a).len(), 1, "one labels file");

    let training_d = |w: &Watched| w.stderr().iter().any(|l| l.starts_with("dynamics pretraining:"));
    type Ready<'a> = Box<dyn Fn(&Watched) -> bool + 'a>;
    let points: [(&str, Ready, libc::c_int); 4] = [
        ("skill pretraining", Box::new(|_: &Watched| logged_step(&b) >= 10), libc::SIGKILL),
        ("skills done: labels or D", Box::new(|_: &Watched| checkpoint_step(&b) == 30), libc::SIGKILL),
        ("D training", Box::new(training_d), libc::SIGTERM),
        ("D training again", Box::new(training_d), libc::SIGKILL),
    ];
    for (point, ready, signal) in points {
        let mut w = Watched::spawn(&mut pretrain_d(&b));
        w.wait_until(point, |w| ready(w));
        let (status, _) = w.signal(signal);
        assert_eq!(status.signal(), Some(signal), "{point}: {status}");
        // Whatever is on disk is whole: the skill checkpoint, D's, and the labels (named by
        // the checkpoint's fingerprint, so equal to the uninterrupted run's).
        skill_checkpoint(&b);
        whole_d(&b);
        for f in labels(&b) {
            let (x, y) = (a.join("checkpoint/labels").join(&f), b.join("checkpoint/labels").join(&f));
            assert!(std::fs::read(x).ok() == std::fs::read(y).ok(), "{point}: labels file {f}");
        }
    }
    run_ok(&mut pretrain_d(&b));
    assert_eq!(skill_checkpoint(&b).unwrap()["weights_sha256"], skill_checkpoint(&a).unwrap()["weights_sha256"]);
    assert_eq!(labels(&b), labels(&a));
    assert_eq!(whole_d(&b).unwrap(), reference, "D's checkpoint (weights SHA-256, losses, steps)");
}
