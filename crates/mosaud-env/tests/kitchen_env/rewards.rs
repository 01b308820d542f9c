//! Task thresholds, reward modes, termination and truncation.

use super::common::{ZERO_ACTION, config, env, qpos_at_distance, state_with_goals};
use KitchenTask::*;
use mosaud_base::{Env, EnvError};
use mosaud_env::layout::{INIT_QPOS, NV};
use mosaud_env::{BONUS_THRESH, KitchenConfig, KitchenTask, RewardMode, TaskMask, TaskSetName};

#[test]
fn thresholds_of_all_seven_tasks_on_hand_set_states() {
    assert_eq!(BONUS_THRESH, 0.3);
    assert!(TaskMask::satisfied_by(&INIT_QPOS).is_empty(), "no task is done at reset");
    for task in KitchenTask::ALL {
        for sign in [-1.0, 1.0] {
            let inside = qpos_at_distance(task, sign * 0.299_999);
            let outside = qpos_at_distance(task, sign * 0.300_001);
            assert!(task.is_satisfied(&inside), "{task} at distance 0.299999 should be satisfied");
            assert!(!task.is_satisfied(&outside), "{task} at distance 0.300001 should not be");
            assert!(TaskMask::satisfied_by(&inside).contains(task));
            assert!(!TaskMask::satisfied_by(&outside).contains(task));
        }
    }
    // The 7-d kettle distance counts every coordinate: 0.2 off in x and in qz is 0.283 < 0.3,
    // 0.22 off in both is 0.311.
    let mut q = qpos_at_distance(Kettle, 0.2);
    q[29] += 0.2;
    assert!(Kettle.is_satisfied(&q));
    let mut q = qpos_at_distance(Kettle, 0.22);
    q[29] += 0.22;
    assert!(!Kettle.is_satisfied(&q));
}

#[test]
fn env_thresholds_of_all_seven_tasks_on_hand_set_states() {
    // Through the env (noise off): set the state, read the observation's task check.
    let mut e = env(config(&KitchenTask::ALL, RewardMode::Dataset, false));
    e.reset(0).unwrap();
    assert!(e.satisfied().is_empty());
    for task in KitchenTask::ALL {
        for (offset, want) in [(0.299_99, true), (-0.299_99, true), (0.300_01, false), (-0.300_01, false)] {
            e.set_state(&qpos_at_distance(task, offset), &[0.0; NV]).unwrap();
            assert_eq!(
                e.satisfied(),
                if want { TaskMask::from_tasks(&[task]) } else { TaskMask::EMPTY },
                "{task} at {offset}"
            );
        }
    }
}

#[test]
fn env_checks_tasks_on_the_observation_after_set_state() {
    // Just inside / just outside on the microwave door (a 1-d task, noise off).
    for (offset, want) in [(0.25, true), (0.35, false)] {
        let mut e = env(config(&[Microwave], RewardMode::Dataset, false));
        e.reset(1).unwrap();
        e.set_state(&qpos_at_distance(Microwave, offset), &[0.0; NV]).unwrap();
        let s = e.step(&ZERO_ACTION).unwrap();
        assert_eq!(s.info.satisfied.contains(Microwave), want, "door offset {offset}");
        assert_eq!(s.reward, if want { 1.0 } else { 0.0 });
    }
}

/// Runs `steps` zero-action steps from a state with the microwave and slide cabinet done.
fn rewards_from_done_state(cfg: KitchenConfig, steps: usize) -> Vec<(f32, bool, bool)> {
    let mut e = env(cfg);
    e.reset(3).unwrap();
    let (q, v) = state_with_goals(&[Microwave, SlideCabinet]);
    e.set_state(&q, &v).unwrap();
    (0..steps).map_while(|_| e.step(&ZERO_ACTION).ok().map(|s| (s.reward, s.terminated, s.truncated))).collect()
}

#[test]
fn online_pays_once_dataset_pays_every_step_on_the_same_trajectory() {
    let mut online = KitchenConfig::named(TaskSetName::Partial);
    online.observation_noise = false;
    let dataset = KitchenConfig { reward_mode: RewardMode::Dataset, ..online.clone() };
    let training = KitchenConfig { reward_mode: RewardMode::Training, ..online.clone() };
    let on = rewards_from_done_state(online, 5);
    let ds = rewards_from_done_state(dataset, 5);
    assert_eq!(on.iter().map(|r| r.0).collect::<Vec<_>>(), vec![2.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(ds.iter().map(|r| r.0).collect::<Vec<_>>(), vec![2.0; 5]);
    assert_eq!(rewards_from_done_state(training, 5), ds);
    assert!(on.iter().chain(&ds).all(|&(_, term, trunc)| !term && !trunc));
}

#[test]
fn online_terminates_when_the_last_target_completes_dataset_never_does() {
    let mut e = env(config(&[Microwave, SlideCabinet], RewardMode::Online, true));
    e.reset(11).unwrap();
    let (q, v) = state_with_goals(&[Microwave]);
    e.set_state(&q, &v).unwrap();
    let s = e.step(&ZERO_ACTION).unwrap();
    assert_eq!((s.reward, s.terminated, s.truncated), (1.0, false, false));
    assert_eq!(s.info.newly_completed, TaskMask::from_tasks(&[Microwave]));
    let s = e.step(&ZERO_ACTION).unwrap();
    assert_eq!((s.reward, s.terminated), (0.0, false), "a completed task pays once");

    let (q, v) = state_with_goals(&[Microwave, SlideCabinet]);
    e.set_state(&q, &v).unwrap();
    let s = e.step(&ZERO_ACTION).unwrap();
    assert_eq!((s.reward, s.terminated, s.truncated), (1.0, true, false));
    assert_eq!(s.info.completion_count(), 2);
    assert_eq!(s.info.step, 3);
    assert!(matches!(e.step(&ZERO_ACTION), Err(EnvError::EpisodeOver)));

    // Dataset mode: all targets satisfied, the episode goes on.
    let ds = rewards_from_done_state(config(&[Microwave, SlideCabinet], RewardMode::Dataset, true), 3);
    assert_eq!(ds, vec![(2.0, false, false); 3]);
}

#[test]
fn truncation_at_280_steps() {
    let mut e = env(KitchenConfig::default());
    assert_eq!(e.max_episode_steps(), 280);
    e.reset(5).unwrap();
    for t in 1..=280 {
        let s = e.step(&ZERO_ACTION).unwrap();
        assert!(!s.terminated);
        assert_eq!(s.truncated, t == 280, "step {t}");
        assert_eq!(s.info.step, t);
    }
    assert!(matches!(e.step(&ZERO_ACTION), Err(EnvError::EpisodeOver)));
    // A new episode starts cleanly.
    e.reset(5).unwrap();
    assert!(!e.step(&ZERO_ACTION).unwrap().done());
}
