//! The CEM planner in skill space (`reference-algorithm.md` §9), behind
//! [`mosaud_core::Planner`], with the §10 quirks as [`CemConfig`] switches.
//!
//! Shapes: `H` = horizon, `P` = policy trajectories, `N` = samples + P candidates (samples
//! first), `K` = elites, `S` = state dim, `Z` = skill dim, `E` = critics. Every skill is in
//! tanh space. All model calls are batched over the N candidates: per iteration, `H` calls
//! of the reward and of `dynamics.predict` on `[N, S]`, one `policy.sample` and one
//! `value.q_values` on `[N, S]` at s_H.
//!
//! ## Randomness
//! Everything comes from torch's global generator (on the device of `s`), drawn in this
//! order within one plan call:
//! 1. the policy rollout: `policy.sample` on `[P, S]` at t = 0..H−1 (whatever the policy
//!    draws; SAC: `randn [P, Z]` each);
//! 2. each iteration: `randn [H, samples, Z]` (the Gaussian samples), then
//!    `policy.sample` on `[N, S]` (ã′ at s_H), then, with `terminal = "min_two"`,
//!    `randperm(E)` (its first two entries are the pair);
//! 3. the output: with `output = "elite_first_step"` `multinomial(w, 1)` (the elite), then
//!    `randn [Z]` (the output noise).
//!
//! The models' own calls (`dynamics.predict`, the reward, `q_values`) are deterministic by
//! their contracts. **Not reproduced:** the reference draws every actor sample of one
//! decision with the same JAX key and picks the output elite with the last sampling key
//! (§9.2 steps 1 and 4, §10 row 10). [`SkillPolicy::sample`](mosaud_core::SkillPolicy)
//! takes no noise argument and draws fresh noise from torch's generator, and torch has no
//! key to reuse, so here every draw is fresh (TD-MPC's behaviour).

use crate::config::{CemConfig, InvalidCemConfig, MomentumOn, Output};
use crate::trace::{CemIteration, CemTrace};
use mosaud_core::error::CheckpointError;
use mosaud_core::imagination::{ValueRule, WarmStart, imagined_return, policy_rollout};
use mosaud_core::sampling::{draw_elite_first_step, sample_candidates, weighted_elites, weighted_moments};
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::{Plan, Planner, PlanningModels};
use tch::{Kind, Tensor};

/// The CEM planner. State across decisions: the warm-start mean (only with
/// `warm_start = true`), cleared by [`Planner::reset`] and saved by [`Checkpointable`].
#[derive(Debug)]
pub struct Cem {
    config: CemConfig,
    /// The previous decision's final mean `[H, Z]` (on the CPU after a checkpoint load).
    warm: WarmStart,
}

impl Cem {
    /// A planner with `config`, checked by [`CemConfig::validate`].
    pub fn new(config: CemConfig) -> Result<Self, InvalidCemConfig> {
        config.validate()?;
        Ok(Self { warm: WarmStart::new(config.horizon, config.skill_dim), config })
    }

    pub fn config(&self) -> &CemConfig {
        &self.config
    }

    /// `[H, Z]` the mean the next decision will shift and start from, if any.
    pub fn warm_start_mean(&self) -> Option<&Tensor> {
        self.warm.mean()
    }

    /// [`Planner::plan`] with the per-iteration internals. `s`: `[S]`.
    pub fn plan_traced(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> (Plan, CemTrace) {
        assert_eq!(s.dim(), 1, "Cem::plan takes one state [S], got shape {:?}", s.size());
        let trace = tch::no_grad(|| self.run(s, models));
        let metrics = trace.metrics(self.config.samples);
        (Plan { skill: trace.skill.shallow_clone(), centre: trace.centre.shallow_clone(), metrics }, trace)
    }

    fn run(&mut self, s: &Tensor, m: &PlanningModels<'_>) -> CemTrace {
        let c = &self.config;
        let (h, z, k) = (c.horizon as i64, c.skill_dim as i64, c.elites as i64);
        let opts = (Kind::Float, s.device());
        let (clip, mom) = (c.sample_clip, c.momentum);

        // Policy trajectories, once per decision: [H, P, Z].
        let policy_skills = policy_rollout(s, m, (c.horizon, c.policy_trajectories, c.skill_dim), "planner.cem");
        let rule = ValueRule { discount: c.discount, reward: c.reward, terminal: c.terminal };

        // Initial distribution: mean 0 (or the previous mean shifted by one step), std σ⁰.
        let warm = self.warm.take_shifted(s.device()).filter(|_| c.warm_start);
        let warm_started = warm.is_some();
        let mut mean = warm.unwrap_or_else(|| Tensor::zeros([h, z], opts));
        let mut std = Tensor::full([h, z], c.init_std, opts);
        let init_mean = mean.shallow_clone();

        let mut iterations = Vec::with_capacity(c.iterations);
        for _ in 0..c.iterations {
            // Candidates: clipped Gaussian samples, then the policy trajectories.
            let candidates = sample_candidates(&mean, &std, c.samples, &policy_skills, clip);
            let values = imagined_return(s, &candidates, m, &rule, "planner.cem");

            // Elites and their softmax weights; their weighted mean and std.
            let (elite_values, elite_indices, elites, weights) =
                weighted_elites(&candidates, &values, k, c.temperature);
            let (new_mean, new_std) = weighted_moments(&weights, &elites);
            // Momentum on the mean, clip on the std.
            mean = match c.momentum_on {
                MomentumOn::Old => new_mean * mom + &mean * (1.0 - mom),
                MomentumOn::New => &mean * mom + new_mean * (1.0 - mom),
            };
            std = new_std.clamp(c.min_std, c.max_std);
            let (mean, std) = (mean.shallow_clone(), std.shallow_clone());
            iterations.push(CemIteration {
                candidates,
                values,
                elite_indices,
                elite_values,
                elites,
                weights,
                mean,
                std,
            });
        }

        // Output: the centre (one elite's first step, or mean[0]) plus N(0, (scale·std[0])²),
        // clipped. The noise is drawn even at scale 0, so torch's generator moves as at 1.
        let last = iterations.last().expect("validate() asks for iterations ≥ 1");
        let (chosen_elite, centre) = match c.output {
            Output::EliteFirstStep => {
                let (i, centre) = draw_elite_first_step(&last.weights, &last.elites);
                (Some(i), centre)
            }
            Output::MeanSample => (None, mean.get(0)),
        };
        let noise_std = std.get(0) * c.output_noise_scale;
        let skill = (&centre + noise_std * Tensor::randn([z], opts)).clamp(-clip, clip);

        if c.warm_start {
            self.warm.keep(&mean);
        }
        CemTrace { policy_skills, init_mean, warm_started, iterations, chosen_elite, centre, skill }
    }
}

impl Planner for Cem {
    fn plan(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> Plan {
        self.plan_traced(s, models).0
    }

    /// Drops the warm-start mean (episode start).
    fn reset(&mut self) {
        self.warm.clear();
    }
}

/// The warm-start mean ([`WarmStart`]'s `warm_start.valid` and `warm_start.mean`).
impl Checkpointable for Cem {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        self.warm.state_tensors()
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        self.warm.load_state(reader)
    }
}
