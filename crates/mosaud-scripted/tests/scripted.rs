//! Scripted controllers and dataset assembly at small scale: subtask success rates, the
//! complete plan's length, finiteness, relabelling, and thread-count independence.

use mosaud_data::{FULL_OBS_DIM, WriteOptions, write_d4rl};
use mosaud_env::tasks::goal_vector;
use mosaud_env::{KitchenTask, TaskMask, TaskSetName, load_shared_model};
use mosaud_scripted::episode::mask_from_bits;
use mosaud_scripted::generate::{GenerateSpec, generate};
use mosaud_scripted::plans::COMPLETE_PLAN;
use mosaud_scripted::{Episode, ScriptedKitchen};
use rayon::prelude::*;

fn run_many(plan: &[KitchenTask], seeds: std::ops::Range<u64>) -> Vec<Episode> {
    let model = load_shared_model().expect("kitchen assets: run `cargo xtask setup`");
    seeds
        .into_par_iter()
        .map_init(|| ScriptedKitchen::new(model.clone(), 450).unwrap(), |k, s| k.run(plan, s).unwrap())
        .collect()
}

fn finite_and_bounded(ep: &Episode) {
    assert!(ep.observations.iter().all(|x| x.is_finite()));
    assert!(ep.actions.iter().all(|a| a.is_finite() && a.abs() <= 0.999));
    assert_eq!(ep.observations.len(), ep.len() * FULL_OBS_DIM);
}

#[test]
fn every_subtask_controller_succeeds_in_at_least_95_percent_from_reset() {
    for task in KitchenTask::ALL {
        let eps = run_many(&[task], 0..20);
        eps.iter().for_each(finite_and_bounded);
        let ok = eps.iter().filter(|e| e.succeeded()).count();
        assert!(ok >= 19, "{task}: {ok}/20 succeeded");
    }
}

#[test]
fn complete_plan_finishes_all_four_within_280_steps() {
    let eps = run_many(&COMPLETE_PLAN.tasks, 100..110);
    let four = TaskMask::from_tasks(TaskSetName::Complete.tasks());
    let mut done: Vec<usize> = eps
        .iter()
        .filter_map(|e| {
            finite_and_bounded(e);
            e.satisfied.iter().position(|&b| mask_from_bits(b).intersection(four) == four).map(|t| t + 1)
        })
        .collect();
    done.sort_unstable();
    let within = done.iter().filter(|&&t| t <= 280).count();
    assert!(within >= 9, "{within}/10 finished within 280 steps: {done:?}");
}

#[test]
fn generation_relabels_and_does_not_depend_on_the_thread_count() {
    let mut spec = GenerateSpec::new(TaskSetName::Complete, 7);
    spec.episodes = Some(2);
    let model = load_shared_model().unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| generate(&spec, model.clone(), &|| {}).unwrap())
    };
    let (one, meta1, report1) = run(1);
    let (two, meta2, _) = run(2);
    assert_eq!(one, two);
    assert_eq!(meta1, meta2);
    assert_eq!(report1.threads, 1);
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.hdf5"), dir.path().join("b.hdf5"));
    write_d4rl(&a, &one, &meta1, &WriteOptions::default()).unwrap();
    write_d4rl(&b, &two, &meta2, &WriteOptions::default()).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "same seed → same file");

    // Goal columns, rewards (targets satisfied after each action = on the next row's
    // observation), and the end markers follow D4RL's dataset mode.
    let targets = TaskMask::from_tasks(TaskSetName::Complete.tasks());
    let goal = goal_vector(targets);
    assert_eq!(one.episode_ends.len(), 2);
    assert_eq!(meta1.episode_plans, vec![COMPLETE_PLAN.label(); 2]);
    for ep in one.episodes() {
        for i in ep.clone() {
            let obs = one.observation(i);
            assert!(obs[30..].iter().zip(&goal).all(|(&o, &g)| o == g as f32));
            assert_eq!(one.terminals[i], i + 1 == ep.end);
            assert!(!one.timeouts[i]);
            if i + 1 < ep.end {
                let next: Vec<f64> = one.agent_observation(i + 1).iter().map(|&x| f64::from(x)).collect();
                let n = TaskMask::satisfied_by(&next).intersection(targets).len() as f32;
                assert_eq!(one.rewards[i], n, "row {i}");
            }
        }
        assert_eq!(one.rewards[ep.end - 1], 4.0);
    }
}
