//! SIGINT to the scheduler: no more steps start, the running ones get SIGINT (the fake's
//! `train` stops with exit 130, as `mosaud train` does at a checkpoint), the manifest says so,
//! and the next invocation finishes the grid. Alone in its test binary: the signal goes to the
//! whole process.

mod common;

use common::{events, fake_mosaud, smoke_grid};
use mosaud_grid::{Dataset, LocalOptions, Manifest, State, expand, run_local};
use std::time::{Duration, Instant};

#[test]
fn sigint_stops_launching_forwards_to_the_children_and_the_next_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", true);
    let spec = smoke_grid(dir.path(), &[Dataset::Complete], "supe", &[1, 2]);
    let plan = expand(&spec).unwrap();
    let mut opts = LocalOptions::new(&mosaud, 1);
    (opts.cores, opts.progress, opts.poll) = (1, false, Duration::from_millis(10));

    let watched = dir.path().to_path_buf();
    let sender = std::thread::spawn(move || {
        let t0 = Instant::now();
        while !events(&watched).iter().any(|e| e.start && e.args.starts_with("train")) {
            assert!(t0.elapsed() < Duration::from_secs(30), "train never started");
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(200)); // the fake's trap is set before it logs
        // SAFETY: sending a signal to this process; run_local handles SIGINT while it runs.
        unsafe { libc::kill(libc::getpid(), libc::SIGINT) };
    });
    let t0 = Instant::now();
    let summary = run_local(&plan, &opts).unwrap();
    sender.join().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(20), "the trapped train (sleep 30) was not stopped");
    assert!(summary.interrupted, "{summary:?}");
    assert_eq!(summary.left, ["online-kitchen-complete-supe-seed1", "online-kitchen-complete-supe-seed2"]);
    let m = Manifest::read(&dir.path().join("out/manifest.json")).unwrap().unwrap();
    let first = m.record("online-kitchen-complete-supe-seed1").unwrap();
    assert_eq!(first.state, State::Interrupted { exit_code: 130 });
    assert_eq!(m.record("online-kitchen-complete-supe-seed2").unwrap().state, State::NotStarted);
    let log = std::fs::read_to_string(dir.path().join("fake.log")).unwrap();
    assert_eq!(log.matches("sigint").count(), 1, "one SIGINT reached the child: {log}");

    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let again = run_local(&plan, &LocalOptions { mosaud, ..opts }).unwrap();
    assert_eq!(again.completed.len(), 2, "{again:?}");
    assert_eq!(again.skipped.len(), plan.steps.len() - 2);
}
