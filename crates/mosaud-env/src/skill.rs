//! Skill execution: a low-level policy run for up to H env steps with one fixed skill,
//! folded into a high-level [`SkillTransition`] (`reference-algorithm.md` §7.2, §11).
//!
//! Works over any [`Env`]. If the episode ends inside the skill the execution stops at that
//! step: the transition's reward sums only the steps actually run, so a reward is never
//! counted twice (the reference's `MetaPolicyActionWrapper` keeps a sliding reward window and,
//! when an eval episode ends at inner step k < H−1, re-counts H−1−k rewards of the previous
//! skill; this module has no window).

use mosaud_base::{Env, EnvError, SkillTransition, Step};

/// The result of one skill execution.
#[derive(Debug, Clone)]
pub struct SkillOutcome<I> {
    /// (s0, skill, Σ_k γ^k r_k, mask, done, s_H or the last observation).
    pub transition: SkillTransition,
    /// Every low-level step run, in order (1..=H of them).
    pub steps: Vec<Step<I>>,
    /// The low-level actions applied, one per step.
    pub actions: Vec<Vec<f32>>,
}

impl<I> SkillOutcome<I> {
    /// The episode terminated inside the skill (no bootstrap: mask 0).
    pub fn terminated(&self) -> bool {
        self.steps.last().is_some_and(|s| s.terminated)
    }
    /// The episode hit its time limit inside the skill (bootstrap: mask 1).
    pub fn truncated(&self) -> bool {
        self.steps.last().is_some_and(|s| s.truncated)
    }
    /// Undiscounted sum of the rewards of the steps run (the eval protocol's skill reward).
    pub fn undiscounted_reward(&self) -> f64 {
        self.steps.iter().map(|s| f64::from(s.reward)).sum()
    }
}

/// Runs `policy(observation, skill)` for up to `horizon` steps of `env`, re-conditioned on
/// the newest observation each step, with `skill` fixed.
///
/// `observation` must be the env's current agent observation (from `reset` or the previous
/// step). The reward is `Σ_{k<n} γ^k r_k` over the `n ≤ horizon` steps run, accumulated in
/// f64; use `gamma = 0.99` for training (the reference) and `1.0` for the eval protocol.
/// `mask` is 0 only if the episode terminated inside the skill; truncation keeps mask 1.
pub fn execute_skill<E, P>(
    env: &mut E,
    observation: &[f32],
    skill: &[f32],
    horizon: usize,
    gamma: f64,
    mut policy: P,
) -> Result<SkillOutcome<E::Info>, EnvError>
where
    E: Env,
    P: FnMut(&[f32], &[f32]) -> Vec<f32>,
{
    if horizon == 0 {
        return Err(EnvError::Config("skill horizon must be at least 1 env step".into()));
    }
    if observation.len() != env.observation_dim() {
        return Err(EnvError::Config(format!(
            "skill start observation has {} entries, expected {}",
            observation.len(),
            env.observation_dim()
        )));
    }
    let mut steps: Vec<Step<E::Info>> = Vec::with_capacity(horizon);
    let mut actions = Vec::with_capacity(horizon);
    let mut reward = 0.0f64;
    let mut discount = 1.0f64;
    for _ in 0..horizon {
        let current = steps.last().map_or(observation, |s| s.observation.as_slice());
        let action = policy(current, skill);
        let step = env.step(&action)?;
        actions.push(action);
        reward += discount * f64::from(step.reward);
        discount *= gamma;
        let done = step.done();
        steps.push(step);
        if done {
            break;
        }
    }
    let last = steps.last().expect("horizon >= 1 ran at least one step");
    let transition = SkillTransition {
        observation: observation.to_vec(),
        skill: skill.to_vec(),
        reward: reward as f32,
        mask: if last.terminated { 0.0 } else { 1.0 },
        done: last.done(),
        next_observation: last.observation.clone(),
    };
    Ok(SkillOutcome { transition, steps, actions })
}

/// A per-step policy from a high-level skill policy and a skill decoder: every `horizon`
/// steps `high(obs)` picks a new skill, and each step `decoder(obs, skill)` gives the action.
/// Use it with [`crate::evaluate`]; state (the current skill) lives in the returned closure,
/// so make one per episode.
pub fn skill_policy<Hi, Dec>(horizon: usize, mut high: Hi, mut decoder: Dec) -> impl FnMut(&[f32]) -> Vec<f32>
where
    Hi: FnMut(&[f32]) -> Vec<f32>,
    Dec: FnMut(&[f32], &[f32]) -> Vec<f32>,
{
    let horizon = horizon.max(1);
    let mut skill: Vec<f32> = Vec::new();
    let mut t = 0usize;
    move |obs: &[f32]| {
        if t.is_multiple_of(horizon) {
            skill = high(obs);
        }
        t += 1;
        decoder(obs, &skill)
    }
}
