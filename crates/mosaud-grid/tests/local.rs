//! The local scheduler end to end with a fake `mosaud` (tests/common): dependencies first, at
//! most J at once, a second invocation skips everything, a failure blocks only its dependents
//! and is recorded in the manifest.

mod common;

use common::{Event, events, fake_mosaud, smoke_grid};
use mosaud_grid::{Dataset, FirstPick, FirstRuns, LocalOptions, Manifest, Plan, State, expand, run_local};
use std::time::Duration;

fn options(mosaud: &std::path::Path, jobs: usize) -> LocalOptions {
    let mut o = LocalOptions::new(mosaud, jobs);
    o.cores = 2;
    o.progress = false;
    o.poll = Duration::from_millis(10);
    o
}

/// (start ns, end ns) of the fake's run of each step, by the step's arguments.
fn intervals(plan: &Plan, ev: &[Event]) -> Vec<(String, u128, u128)> {
    plan.steps
        .iter()
        .filter_map(|s| {
            let args = s.argv.join(" ");
            let start = ev.iter().find(|e| e.start && e.args == args)?.ns;
            let end = ev.iter().find(|e| !e.start && e.args == args)?.ns;
            Some((s.id.clone(), start, end))
        })
        .collect()
}

#[test]
fn dependencies_first_at_most_j_at_once_and_a_rerun_skips_what_is_done() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let spec = smoke_grid(dir.path(), &[Dataset::Complete, Dataset::Mixed], "supe,mosaud", &[1, 2]);
    let plan = expand(&spec).unwrap();
    assert_eq!(plan.steps.len(), 2 * (1 + 2 * 3 + 4));

    // A partial online run is resumed, not skipped.
    let partial = dir.path().join("out/kitchen-mixed/supe-seed2/checkpoint/checkpoint.json");
    std::fs::create_dir_all(partial.parent().unwrap()).unwrap();
    std::fs::write(&partial, r#"{"env_step": 600}"#).unwrap();

    let summary = run_local(&plan, &options(&mosaud, 2)).unwrap();
    assert_eq!(summary.completed.len(), plan.steps.len(), "{summary:?}");
    assert!(summary.failed.is_empty() && summary.blocked.is_empty() && !summary.interrupted);

    let ev = events(dir.path());
    assert!(ev.iter().all(|e| e.threads == "1"), "OMP_NUM_THREADS is the per-job thread count");
    let iv = intervals(&plan, &ev);
    assert_eq!(iv.len(), plan.steps.len(), "every step ran once: {ev:?}");
    for s in &plan.steps {
        let (_, start, _) = iv.iter().find(|x| x.0 == s.id).unwrap();
        for d in &s.deps {
            let (_, _, dep_end) = iv.iter().find(|x| &x.0 == d).unwrap();
            assert!(dep_end < start, "{} started before its dependency {d} ended", s.id);
        }
    }
    let mut edges: Vec<(u128, i32)> = iv.iter().flat_map(|(_, s, e)| [(*s, 1), (*e, -1)]).collect();
    edges.sort_by_key(|&(t, d)| (t, d));
    let (mut now, mut most) = (0, 0);
    for (_, d) in edges {
        now += d;
        most = most.max(now);
    }
    assert_eq!(most, 2, "at most 2 at once, and 2 when there is work for both");

    let m = Manifest::read(&dir.path().join("out/manifest.json")).unwrap().unwrap();
    assert!(m.steps.iter().all(|r| r.state == State::Done), "{:?}", m.steps);
    let rec = m.record("online-kitchen-mixed-mosaud-seed1").unwrap();
    assert!(rec.fingerprint.as_ref().is_some_and(|f| f.len() == 64), "{:?}", rec.fingerprint);
    assert!(rec.started_unix_s.is_some() && rec.finished_unix_s.is_some());
    let log = std::fs::read_to_string(&rec.log).unwrap();
    assert!(log.contains("fake mosaud train --config") && log.contains("exit status: 0"), "{log}");
    let overlay = dir.path().join("out/configs/kitchen-mixed-pretrain-seed2.toml");
    assert!(std::fs::read_to_string(overlay).unwrap().contains("seed = 2"));

    // Everything is done: nothing runs again.
    let again = run_local(&plan, &options(&mosaud, 2)).unwrap();
    assert_eq!(again.skipped.len(), plan.steps.len(), "{again:?}");
    assert!(again.completed.is_empty());
    assert_eq!(events(dir.path()).len(), ev.len(), "the fake was not started again");
}

#[test]
fn a_failed_step_blocks_only_its_dependents_and_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "pretrain:*kitchen-mixed*", false);
    let spec = smoke_grid(dir.path(), &[Dataset::Complete, Dataset::Mixed], "supe,mosaud", &[1, 2]);
    let plan = expand(&spec).unwrap();
    let summary = run_local(&plan, &options(&mosaud, 1)).unwrap();
    let mixed = |id: &String| id.contains("kitchen-mixed");
    assert_eq!(summary.failed, ["pretrain-kitchen-mixed-seed1", "pretrain-kitchen-mixed-seed2"]);
    assert_eq!(summary.blocked.len(), 2 * 2 + 4, "labels and dynamics of 2 seeds, 4 online runs of mixed: {summary:?}");
    assert!(summary.blocked.iter().all(mixed));
    assert!(summary.completed.contains(&"data-kitchen-mixed".to_string()));
    assert_eq!(summary.completed.iter().filter(|id| !mixed(id)).count(), 1 + 2 * 3 + 4);

    let m = Manifest::read(&dir.path().join("out/manifest.json")).unwrap().unwrap();
    let rec = m.record("pretrain-kitchen-mixed-seed2").unwrap();
    assert!(matches!(rec.state, State::Failed { exit_code: Some(3), .. }), "{:?}", rec.state);
    assert!(std::fs::read_to_string(&rec.log).unwrap().contains("fake failure"));
    let blocked = m.record("online-kitchen-mixed-mosaud-seed2").unwrap();
    assert_eq!(blocked.state, State::Blocked { by: "pretrain-kitchen-mixed-seed2".into() });

    // Fixed, the next invocation runs only what is left.
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let before = events(dir.path()).len();
    let again = run_local(&plan, &options(&mosaud, 1)).unwrap();
    assert_eq!(again.completed.len(), 2 * 3 + 4, "{again:?}");
    assert_eq!(events(dir.path()).len() - before, 2 * (2 * 3 + 4), "start and end of each step left");
}

#[test]
fn too_many_threads_and_another_preset_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let mut spec = smoke_grid(dir.path(), &[Dataset::Complete], "supe", &[1]);
    spec.threads_per_job = 2;
    let e = run_local(&expand(&spec).unwrap(), &options(&mosaud, 2)).unwrap_err().to_string();
    assert!(e.contains("--jobs 2") && e.contains("--threads 2") && e.contains("2 cores"), "{e}");
    spec.threads_per_job = 1;
    run_local(&expand(&spec).unwrap(), &options(&mosaud, 2)).unwrap();
    spec.preset = mosaud_grid::Preset::Cpu;
    let e = run_local(&expand(&spec).unwrap(), &options(&mosaud, 2)).unwrap_err().to_string();
    assert!(e.contains("manifest.json") && e.contains("`smoke` grid") && e.contains("--out"), "{e}");
}

#[test]
fn one_job_runs_the_preparation_first_and_every_first_seed_before_a_second() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let spec = smoke_grid(dir.path(), &[Dataset::Complete, Dataset::Mixed], "supe,mosaud", &[1, 2]);
    let plan = expand(&spec).unwrap();
    let summary = run_local(&plan, &options(&mosaud, 1)).unwrap();
    assert_eq!(summary.completed.len(), plan.steps.len(), "{summary:?}");

    let mut iv = intervals(&plan, &events(dir.path()));
    iv.sort_by_key(|&(_, start, _)| start);
    let order: Vec<&mosaud_grid::Step> = iv.iter().map(|(id, _, _)| plan.step(id).unwrap()).collect();
    let first_online = order.iter().position(|s| s.kind == mosaud_grid::StepKind::Online).unwrap();
    assert!(
        order[first_online..].iter().all(|s| s.kind == mosaud_grid::StepKind::Online),
        "every preparation step before the first online run: {:?}",
        iv.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    let seeds: Vec<u64> = order[first_online..].iter().map(|s| s.seed.unwrap()).collect();
    assert_eq!(seeds, [1, 1, 1, 1, 2, 2, 2, 2], "online runs of seed 1 first: {seeds:?}");
}

/// The online steps in the order one job ran them, after `run` (on `dir/out`), with the
/// runs in `interrupted` given a checkpoint at env step 600 first.
fn online_order(methods: &str, interrupted: &str, run: impl FnOnce(&Plan, &mut LocalOptions)) -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let plan = expand(&smoke_grid(dir.path(), &[Dataset::Complete, Dataset::Mixed], methods, &[1, 2])).unwrap();
    let checkpoint = dir.path().join("out").join(interrupted).join("checkpoint/checkpoint.json");
    std::fs::create_dir_all(checkpoint.parent().unwrap()).unwrap();
    std::fs::write(&checkpoint, r#"{"env_step": 600}"#).unwrap();
    let mut opts = options(&mosaud, 1);
    run(&plan, &mut opts);
    let mut iv = intervals(&plan, &events(dir.path()));
    iv.sort_by_key(|&(_, start, _)| start);
    iv.into_iter()
        .map(|(id, ..)| id)
        .filter(|id| plan.step(id).unwrap().kind == mosaud_grid::StepKind::Online)
        .collect()
}

fn run_all(plan: &Plan, opts: &mut LocalOptions) {
    let summary = run_local(plan, opts).unwrap();
    assert_eq!(summary.completed.len(), plan.steps.len(), "{summary:?}");
}

#[test]
fn an_interrupted_run_goes_before_the_fresh_ones_even_of_a_lower_seed() {
    let online = online_order("supe,mosaud", "kitchen-mixed/mosaud-seed2", run_all);
    assert_eq!(online[0], "online-kitchen-mixed-mosaud-seed2", "the interrupted run first: {online:?}");
    let seed = |id: &String| id.rsplit_once("seed").unwrap().1.parse::<u64>().unwrap();
    let seeds: Vec<u64> = online[1..].iter().map(seed).collect();
    assert_eq!(seeds, [1, 1, 1, 1, 2, 2, 2], "then seed by seed: {online:?}");
}

#[test]
fn the_first_datasets_runs_go_before_the_others_after_the_interrupted_ones() {
    let online = online_order("supe", "kitchen-complete/supe-seed2", |plan, opts| {
        opts.first = FirstRuns(vec![FirstPick::Dataset(Dataset::Mixed)]);
        run_all(plan, opts);
    });
    let want = [
        "online-kitchen-complete-supe-seed2",
        "online-kitchen-mixed-supe-seed1",
        "online-kitchen-mixed-supe-seed2",
        "online-kitchen-complete-supe-seed1",
    ];
    assert_eq!(online, want);
}

#[test]
fn the_first_entries_go_in_their_order_and_each_seed_by_seed() {
    let online = online_order("supe,mosaud", "kitchen-complete/supe-seed2", |plan, opts| {
        opts.first = FirstRuns(vec![
            FirstPick::Method { name: "mosaud".into(), on: Some(Dataset::Mixed) },
            FirstPick::Dataset(Dataset::Complete),
        ]);
        run_all(plan, opts);
    });
    let want = [
        "online-kitchen-complete-supe-seed2",
        "online-kitchen-mixed-mosaud-seed1",
        "online-kitchen-mixed-mosaud-seed2",
        "online-kitchen-complete-supe-seed1",
        "online-kitchen-complete-mosaud-seed1",
        "online-kitchen-complete-mosaud-seed2",
        "online-kitchen-mixed-supe-seed1",
        "online-kitchen-mixed-supe-seed2",
    ];
    assert_eq!(online, want);
}

#[test]
fn a_second_spec_in_the_same_folder_keeps_the_first_specs_steps_in_the_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let first = expand(&smoke_grid(dir.path(), &[Dataset::Complete], "supe", &[1, 2])).unwrap();
    run_local(&first, &options(&mosaud, 2)).unwrap();

    // The first spec's seed 1 as a killed scheduler leaves it: `running`, not finished.
    let path = dir.path().join("out/manifest.json");
    let mut json: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let steps = json["steps"].as_array_mut().unwrap();
    let seed1 = steps.iter_mut().find(|s| s["id"] == "online-kitchen-complete-supe-seed1").unwrap();
    seed1["state"] = "running".into();
    seed1["done_when"]["max_env_steps"] = 1_000_000_000u64.into();
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();

    let second = expand(&smoke_grid(dir.path(), &[Dataset::Complete], "mosaud", &[1])).unwrap();
    run_local(&second, &options(&mosaud, 2)).unwrap();
    let m = Manifest::read(&path).unwrap().unwrap();
    let ids: Vec<&str> = m.steps.iter().map(|r| r.id.as_str()).collect();
    let own: Vec<&str> = second.steps.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids[..own.len()], own[..], "the running spec's steps first, in plan order");
    let kept = ["pretrain-kitchen-complete-seed2", "labels-kitchen-complete-seed2"];
    let kept = [&kept[..], &["online-kitchen-complete-supe-seed1", "online-kitchen-complete-supe-seed2"]].concat();
    assert_eq!(ids[own.len()..], kept[..], "then the first spec's steps that the second lacks (seed 2's preparation)");
    assert!(m.steps[..own.len()].iter().all(|r| r.state == State::Done), "{:?}", m.steps);
    let kept = m.record("online-kitchen-complete-supe-seed1").unwrap();
    assert_eq!(kept.state, State::NotStarted, "nothing runs it now");
    assert!(matches!(kept.progress, mosaud_grid::Status::Partial { .. }), "re-read: {:?}", kept.progress);
    assert_eq!(m.record("online-kitchen-complete-supe-seed2").unwrap().state, State::Done);
}
