//! The MPPI planner in skill space, as TD-MPC2 plans, behind [`mosaud_core::Planner`].
//!
//! Shapes: `H` = horizon, `P` = policy trajectories, `N` = samples + P candidates (samples
//! first), `K` = weighted candidates (`elites`, or N with `elites = 0`), `S` = state dim,
//! `Z` = skill dim, `E` = critics. Every skill is in tanh space. All model calls are batched
//! over the N candidates: per iteration, `H` calls of the reward and of `dynamics.predict`
//! on `[N, S]`, one `policy.sample` and one `value.q_values` on `[N, S]` at s_H.
//!
//! ## Randomness
//! Everything comes from torch's global generator (on the device of `s`), drawn in this
//! order within one plan call:
//! 1. the policy rollout: `policy.sample` on `[P, S]` at t = 0..H−1;
//! 2. each iteration: `randn [H, samples, Z]`, then `policy.sample` on `[N, S]` (ã′ at
//!    s_H), then, with `terminal = "min_two"`, `randperm(E)` (its first two entries);
//! 3. the output: `multinomial(w, 1)` (the elite), then `randn [Z]` (the output noise).

use crate::config::{InvalidMppiConfig, MppiConfig};
use crate::trace::{MppiIteration, MppiTrace};
use mosaud_core::error::CheckpointError;
use mosaud_core::imagination::{ValueRule, WarmStart, imagined_return, policy_rollout};
use mosaud_core::sampling::{draw_elite_first_step, sample_candidates, weighted_elites, weighted_moments};
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::{Plan, Planner, PlanningModels};
use tch::{Kind, Tensor};

/// The MPPI planner. State across decisions: the warm-start mean (only with
/// `warm_start = true`), cleared by [`Planner::reset`] and saved by [`Checkpointable`].
#[derive(Debug)]
pub struct Mppi {
    config: MppiConfig,
    /// Z, resolved from `config.skill_dim`.
    skill_dim: usize,
    /// The previous decision's final mean `[H, Z]` (on the CPU after a checkpoint load).
    warm: WarmStart,
}

impl Mppi {
    /// A planner with `config`, checked by [`MppiConfig::validate`].
    pub fn new(config: MppiConfig) -> Result<Self, InvalidMppiConfig> {
        config.validate()?;
        let skill_dim = config.effective_skill_dim();
        Ok(Self { skill_dim, warm: WarmStart::new(config.horizon, skill_dim), config })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &MppiConfig {
        &self.config
    }

    /// Z, the skill dim it plans in.
    pub fn skill_dim(&self) -> usize {
        self.skill_dim
    }

    /// `[H, Z]` the mean the next decision will shift and start from, if any.
    pub fn warm_start_mean(&self) -> Option<&Tensor> {
        self.warm.mean()
    }

    /// [`Planner::plan`] with the per-iteration internals. `s`: `[S]`.
    pub fn plan_traced(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> (Plan, MppiTrace) {
        assert_eq!(s.dim(), 1, "Mppi::plan takes one state [S], got shape {:?}", s.size());
        let trace = tch::no_grad(|| self.run(s, models));
        let metrics = trace.metrics(self.config.samples);
        (Plan { skill: trace.skill.shallow_clone(), centre: trace.centre.shallow_clone(), metrics }, trace)
    }

    fn run(&mut self, s: &Tensor, m: &PlanningModels<'_>) -> MppiTrace {
        let c = &self.config;
        let (h, z, k) = (c.horizon as i64, self.skill_dim as i64, c.weighted() as i64);
        let opts = (Kind::Float, s.device());
        let clip = c.sample_clip;

        // Policy trajectories, once per decision: [H, P, Z].
        let shape = (c.horizon, c.policy_trajectories, self.skill_dim);
        let policy_skills = policy_rollout(s, m, shape, "planner.mppi");
        let rule = ValueRule { discount: c.discount, reward: c.reward, terminal: c.terminal };

        // First distribution: mean 0 (or the previous mean shifted by one step), std max_std.
        let warm = self.warm.take_shifted(s.device()).filter(|_| c.warm_start);
        let warm_started = warm.is_some();
        let mut mean = warm.unwrap_or_else(|| Tensor::zeros([h, z], opts));
        let mut std = Tensor::full([h, z], c.max_std, opts);
        let init_mean = mean.shallow_clone();

        let mut iterations = Vec::with_capacity(c.iterations);
        for _ in 0..c.iterations {
            // Candidates: clipped Gaussian samples, then the policy trajectories.
            let candidates = sample_candidates(&mean, &std, c.samples, &policy_skills, clip);
            let values = imagined_return(s, &candidates, m, &rule, "planner.mppi");

            // The K best (all N when elites = 0) and their exponential weights.
            let (elite_values, elite_indices, elites, weights) =
                weighted_elites(&candidates, &values, k, c.temperature);

            // The weighted mean and std replace the old ones outright (no momentum).
            let (new_mean, new_std) = weighted_moments(&weights, &elites);
            (mean, std) = (new_mean, new_std.clamp(c.min_std, c.max_std));
            iterations.push(MppiIteration {
                candidates,
                values,
                elite_indices,
                elite_values,
                elites,
                weights,
                mean: mean.shallow_clone(),
                std: std.shallow_clone(),
            });
        }

        // Output: one elite drawn by weight, its first step, plus N(0, std[0]²), clipped.
        let last = iterations.last().expect("validate() asks for iterations ≥ 1");
        let (chosen_elite, centre) = draw_elite_first_step(&last.weights, &last.elites);
        let skill = (&centre + std.get(0) * Tensor::randn([z], opts)).clamp(-clip, clip);

        if c.warm_start {
            self.warm.keep(&mean);
        }
        MppiTrace { policy_skills, init_mean, warm_started, iterations, chosen_elite, centre, skill }
    }
}

impl Planner for Mppi {
    fn plan(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> Plan {
        self.plan_traced(s, models).0
    }

    /// Drops the warm-start mean (episode start).
    fn reset(&mut self) {
        self.warm.clear();
    }
}

/// The warm-start mean ([`WarmStart`]'s `warm_start.valid` and `warm_start.mean`).
impl Checkpointable for Mppi {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        self.warm.state_tensors()
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        self.warm.load_state(reader)
    }
}
