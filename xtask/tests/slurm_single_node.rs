//! The smoke grid on a real Slurm: `reproduce-figure1 --emit slurm`, `submit.sh`, wait, then
//! check that every step is done, that the stages ran in order (start and end times of every
//! array task from `scontrol show job`), and that submitting again skips every step.
//!
//! Not part of `cargo test`: it needs a running slurmctld and slurmd (on this machine:
//! `scripts/slurm-single-node.sh start`) and target/release/mosaud, and takes minutes. Run it
//! with
//!
//! ```sh
//! cargo test -p xtask --test slurm_single_node -- --ignored --nocapture
//! ```
//!
//! `MOSAUD_SLURM_CHECK_DIR` (default: a new folder in /tmp) holds the scripts and the grid and
//! is kept; `MOSAUD_SLURM_CHECK_TIMEOUT_S` (default 5400) bounds each submission's wait. The
//! collect stage (`mosaud figure`) may fail when the binary has no `figure` subcommand; the
//! test then checks everything up to it and says so.

use mosaud_grid::manifest::State;
use mosaud_grid::states::{read_state, refresh_manifest, state_path};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn sh(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{cmd:?} failed: {text}");
    text
}

/// One array task (or job) as `scontrol show job -o` reports it.
#[derive(Debug, Clone)]
struct Task {
    stage: String,
    index: Option<usize>,
    state: String,
    start: String,
    end: String,
}

fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace().find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

/// Every task of the submission in `jobs.txt` (`<stage> <job id>` lines).
fn tasks(jobs: &[(String, String)]) -> Vec<Task> {
    let mut all = Vec::new();
    for (stage, id) in jobs {
        let text = sh(Command::new("scontrol").args(["show", "job", "-o", id]));
        for line in text.lines().filter(|l| l.starts_with("JobId=")) {
            all.push(Task {
                stage: stage.clone(),
                index: field(line, "ArrayTaskId").and_then(|i| i.parse().ok()),
                state: field(line, "JobState").unwrap_or("?").to_string(),
                start: field(line, "StartTime").unwrap_or("?").to_string(),
                end: field(line, "EndTime").unwrap_or("?").to_string(),
            });
        }
    }
    all
}

fn read_jobs(dir: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(dir.join("jobs.txt")).unwrap();
    text.lines().filter_map(|l| l.split_once(' ')).map(|(s, i)| (s.to_string(), i.to_string())).collect()
}

/// Submits, then waits until no job of the submission is queued or running; the wall time.
fn submit_and_wait(dir: &Path, out: &Path, timeout: Duration) -> (Vec<(String, String)>, Duration) {
    let t0 = Instant::now();
    println!("{}", sh(Command::new("bash").arg(dir.join("submit.sh"))));
    let jobs = read_jobs(dir);
    let ids: Vec<&str> = jobs.iter().map(|(_, i)| i.as_str()).collect();
    let mut last_print = Instant::now();
    loop {
        let q = sh(Command::new("squeue").args(["-h", "-o", "%i %T", "-j", &ids.join(",")]));
        if q.trim().is_empty() {
            break;
        }
        assert!(t0.elapsed() < timeout, "still queued after {timeout:?}:\n{q}");
        if last_print.elapsed() > Duration::from_secs(60) {
            let states = std::fs::read_dir(out.join("states")).map_or(0, |d| d.count());
            println!(
                "{:>5.0} s: {} jobs queued or running, {states} state files",
                t0.elapsed().as_secs_f64(),
                q.lines().count()
            );
            last_print = Instant::now();
        }
        std::thread::sleep(Duration::from_secs(5));
    }
    (jobs, t0.elapsed())
}

#[test]
#[ignore = "needs a running Slurm (scripts/slurm-single-node.sh start) and target/release/mosaud; minutes"]
fn the_smoke_grid_runs_on_slurm_in_stage_order_and_a_second_submission_skips_every_step() {
    let root = root();
    let mosaud = root.join("target/release/mosaud");
    assert!(mosaud.is_file(), "{}: build it with `cargo build --release --bin mosaud`", mosaud.display());
    let sinfo = Command::new("sinfo").args(["-h", "-o", "%T"]).output();
    assert!(
        sinfo.as_ref().is_ok_and(|o| o.status.success()),
        "no Slurm here: start one with `scripts/slurm-single-node.sh start` ({sinfo:?})"
    );
    let stamp = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs();
    let base = std::env::var_os("MOSAUD_SLURM_CHECK_DIR")
        .map_or_else(|| std::env::temp_dir().join(format!("mosaud-slurm-check-{stamp}")), PathBuf::from);
    let timeout = Duration::from_secs(
        std::env::var("MOSAUD_SLURM_CHECK_TIMEOUT_S").ok().and_then(|s| s.parse().ok()).unwrap_or(5400),
    );
    let (out, dir) = (base.join("out"), base.join("slurm"));
    println!("scripts in {}, grid in {}", dir.display(), out.display());
    let emitted = sh(Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce-figure1", "--preset", "smoke", "--seeds", "2"])
        .args(["--datasets", "kitchen-complete,kitchen-partial,kitchen-mixed", "--methods", "supe,mosaud"])
        .arg("--out")
        .arg(&out)
        .arg("--mosaud")
        .arg(&mosaud)
        .args(["--emit", "slurm"])
        .arg(&dir));
    println!("{emitted}");
    assert!(emitted.contains(&dir.join("submit.sh").display().to_string()), "prints the submit command");

    // The figure may not be in this binary yet.
    let has_figure = Command::new(&mosaud).args(["figure", "--help"]).output().is_ok_and(|o| o.status.success());

    let (jobs, wall) = submit_and_wait(&dir, &out, timeout);
    println!("first submission: {:.0} s from submit to the last job's end", wall.as_secs_f64());
    let all = tasks(&jobs);
    let manifest = refresh_manifest(&out, &root).unwrap().expect("the emitter wrote a manifest").0;
    let mut by_stage: BTreeMap<usize, Vec<&Task>> = BTreeMap::new();
    for t in &all {
        by_stage.entry(jobs.iter().position(|(s, _)| *s == t.stage).unwrap()).or_default().push(t);
    }
    for (k, (stage, _)) in jobs.iter().enumerate() {
        let ts = &by_stage[&k];
        let want =
            if stage == "collect" { 1 } else { manifest.steps.iter().filter(|r| r.kind.name() == stage).count() };
        assert_eq!(ts.len(), want, "{stage}: one task per step");
        for t in ts {
            if stage == "collect" && !has_figure {
                assert_eq!(t.state, "FAILED", "collect without `mosaud figure`: {t:?}");
            } else {
                assert_eq!(t.state, "COMPLETED", "{t:?}");
            }
        }
        if k > 0 {
            // ISO 8601 times of one clock: text order is time order.
            let prev_end = by_stage[&(k - 1)].iter().map(|t| t.end.as_str()).max().unwrap();
            let first_start = ts.iter().map(|t| t.start.as_str()).min().unwrap();
            assert!(
                prev_end <= first_start,
                "{stage} started at {first_start} before {} ended at {prev_end}",
                jobs[k - 1].0
            );
            println!(
                "{stage:<9} {} tasks, {first_start} .. {}",
                ts.len(),
                ts.iter().map(|t| t.end.as_str()).max().unwrap()
            );
        }
    }
    for t in all.iter().filter(|t| t.stage != "collect") {
        assert!(t.index.is_some(), "array task: {t:?}");
    }
    for r in &manifest.steps {
        assert_eq!((&r.state, r.progress.is_done()), (&State::Done, true), "{}", r.id);
    }
    let collect = read_state(&state_path(&out, "collect")).unwrap().expect("collect wrote its state");
    if has_figure {
        assert_eq!(collect.state, State::Done);
        assert!(out.join("figure1.png").is_file());
    } else {
        println!("collect failed as expected: this mosaud has no `figure` subcommand ({:?})", collect.state);
    }

    // Submitting again: every step's task finds it done and runs nothing.
    let before: Vec<_> =
        manifest.steps.iter().map(|r| read_state(&state_path(&out, &r.id)).unwrap().unwrap()).collect();
    let (jobs2, wall2) = submit_and_wait(&dir, &out, timeout);
    println!("second submission: {:.0} s", wall2.as_secs_f64());
    for t in tasks(&jobs2).iter().filter(|t| t.stage != "collect") {
        assert_eq!(t.state, "COMPLETED", "{t:?}");
    }
    for (r, old) in manifest.steps.iter().zip(before) {
        let s = read_state(&state_path(&out, &r.id)).unwrap().unwrap();
        assert!(s.skipped && s.state == State::Done, "{}: {s:?}", r.id);
        assert_eq!((s.started_unix_s, s.finished_unix_s), (old.started_unix_s, old.finished_unix_s), "{}", r.id);
    }
    println!("{} steps done in stage order, all skipped on the second submission", manifest.steps.len());
}
