//! Skill execution: discounting, episode end inside a skill, no double counting.

use super::common::{ZERO_ACTION, config, env, state_with_goals};
use KitchenTask::*;
use mosaud_base::{Env, EnvError, Step};
use mosaud_env::skill::{execute_skill, skill_policy};
use mosaud_env::{KitchenTask, RewardMode};

fn zero_policy(_obs: &[f32], _skill: &[f32]) -> Vec<f32> {
    ZERO_ACTION.to_vec()
}

#[test]
fn discounted_reward_over_the_horizon() {
    let mut e = env(config(&[Microwave, SlideCabinet], RewardMode::Training, true));
    e.reset(2).unwrap();
    let (q, v) = state_with_goals(&[Microwave]);
    let s0 = e.set_state(&q, &v).unwrap();
    let skill = [0.25f32; 8];
    let mut seen = Vec::new();
    let out = execute_skill(&mut e, &s0, &skill, 4, 0.99, |obs: &[f32], z: &[f32]| {
        seen.push((obs.to_vec(), z.to_vec()));
        ZERO_ACTION.to_vec()
    })
    .unwrap();
    let t = &out.transition;
    let want = 1.0 + 0.99 + 0.99f64.powi(2) + 0.99f64.powi(3);
    assert!((f64::from(t.reward) - want).abs() < 1e-6, "{} vs {want}", t.reward);
    assert_eq!((t.mask, t.done), (1.0, false));
    assert_eq!(t.observation, s0);
    assert_eq!(t.skill, skill.to_vec());
    assert_eq!(out.steps.len(), 4);
    assert_eq!(t.next_observation, out.steps[3].observation);
    assert_eq!(out.undiscounted_reward(), 4.0);
    // The policy is re-conditioned on the newest observation, with the skill fixed.
    assert_eq!(seen[0].0, s0);
    for (k, (obs, z)) in seen.iter().enumerate().skip(1) {
        assert_eq!(*obs, out.steps[k - 1].observation);
        assert_eq!(*z, skill.to_vec());
    }
}

#[test]
fn truncation_inside_a_skill_stops_there_with_mask_one() {
    let mut cfg = config(&[Microwave], RewardMode::Training, true);
    cfg.max_episode_steps = 6;
    let mut e = env(cfg);
    let s0 = e.reset(4).unwrap();
    let first = execute_skill(&mut e, &s0, &[0.0; 8], 4, 0.99, zero_policy).unwrap();
    assert!(!first.transition.done);
    let second = execute_skill(&mut e, &first.transition.next_observation, &[0.0; 8], 4, 0.99, zero_policy).unwrap();
    assert_eq!(second.steps.len(), 2, "the episode ends after 6 steps = 4 + 2");
    assert!(second.truncated() && !second.terminated());
    assert_eq!((second.transition.mask, second.transition.done), (1.0, true));
    assert!(matches!(
        execute_skill(&mut e, &second.transition.next_observation, &[0.0; 8], 4, 0.99, zero_policy),
        Err(EnvError::EpisodeOver)
    ));
}

#[test]
fn termination_inside_a_skill_stops_there_with_mask_zero() {
    let mut e = env(config(&[Microwave], RewardMode::Online, true));
    e.reset(9).unwrap();
    let (q, v) = state_with_goals(&[Microwave]);
    let s0 = e.set_state(&q, &v).unwrap();
    let out = execute_skill(&mut e, &s0, &[0.0; 8], 4, 0.99, zero_policy).unwrap();
    assert_eq!(out.steps.len(), 1);
    assert!(out.terminated());
    assert_eq!((out.transition.reward, out.transition.mask, out.transition.done), (1.0, 0.0, true));
}

/// A scripted env: step t (1-based) pays `rewards[t-1]`, terminates after the last one.
struct Scripted {
    rewards: Vec<f32>,
    t: usize,
}

impl Env for Scripted {
    type Info = ();
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn max_episode_steps(&self) -> usize {
        100
    }
    fn reset(&mut self, _seed: u64) -> Result<Vec<f32>, EnvError> {
        self.t = 0;
        Ok(vec![0.0])
    }
    fn step(&mut self, _a: &[f32]) -> Result<Step<()>, EnvError> {
        if self.t >= self.rewards.len() {
            return Err(EnvError::EpisodeOver);
        }
        self.t += 1;
        Ok(Step {
            observation: vec![self.t as f32],
            reward: self.rewards[self.t - 1],
            terminated: self.t == self.rewards.len(),
            truncated: false,
            info: (),
        })
    }
}

/// The reference's `MetaPolicyActionWrapper` eval return: at each skill boundary it sums a
/// window of the last H step rewards, so a skill cut after k+1 < H steps re-counts the
/// previous skill's last H-1-k rewards (reference-algorithm.md §11).
fn reference_window_return(rewards: &[f32], h: usize) -> f32 {
    let mut total = 0.0;
    let mut t = 0;
    while t < rewards.len() {
        let end = (t + h).min(rewards.len());
        let start = end.saturating_sub(h);
        total += rewards[start..end].iter().sum::<f32>();
        t = end;
    }
    total
}

#[test]
fn a_completion_is_never_counted_twice_when_the_episode_ends_inside_a_skill() {
    // Task A completes on the last step of skill 1 (step 4), task B on the first step of
    // skill 2 (step 5), which ends the episode.
    let rewards = vec![0.0, 0.0, 0.0, 1.0, 1.0];
    assert_eq!(reference_window_return(&rewards, 4), 3.0, "the reference would count A twice");

    let mut env = Scripted { rewards: rewards.clone(), t: 0 };
    let mut obs = env.reset(0).unwrap();
    let mut total = 0.0;
    loop {
        let out = execute_skill(&mut env, &obs, &[0.0], 4, 1.0, |_: &[f32], _: &[f32]| vec![0.0]).unwrap();
        total += out.transition.reward;
        obs = out.transition.next_observation.clone();
        if out.transition.done {
            assert_eq!(out.steps.len(), 1);
            break;
        }
    }
    assert_eq!(total, 2.0);
}

#[test]
fn kitchen_eval_return_counts_each_completion_once() {
    // Online mode, two tasks: the microwave is done from the start (pays on step 1), the
    // slide cabinet is hand-set between skills (a scripted "perfect" skill) and completes on
    // the first step of skill 2, which ends the episode inside that skill.
    let mut e = env(config(&[Microwave, SlideCabinet], RewardMode::Online, false));
    e.reset(0).unwrap();
    let (q, v) = state_with_goals(&[Microwave]);
    let mut obs = e.set_state(&q, &v).unwrap();
    let mut total = 0.0;
    let mut skills = 0;
    loop {
        let out = execute_skill(&mut e, &obs, &[0.0; 8], 4, 1.0, zero_policy).unwrap();
        total += out.transition.reward;
        skills += 1;
        if out.transition.done {
            assert!(out.terminated());
            assert_eq!(out.steps.len(), 1);
            break;
        }
        let (q, v) = state_with_goals(&[Microwave, SlideCabinet]);
        obs = e.set_state(&q, &v).unwrap();
    }
    assert_eq!(skills, 2);
    assert_eq!(total, 2.0);
    assert_eq!(e.completed().len(), 2);
}

#[test]
fn skill_policy_picks_a_new_skill_every_horizon_steps() {
    let mut calls = 0;
    let mut pi = skill_policy(
        4,
        |obs: &[f32]| {
            calls += 1;
            vec![obs[0]]
        },
        |obs: &[f32], z: &[f32]| vec![obs[0], z[0]],
    );
    let acts: Vec<Vec<f32>> = (0..9).map(|t| pi(&[t as f32])).collect();
    drop(pi);
    assert_eq!(calls, 3);
    assert_eq!(acts[3], vec![3.0, 0.0]);
    assert_eq!(acts[4], vec![4.0, 4.0]);
    assert_eq!(acts[8], vec![8.0, 8.0]);
}
