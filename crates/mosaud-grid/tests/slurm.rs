//! The Slurm emitter: the scripts of a smoke 3-dataset × 2-method × 2-seed grid, run task by
//! task with `SLURM_ARRAY_TASK_ID` set by hand and a fake `mosaud` (tests/common) that
//! records its arguments: the array sizes, the step of every index, the skip of a done step,
//! the resume of a partial one, failures and interrupts in the state files, and `submit.sh`
//! with a fake `sbatch`.

mod common;

use common::{events, fake_mosaud, smoke_grid};
use mosaud_grid::manifest::State;
use mosaud_grid::slurm::{Emitted, SlurmOptions, Stage, collect_argv};
use mosaud_grid::states::{StateFile, read_state, refresh_manifest, state_path};
use mosaud_grid::{Dataset, DoneWhen, Plan, Status, StepKind, emit, expand};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

struct Grid {
    dir: tempfile::TempDir,
    plan: Plan,
    emitted: Emitted,
}

impl Grid {
    fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }

    fn stage(&self, stage: Stage) -> &mosaud_grid::slurm::EmittedStage {
        self.emitted.stages.iter().find(|s| s.stage == stage).unwrap()
    }

    fn state(&self, id: &str) -> StateFile {
        read_state(&state_path(&self.out(), id)).unwrap().unwrap_or_else(|| panic!("no state file of {id}"))
    }
}

/// The smoke grid of the brief, emitted with a fake `mosaud` that fails where `fail` matches.
fn emitted(fail: &str, trap_train: bool) -> Grid {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), fail, trap_train);
    let spec = smoke_grid(dir.path(), &Dataset::ALL, "supe,mosaud", &[1, 2]);
    let plan = expand(&spec).unwrap();
    let opts = SlurmOptions { dir: dir.path().join("slurm"), mosaud, workdir: dir.path().to_path_buf() };
    let emitted = emit(&plan, &opts).unwrap();
    Grid { dir, plan, emitted }
}

/// Runs array task `index` of `script` as sbatch would, from another directory.
fn task(script: &Path, index: Option<usize>) -> Output {
    let mut c = Command::new("bash");
    c.arg(script).current_dir("/");
    for (k, _) in std::env::vars() {
        if k.starts_with("SLURM") {
            c.env_remove(k);
        }
    }
    c.env("SLURM_ARRAY_JOB_ID", "77");
    if let Some(i) = index {
        c.env("SLURM_ARRAY_TASK_ID", i.to_string());
    }
    c.output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Runs every task of every stage in submission order; the exit codes.
fn run_all(g: &Grid) -> Vec<(String, i32)> {
    let mut codes = Vec::new();
    for st in &g.emitted.stages {
        let n = st.steps.len();
        for i in 0..n {
            let o = task(&st.script, matches!(st.stage, Stage::Step(_)).then_some(i));
            codes.push((st.steps[i].clone(), o.status.code().unwrap_or(-1)));
        }
    }
    codes
}

fn bash_n(path: &Path) {
    let o = Command::new("bash").arg("-n").arg(path).output().unwrap();
    assert!(o.status.success(), "bash -n {}: {}", path.display(), text(&o));
}

#[test]
fn one_array_per_stage_sized_by_the_plan_with_its_resources_and_every_script_parses() {
    let g = emitted("no-such-command:*", false);
    let names: Vec<_> = g.emitted.stages.iter().map(|s| s.stage.name()).collect();
    assert_eq!(names, ["data", "pretrain", "labels", "dynamics", "online", "collect"]);
    let counts: Vec<_> = StepKind::ALL.iter().map(|&k| g.plan.count(k)).collect();
    assert_eq!(counts, [3, 4, 4, 4, 12], "kitchen-partial on kitchen-mixed's pretraining");
    let out = g.out();
    for (n, st) in g.emitted.stages.iter().enumerate() {
        let script = std::fs::read_to_string(&st.script).unwrap();
        assert_eq!(st.script.file_name().unwrap().to_string_lossy(), format!("{}-{}.sbatch", n + 1, st.stage.name()));
        for line in ["#SBATCH --cpus-per-task=1\n", "#SBATCH --mem=2G\n", &format!("OUT={}\n", out.display())] {
            assert!(script.contains(line), "{}: no {line:?}", st.script.display());
        }
        match st.stage {
            Stage::Step(kind) => {
                let ids: Vec<_> = g.plan.steps.iter().filter(|s| s.kind == kind).map(|s| s.id.clone()).collect();
                assert_eq!(st.steps, ids);
                assert!(script.contains(&format!("#SBATCH --array=0-{}\n", ids.len() - 1)), "{script}");
                assert!(script.contains("#SBATCH --time=0-00:20:00\n"));
                let log = out.join(format!("logs/slurm/{}-%A_%a.out", kind.name()));
                assert!(script.contains(&format!("#SBATCH --output={}\n", log.display())), "{script}");
                assert_eq!(script.contains("--signal=B:INT@"), kind == StepKind::Online);
            }
            Stage::Collect => {
                assert!(!script.contains("--array"));
                assert!(
                    script.contains(&format!("#SBATCH --output={}\n", out.join("logs/slurm/collect-%j.out").display()))
                );
            }
        }
        // No shell line before the #SBATCH lines, or sbatch ignores them.
        let lines: Vec<&str> = script.lines().collect();
        let first_code = lines.iter().position(|l| !l.starts_with('#') && !l.is_empty()).unwrap();
        let last_sbatch = lines.iter().rposition(|l| l.starts_with("#SBATCH")).unwrap();
        assert!(last_sbatch < first_code);
        bash_n(&st.script);
    }
    bash_n(&g.emitted.dir.join("lib.sh"));
    bash_n(&g.emitted.submit);
    // The inputs are written at emit time, and the manifest lists every step, not started.
    let overlay = out.join("configs/kitchen-mixed-pretrain-seed2.toml");
    assert!(std::fs::read_to_string(overlay).unwrap().contains("seed = 2"));
    let (m, _) = refresh_manifest(&out, g.dir.path()).unwrap().unwrap();
    assert_eq!(m.steps.len(), 27);
    assert!(m.steps.iter().all(|r| r.state == State::NotStarted));
}

#[test]
fn each_index_runs_its_steps_command_a_second_submission_skips_everything_and_a_partial_run_resumes() {
    let g = emitted("no-such-command:*", false);
    let codes = run_all(&g);
    assert!(codes.iter().all(|(_, c)| *c == 0), "{codes:?}");

    // Every task ran the plan's argv of the step at its index, in submission order.
    let ev = events(g.dir.path());
    let starts: Vec<_> = ev.iter().filter(|e| e.start).map(|e| e.args.clone()).collect();
    let mut want: Vec<String> = Vec::new();
    for st in &g.emitted.stages {
        for id in &st.steps {
            want.push(match g.plan.step(id) {
                Some(step) => step.argv.join(" "),
                None => collect_argv(&g.plan).join(" "),
            });
        }
    }
    assert_eq!(starts, want);
    assert!(ev.iter().all(|e| e.threads == "1"), "OMP_NUM_THREADS is the step's");

    // Each task wrote its state file and appended to its step's log; the manifest merges them.
    for step in &g.plan.steps {
        let s = g.state(&step.id);
        assert_eq!((s.state.clone(), s.skipped), (State::Done, false), "{}", step.id);
        assert!(s.started_unix_s.unwrap() <= s.finished_unix_s.unwrap());
        assert_eq!(s.slurm_job.as_deref().map(|j| j.starts_with("77_")), Some(true));
        let log = std::fs::read_to_string(g.out().join(format!("logs/{}.log", step.id))).unwrap();
        assert!(log.contains(" start: OMP_NUM_THREADS=1 RAYON_NUM_THREADS=1 ") && log.contains("exit status: 0"));
    }
    assert_eq!(g.state("collect").state, State::Done);
    let (m, merged) = refresh_manifest(&g.out(), g.dir.path()).unwrap().unwrap();
    assert_eq!(merged, g.plan.steps.len());
    assert!(m.steps.iter().all(|r| r.state == State::Done && r.progress == Status::Done && r.started_unix_s.is_some()));

    // Submitting again: every step's task finds it done and runs nothing; the times stay.
    let before: Vec<_> = g.plan.steps.iter().map(|s| g.state(&s.id)).collect();
    let codes = run_all(&g);
    assert!(codes.iter().all(|(_, c)| *c == 0), "{codes:?}");
    let again = events(g.dir.path());
    assert_eq!(again.iter().filter(|e| e.start).count(), ev.iter().filter(|e| e.start).count() + 1, "only collect");
    for (step, old) in g.plan.steps.iter().zip(before) {
        let s = g.state(&step.id);
        assert!(s.skipped && s.state == State::Done, "{}: {s:?}", step.id);
        assert_eq!((s.started_unix_s, s.finished_unix_s), (old.started_unix_s, old.finished_unix_s));
    }

    // A partial online run is run again (and resumes from its checkpoint).
    let online = g.stage(Stage::Step(StepKind::Online));
    let i = online.steps.iter().position(|id| id == "online-kitchen-partial-mosaud-seed2").unwrap();
    let DoneWhen::OnlineRun { run_dir, .. } = &g.plan.step(&online.steps[i]).unwrap().done_when else { panic!() };
    std::fs::write(run_dir.join("checkpoint/checkpoint.json"), r#"{"env_step": 600}"#).unwrap();
    let o = task(&online.script, Some(i));
    assert!(o.status.success() && text(&o).contains("resuming at 600/1200"), "{}", text(&o));
    let last = events(g.dir.path()).into_iter().rfind(|e| e.start).unwrap();
    assert_eq!(last.args, g.plan.step(&online.steps[i]).unwrap().argv.join(" "));
    assert!(!g.state(&online.steps[i]).skipped);

    // An index outside the table is refused.
    let o = task(&online.script, Some(12));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn a_failed_step_is_recorded_with_its_exit_code_and_merged_into_the_manifest() {
    let g = emitted("pretrain:*kitchen-mixed*", false);
    for st in &g.emitted.stages[..2] {
        for (i, id) in st.steps.iter().enumerate() {
            let o = task(&st.script, Some(i));
            assert_eq!(
                o.status.success(),
                !id.contains("kitchen-mixed") || id.starts_with("data"),
                "{id}: {}",
                text(&o)
            );
        }
    }
    let failed = "pretrain-kitchen-mixed-seed1";
    assert_eq!(g.state(failed).state, State::Failed { exit_code: Some(3), detail: "exited 3".into() });
    let (m, _) = refresh_manifest(&g.out(), g.dir.path()).unwrap().unwrap();
    assert_eq!(m.record(failed).unwrap().state, State::Failed { exit_code: Some(3), detail: "exited 3".into() });
    assert_eq!(
        m.record("pretrain-kitchen-mixed-seed2").unwrap().state.clone(),
        g.state("pretrain-kitchen-mixed-seed2").state
    );
    assert_eq!(m.record("pretrain-kitchen-complete-seed1").unwrap().state, State::Done);
    assert_eq!(m.record("labels-kitchen-complete-seed1").unwrap().state, State::NotStarted);
}

#[test]
fn a_signal_to_the_batch_shell_is_forwarded_and_the_step_is_recorded_interrupted() {
    let g = emitted("no-such-command:*", true);
    let online = g.stage(Stage::Step(StepKind::Online));
    let mut c = Command::new("bash");
    c.arg(&online.script).env("SLURM_ARRAY_TASK_ID", "0").stdout(std::process::Stdio::piped());
    // slurmstepd starts batch scripts with default signal dispositions; a test run from a
    // background job (`nohup … &`) inherits SIGINT ignored, which bash cannot trap.
    // SAFETY: signal(2) is async-signal-safe, so it may run between fork and exec.
    unsafe {
        use std::os::unix::process::CommandExt;
        c.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let child = c.spawn().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    // This task's `train` start, not an earlier stage's: then the batch shell waits on it.
    while !events(g.dir.path()).iter().any(|e| e.start && e.args.starts_with("train")) {
        assert!(std::time::Instant::now() < deadline, "the fake never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: kill(2) with the pid of a child that has not been reaped yet.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let fake = std::fs::read_to_string(g.dir.path().join("fake.log")).unwrap();
    assert!(fake.contains("sigint"), "the fake got the forwarded SIGINT: {fake}");
    assert_eq!(g.state(&online.steps[0]).state, State::Interrupted { exit_code: 130 });
}

#[test]
fn submit_chains_the_stages_with_afterok_and_refuses_while_the_last_submission_runs() {
    let g = emitted("no-such-command:*", false);
    let bin = g.dir.path().join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let calls = g.dir.path().join("sbatch.calls");
    let fake = |name: &str, body: &str| {
        use std::os::unix::fs::PermissionsExt;
        let p = bin.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    };
    fake(
        "sbatch",
        &format!("echo \"$*\" >> {c}\nn=$(wc -l < {c})\necho \"$((100 + n));cluster\"", c = calls.display()),
    );
    fake("squeue", "exit 0");
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let submit =
        || Command::new("bash").arg(&g.emitted.submit).arg("--partition=x").env("PATH", &path).output().unwrap();
    let o = submit();
    assert!(o.status.success(), "{}", text(&o));
    let lines: Vec<String> = std::fs::read_to_string(&calls).unwrap().lines().map(String::from).collect();
    assert_eq!(lines.len(), 6);
    for (k, (line, st)) in lines.iter().zip(&g.emitted.stages).enumerate() {
        assert!(line.starts_with("--parsable ") && line.contains("--partition=x"), "{line}");
        assert!(line.ends_with(&st.script.display().to_string()), "stage {k} in order: {line}");
        if k == 0 {
            assert!(!line.contains("--dependency"), "{line}");
        } else {
            let dep = format!("--dependency=afterok:{} --kill-on-invalid-dep=yes", 100 + k);
            assert!(line.contains(&dep), "stage {k} after stage {}: {line}", k - 1);
        }
    }
    let jobs = std::fs::read_to_string(g.emitted.dir.join("jobs.txt")).unwrap();
    assert_eq!(jobs, "data 101\npretrain 102\nlabels 103\ndynamics 104\nonline 105\ncollect 106\n");

    fake("squeue", "echo '105_3 RUNNING'");
    let o = submit();
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("still queued or running"), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(&calls).unwrap().lines().count(), 6, "nothing submitted");
}

#[test]
fn emitting_names_the_folder_it_cannot_write_and_a_missing_binary() {
    let g = emitted("no-such-command:*", false);
    let file = g.dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let opts = SlurmOptions { dir: file.join("slurm"), mosaud: g.dir.path().join("mosaud"), workdir: "/".into() };
    let e = emit(&g.plan, &opts).unwrap_err().to_string();
    assert!(e.contains("a-file/slurm") && e.contains("not a writable folder"), "{e}");
    let opts = SlurmOptions { dir: g.dir.path().join("s2"), mosaud: g.dir.path().join("nope"), workdir: "/".into() };
    let e = emit(&g.plan, &opts).unwrap_err().to_string();
    assert!(e.contains("nope") && e.contains("--mosaud"), "{e}");
}
