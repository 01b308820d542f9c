//! Carrying a grid's started work to a new machine: what a save takes and leaves, that a
//! restore on an empty folder gives the same step states and bytes, a finished run carried
//! until the record has it, the refusals (a file that does not match its SHA-256, a running
//! grid), the scheduler's saves while steps run, and a save cut off between its renames.

use mosaud_base::dir_lock::DirLock;
use mosaud_base::hash::sha256_file;
use mosaud_grid::carry::{NOT_IN_RECORD, read_index, readable};
use mosaud_grid::{
    Dataset, DoneWhen, GridSpec, Plan, Status, StepKind, expand, restore_carry, save_carry, save_carry_while_running,
    status,
};
use std::path::{Path, PathBuf};

fn write(path: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

fn plan() -> Plan {
    let mut spec = GridSpec::new("results/figure1");
    spec.datasets = vec![Dataset::Complete];
    spec.seeds = vec![1, 2];
    spec.share_pretraining = true;
    expand(&spec).unwrap()
}

fn folder(plan: &Plan, kind: StepKind, id_part: &str) -> (String, DoneWhen) {
    let s = plan.steps.iter().find(|s| s.kind == kind && s.id.contains(id_part)).unwrap();
    (s.id.clone(), s.done_when.clone())
}

/// A checkpoint folder: `<file>` with `content`, and `json` naming it with its SHA-256.
fn checkpoint(dir: &Path, json: &str, file_key: &str, sha_key: &str, file: &str, content: &[u8], extra: &str) {
    write(&dir.join(file), content);
    let sha = sha256_file(&dir.join(file)).unwrap();
    let text = format!(r#"{{"{file_key}": "{file}", "{sha_key}": "{sha}", {extra}}}"#);
    write(&dir.join(json), text.as_bytes());
}

/// On `work`: the pretraining at `skill_step`, its dynamics model, MoSAUD seed 1 at
/// `env_step` (with the files a run folder has) and SUPE seed 1 finished.
fn machine(work: &Path, plan: &Plan, skill_step: u64, env_step: u64) -> PathBuf {
    let (_, DoneWhen::SkillSteps { dir, .. }) = folder(plan, StepKind::Pretrain, "") else { unreachable!() };
    let skills = work.join(&dir);
    checkpoint(
        &skills,
        "checkpoint.json",
        "weights_file",
        "weights_sha256",
        "weights-1.safetensors",
        b"vae",
        &format!(r#""step": {skill_step}"#),
    );
    let weights = sha256_file(&skills.join("weights-1.safetensors")).unwrap();
    write(&skills.join("labels/labels-x.safetensors"), b"labels: recomputed, not carried");
    let (_, DoneWhen::Dynamics { dir, .. }) = folder(plan, StepKind::Dynamics, "") else { unreachable!() };
    let extra = format!(r#""skills_fingerprint": "{weights}""#);
    checkpoint(
        &work.join(dir),
        "dynamics.json",
        "weights_file",
        "weights_sha256",
        "dynamics-9.safetensors",
        b"D",
        &extra,
    );
    let (_, DoneWhen::OnlineRun { run_dir, .. }) = folder(plan, StepKind::Online, "mosaud-seed1") else {
        unreachable!()
    };
    let run = work.join(run_dir);
    let state = format!("state-{env_step}.safetensors");
    let extra = format!(r#""env_step": {env_step}"#);
    checkpoint(&run.join("checkpoint"), "checkpoint.json", "state_file", "state_sha256", &state, b"sac+replay", &extra);
    write(&run.join("eval.csv"), format!("env_step,return\n0,0\n{env_step},0.5\n").as_bytes());
    write(&run.join("config.toml"), b"[online]\nseed = 1\n");
    write(&run.join(".mosaud.lock"), b"pid 1");
    write(&run.join("eval.csv.partial.1.0"), b"half a write");
    write(&run.join("videos/eval-0.mp4"), b"not carried");
    let (_, DoneWhen::OnlineRun { run_dir, .. }) = folder(plan, StepKind::Online, "supe-seed1") else { unreachable!() };
    let supe = work.join(run_dir);
    checkpoint(
        &supe.join("checkpoint"),
        "checkpoint.json",
        "state_file",
        "state_sha256",
        "state-9.safetensors",
        b"s",
        r#""env_step": 60004"#,
    );
    write(&supe.join("eval.csv"), b"env_step,return\n0,0\n60000,0.9\n");
    run
}

/// The record holding SUPE seed 1's finished curve.
fn record_with_supe(work: &Path) -> PathBuf {
    let record = work.join("record");
    write(&record.join("kitchen-complete/supe-seed1/eval.csv"), b"env_step,return\n0,0\n60000,0.9\n");
    record
}

fn states(plan: &Plan, work: &Path) -> Vec<Status> {
    plan.steps.iter().map(|s| status(&s.done_when, work).unwrap()).collect()
}

#[test]
fn a_restore_on_a_new_machine_gives_the_saved_steps_states_and_bytes() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = plan();
    let run = machine(a.path(), &plan, 20_000, 12_000);
    let record = record_with_supe(a.path());
    let carry = a.path().join("checkpoints/figure1");

    let saved = save_carry(&plan, a.path(), &carry, Some(&record)).unwrap();
    let kinds: Vec<StepKind> = saved.carried.iter().map(|c| c.kind).collect();
    assert_eq!(kinds, [StepKind::Pretrain, StepKind::Dynamics, StepKind::Online]);
    let left: Vec<&str> = saved.left.iter().map(|(_, why)| why.as_str()).collect();
    assert!(left.contains(&"finished: its curve is in the record"), "{left:?}");
    let carried_run = carry.join("kitchen-complete/mosaud-seed1");
    let mut names: Vec<String> =
        walk(&carried_run).iter().map(|p| p.strip_prefix(&carried_run).unwrap().display().to_string()).collect();
    names.sort();
    assert_eq!(names, ["checkpoint/checkpoint.json", "checkpoint/state-12000.safetensors", "config.toml", "eval.csv"]);
    assert!(!carry.join("kitchen-complete/supe-seed1").exists(), "a finished run is the record's");
    assert!(!walk(&carry).iter().any(|p| p.to_string_lossy().contains("labels")), "labels are recomputed");

    let dry = restore_carry(&plan, b.path(), &carry, true).unwrap();
    assert_eq!(dry.carried, saved.carried);
    assert!(!b.path().join("results").exists(), "a dry run writes nothing");
    let restored = restore_carry(&plan, b.path(), &carry, false).unwrap();
    assert_eq!(restored.carried, saved.carried);
    let here = states(&plan, b.path());
    let there = states(&plan, a.path());
    for ((step, h), t) in plan.steps.iter().zip(&here).zip(&there) {
        let expected = match step.kind {
            StepKind::Data | StepKind::Labels => Status::NotStarted,
            StepKind::Online if step.id.contains("supe-seed1") => Status::NotStarted, // adopted from the record
            _ => *t,
        };
        assert_eq!(*h, expected, "{}", step.id);
    }
    let moved = b.path().join(run.strip_prefix(a.path()).unwrap());
    for f in ["eval.csv", "config.toml", "checkpoint/checkpoint.json", "checkpoint/state-12000.safetensors"] {
        assert_eq!(std::fs::read(moved.join(f)).unwrap(), std::fs::read(run.join(f)).unwrap(), "{f}");
    }

    let again = restore_carry(&plan, b.path(), &carry, false).unwrap();
    assert!(again.carried.is_empty(), "what is here already is not written again");
    assert!(again.left.iter().any(|(_, why)| why == "at 12000/60000 here, at 12000/60000 carried"), "{:?}", again.left);
}

#[test]
fn a_second_save_replaces_the_first_whole_and_a_restore_only_moves_a_step_forward() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = plan();
    let record = record_with_supe(a.path());
    let carry = a.path().join("checkpoints/figure1");
    machine(a.path(), &plan, 20_000, 12_000);
    save_carry(&plan, a.path(), &carry, Some(&record)).unwrap();
    machine(b.path(), &plan, 20_000, 4_000); // behind the carry
    let run = machine(a.path(), &plan, 20_000, 16_000);
    std::fs::remove_file(run.join("checkpoint/state-12000.safetensors")).unwrap();
    save_carry(&plan, a.path(), &carry, Some(&record)).unwrap();
    let files = walk(&carry);
    assert!(files.iter().any(|p| p.ends_with("checkpoint/state-16000.safetensors")));
    assert!(!files.iter().any(|p| p.ends_with("checkpoint/state-12000.safetensors")), "the older state is gone");
    assert!(
        !a.path().join("checkpoints/figure1.partial").exists() && !a.path().join("checkpoints/figure1.old").exists()
    );

    let restored = restore_carry(&plan, b.path(), &carry, false).unwrap();
    let ids: Vec<&str> = restored.carried.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids.len(), 1, "only the run behind the carry is replaced: {ids:?}");
    assert!(ids[0].contains("mosaud-seed1"));
    let (_, done) = folder(&plan, StepKind::Online, "mosaud-seed1");
    assert_eq!(status(&done, b.path()).unwrap(), Status::Partial { at: 16_000, total: 60_000 });

    // A grid ahead of the carry keeps its own.
    machine(b.path(), &plan, 20_000, 20_000);
    let left = restore_carry(&plan, b.path(), &carry, false).unwrap();
    assert!(left.carried.is_empty());
    assert_eq!(status(&done, b.path()).unwrap(), Status::Partial { at: 20_000, total: 60_000 });
}

#[test]
fn a_finished_run_missing_from_the_record_is_carried_until_the_record_has_it() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = plan();
    machine(a.path(), &plan, 20_000, 12_000);
    let carry = a.path().join("checkpoints/figure1");
    let (supe, _) = folder(&plan, StepKind::Online, "supe-seed1");
    for record in [None, Some(a.path().join("empty-record"))] {
        let saved = save_carry(&plan, a.path(), &carry, record.as_deref()).unwrap();
        assert!(saved.left.contains(&(supe.clone(), NOT_IN_RECORD.to_string())), "{:?}", saved.left);
        assert!(saved.carried.iter().any(|c| c.id == supe && c.status == Status::Done));
    }
    restore_carry(&plan, b.path(), &carry, false).unwrap();
    let done_on_b = plan.steps.iter().find(|s| s.id == supe).map(|s| status(&s.done_when, b.path()).unwrap());
    assert_eq!(done_on_b, Some(Status::Done), "the new machine has the finished run");
    let saved = save_carry(&plan, a.path(), &carry, Some(&record_with_supe(a.path()))).unwrap();
    assert!(saved.carried.iter().all(|c| c.id != supe), "once in the record it is the record's");
    assert!(!carry.join("kitchen-complete/supe-seed1").exists());
}

#[test]
fn a_save_refuses_a_file_that_changed_and_a_save_while_running_tries_again() {
    let a = tempfile::tempdir().unwrap();
    let plan = plan();
    let run = machine(a.path(), &plan, 20_000, 12_000);
    let carry = a.path().join("checkpoints/figure1");
    let record = record_with_supe(a.path());
    write(&run.join("checkpoint/state-12000.safetensors"), b"rewritten after its JSON");
    let e = save_carry(&plan, a.path(), &carry, Some(&record)).unwrap_err().to_string();
    assert!(e.contains("state-12000.safetensors") && e.contains("stop the grid"), "{e}");
    assert!(!carry.exists(), "a failed save leaves no carry");

    // The scheduler's own saves run beside its lock; the run's next checkpoint lands meanwhile.
    let _grid = DirLock::acquire(&a.path().join("results/figure1"), "the grid").unwrap();
    let pause = std::time::Duration::from_millis(200);
    let e = save_carry_while_running(&plan, a.path(), &carry, Some(&record), 2, pause).unwrap_err();
    assert!(e.to_string().contains("state-12000.safetensors"), "{e}");
    let next = run.clone();
    let writer = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(50));
        let c = next.join("checkpoint");
        checkpoint(
            &c,
            "checkpoint.json",
            "state_file",
            "state_sha256",
            "state-16000.safetensors",
            b"s",
            r#""env_step": 16000"#,
        );
    });
    let saved = save_carry_while_running(&plan, a.path(), &carry, Some(&record), 10, pause).unwrap();
    writer.join().unwrap();
    assert!(saved.carried.iter().any(|c| c.status == Status::Partial { at: 16_000, total: 60_000 }));
    assert!(carry.join("kitchen-complete/mosaud-seed1/checkpoint/state-16000.safetensors").is_file());
}

#[test]
fn a_save_cut_off_between_its_renames_leaves_a_carry_that_restores() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = plan();
    machine(a.path(), &plan, 20_000, 12_000);
    let record = record_with_supe(a.path());
    let carry = a.path().join("checkpoints/figure1");
    save_carry(&plan, a.path(), &carry, Some(&record)).unwrap();
    let old = a.path().join("checkpoints/figure1.old");
    std::fs::rename(&carry, &old).unwrap(); // the old carry set aside, the new one not in place
    assert_eq!(readable(&carry), old);
    let restored = restore_carry(&plan, b.path(), &carry, false).unwrap();
    assert_eq!(restored.carried.len(), 3);
    let (mosaud, done_when) = folder(&plan, StepKind::Online, "mosaud-seed1");
    assert!(restored.carried.iter().any(|c| c.id == mosaud));
    assert_eq!(status(&done_when, b.path()).unwrap(), Status::Partial { at: 12_000, total: 60_000 });
    save_carry(&plan, b.path(), &carry, Some(&record)).unwrap();
    assert!(carry.join("carry.json").is_file() && !old.exists());
}

#[test]
fn a_save_fails_while_the_grid_runs_and_keeps_steps_of_other_grids() {
    let a = tempfile::tempdir().unwrap();
    let plan = plan();
    machine(a.path(), &plan, 20_000, 12_000);
    let record = record_with_supe(a.path());
    let carry = a.path().join("checkpoints/figure1");
    {
        let _grid = DirLock::acquire(&a.path().join("results/figure1"), "the grid").unwrap();
        let e = save_carry(&plan, a.path(), &carry, Some(&record)).unwrap_err().to_string();
        assert!(e.contains("in use"), "{e}");
    }
    save_carry(&plan, a.path(), &carry, Some(&record)).unwrap();
    // The same carry saved by a grid of kitchen-mixed only keeps kitchen-complete's steps.
    let mut spec = GridSpec::new("results/figure1");
    spec.datasets = vec![Dataset::Mixed];
    let other = expand(&spec).unwrap();
    let saved = save_carry(&other, a.path(), &carry, Some(&record)).unwrap();
    assert_eq!(saved.carried.len(), 3, "{:?}", saved.left);
    assert_eq!(read_index(&carry).unwrap().unwrap().steps, saved.carried);
    assert!(carry.join("kitchen-complete/mosaud-seed1/checkpoint/state-12000.safetensors").is_file());
}

#[test]
fn a_save_never_moves_a_step_back() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = plan();
    let record = record_with_supe(a.path());
    let carry = a.path().join("checkpoints/figure1");
    machine(a.path(), &plan, 20_000, 12_000);
    let first = save_carry(&plan, a.path(), &carry, Some(&record)).unwrap();
    // A machine whose grid was not restored: its run is behind, its pretraining not started.
    let run = machine(b.path(), &plan, 20_000, 4_000);
    let (_, DoneWhen::SkillSteps { dir, .. }) = folder(&plan, StepKind::Pretrain, "") else { unreachable!() };
    std::fs::remove_dir_all(b.path().join(dir)).unwrap();
    let b_record = record_with_supe(b.path());
    let second = save_carry(&plan, b.path(), &carry, Some(&b_record)).unwrap();
    assert_eq!(second.carried, first.carried, "the carry's pretraining and run stay as they were");
    assert!(second.left.iter().any(|(_, why)| why == "at 4000/60000 here, at 12000/60000 carried: the carry's kept"));
    assert!(carry.join("kitchen-complete/mosaud-seed1/checkpoint/state-12000.safetensors").is_file());
    assert!(!carry.join("kitchen-complete/mosaud-seed1/checkpoint/state-4000.safetensors").exists());
    assert!(run.join("checkpoint/state-4000.safetensors").is_file(), "the grid folder is only read");
}

#[test]
fn a_damaged_carry_is_refused_naming_the_file() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = plan();
    machine(a.path(), &plan, 20_000, 12_000);
    let carry = a.path().join("checkpoints/figure1");
    save_carry(&plan, a.path(), &carry, Some(&record_with_supe(a.path()))).unwrap();
    write(&carry.join("kitchen-complete/mosaud-seed1/checkpoint/state-12000.safetensors"), b"bit rot");
    let e = restore_carry(&plan, b.path(), &carry, false).unwrap_err().to_string();
    assert!(e.contains("state-12000.safetensors") && e.contains("SHA-256"), "{e}");
    write(&carry.join("carry.json"), b"{}");
    let e = restore_carry(&plan, b.path(), &carry, false).unwrap_err().to_string();
    assert!(e.contains("carry.json") && e.contains("not a carry index"), "{e}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}
