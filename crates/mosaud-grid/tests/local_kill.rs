//! SIGKILL to the scheduler process, at three points of a grid: its running steps die with it
//! (none runs on beside the next invocation's copy of it), and the next invocation finishes
//! the grid with the files of an uninterrupted one. The scheduler runs as its own process:
//! this test binary again, running only `scheduler_process`.

mod common;

use common::{events, fake_mosaud, smoke_grid};
use mosaud_grid::{Dataset, LocalOptions, Manifest, Plan, State, expand, run_local};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Set to the grid folder in the scheduler process.
const SCHEDULER_DIR: &str = "MOSAUD_GRID_TEST_SCHEDULER_DIR";

/// Complete × SUPE × seeds 1, 2 (data, 2 pretrainings, 2 labellings, 2 online runs), 2 jobs.
fn grid(dir: &Path) -> (Plan, LocalOptions) {
    let plan = expand(&smoke_grid(dir, &[Dataset::Complete], "supe", &[1, 2])).unwrap();
    let mut opts = LocalOptions::new(dir.join("mosaud"), 2);
    (opts.cores, opts.progress, opts.poll) = (2, false, Duration::from_millis(10));
    (plan, opts)
}

/// The scheduler when started by the test below; a no-op when run as a plain test.
#[test]
fn scheduler_process() {
    if let Some(dir) = std::env::var_os(SCHEDULER_DIR) {
        let (plan, opts) = grid(Path::new(&dir));
        run_local(&plan, &opts).unwrap();
    }
}

fn spawn_scheduler(dir: &Path) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "scheduler_process", "--test-threads=1"])
        .env(SCHEDULER_DIR, dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// The processes whose parent is `pid`, with their command lines (`/proc/*/stat`).
fn children(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else { continue };
        // `pid (comm) state ppid …`; comm may hold spaces, so split after the last ')'.
        let ppid = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok());
        if ppid == Some(pid) {
            let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
            out.push((p, String::from_utf8_lossy(&cmd).replace('\0', " ")));
        }
    }
    out
}

/// Whether `pid` still runs (a zombie waiting for its reaper does not).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')))
}

/// Every file under `out` but the logs, the manifest and temporary `.partial.*` files (a
/// write the kill interrupted: no reader opens them), with `dir` written as `<dir>`.
fn results(dir: &Path) -> Vec<(PathBuf, String)> {
    let out = dir.join("out");
    let mut found = Vec::new();
    let mut stack = vec![out.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let rel = p.strip_prefix(&out).unwrap().to_path_buf();
            if p.is_dir() {
                if rel != Path::new("logs") {
                    stack.push(p);
                }
            } else if rel != Path::new("manifest.json") && !rel.to_string_lossy().contains(".partial.") {
                let text = std::fs::read_to_string(&p).unwrap().replace(&dir.display().to_string(), "<dir>");
                found.push((rel, text));
            }
        }
    }
    found.sort();
    found
}

#[test]
fn a_killed_scheduler_takes_its_steps_along_and_the_next_one_finishes_the_grid() {
    let reference = tempfile::tempdir().unwrap();
    fake_mosaud(reference.path(), "no-such-command:*", false);
    let (plan, opts) = grid(reference.path());
    run_local(&plan, &opts).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let starts = |d: &Path| events(d).iter().filter(|e| e.start).count();
    let mut killed_children = Vec::new();
    // Kill points by the fake's start lines over all invocations: the data step (1st), the
    // two pretrainings at once (4th), then the online runs, which the fake makes wait 30 s
    // (a step that outlives its scheduler would still run when the grid is finished below).
    for (point, slow_train) in [(1, false), (4, false), (0, true)] {
        fake_mosaud(dir.path(), "no-such-command:*", slow_train);
        let mut scheduler = spawn_scheduler(dir.path());
        let t0 = Instant::now();
        let ready = || match slow_train {
            false => starts(dir.path()) >= point,
            true => events(dir.path()).iter().any(|e| e.start && e.args.starts_with("train")),
        };
        while !ready() {
            assert!(scheduler.try_wait().unwrap().is_none(), "the scheduler ended before kill point {point}");
            assert!(t0.elapsed() < Duration::from_secs(120), "kill point {point} not reached");
            std::thread::sleep(Duration::from_millis(5));
        }
        let running = children(scheduler.id());
        assert!(!running.is_empty(), "a step runs at the kill");
        // SAFETY: `kill` only sends a signal to our child's pid, not yet waited for.
        assert_eq!(unsafe { libc::kill(scheduler.id() as libc::pid_t, libc::SIGKILL) }, 0);
        scheduler.wait().unwrap();
        killed_children.extend(running);
    }

    fake_mosaud(dir.path(), "no-such-command:*", false);
    let (plan, opts) = grid(dir.path());
    let summary = run_local(&plan, &opts).unwrap();
    assert_eq!(summary.completed.len() + summary.skipped.len(), plan.steps.len(), "{summary:?}");
    let leftovers: Vec<_> = killed_children.iter().filter(|(pid, _)| alive(*pid)).collect();
    // The fake's `sleep 30` of a killed train outlives it; it writes nothing, but is ended here.
    for (pid, _) in &killed_children {
        // SAFETY: signals the process group our fake's shell led; only its `sleep` is left.
        unsafe { libc::kill(-(*pid as libc::pid_t), libc::SIGKILL) };
    }
    assert!(leftovers.is_empty(), "steps still running after their scheduler was killed: {leftovers:?}");
    for s in &plan.steps {
        let args = s.argv.join(" ");
        let ends = events(dir.path()).iter().filter(|e| !e.start && e.args == args).count();
        assert!(ends <= 1, "{} ran to its end {ends} times", s.id);
    }
    let m = Manifest::read(&dir.path().join("out/manifest.json")).unwrap().unwrap();
    assert!(m.steps.iter().all(|r| r.state == State::Done), "{:?}", m.steps);
    assert_eq!(results(dir.path()), results(reference.path()), "the grid's files");
}
