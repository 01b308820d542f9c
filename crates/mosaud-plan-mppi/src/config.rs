//! `[planner.mppi]`: the MPPI planner's constants. Every key is optional (the default is
//! written next to it below and in [`MppiConfig::default`]); an unknown key is rejected by
//! name.
//!
//! | key | default | TD-MPC2 | meaning |
//! |---|---|---|---|
//! | `skill_dim` | the SAC actor's (`sac.skill_dim`); 8 outside the registry | – | Z |
//! | `horizon` | 5 | 3 | skill steps planned (the CEM's horizon) |
//! | `iterations` | 6 | 6 | MPPI iterations per decision |
//! | `samples` | 512 | 512 − 24 | Gaussian candidates per iteration |
//! | `policy_trajectories` | 24 | 24 | π_hi rollouts appended to every iteration |
//! | `elites` | 64 | 64 | top K weighted; **0 = weight every candidate** (Williams' MPPI) |
//! | `temperature` | 0.5 | 0.5 | w ∝ exp(temperature · (V − max V)): an *inverse* temperature, 1/λ |
//! | `min_std`, `max_std` | 0.05, 2.0 | 0.05, 2 | clip of the std; the first iteration samples with `max_std` |
//! | `sample_clip` | 0.999 | 1 | samples and output clipped to ±sample_clip (tanh space) |
//! | `discount` | 0.99 | from the episode length, in [0.95, 0.995] | γ of V = Σ γ^t r_t + γ^H Q̄ |
//! | `terminal` | `mean_all` | mean of 2 random of 5 | Q̄: mean of all critics, or `min_two` |
//! | `reward` | `model` | learned reward | r̂ only, or `optimistic` (r̂ + coef·b) |
//! | `warm_start` | true | true | start from the previous mean shifted by one step |
//!
//! With `elites = 0` and `min_std = max_std` the sampling std never changes and every
//! candidate is weighted: the classic MPPI of Williams et al. (information-theoretic MPC),
//! with λ = 1/temperature.

pub use mosaud_core::imagination::{PlanReward, Terminal};
use mosaud_core::tanh_space::TANH_EPS;
use serde::{Deserialize, Serialize};

/// Z outside the registry when `skill_dim` is not set (the project's `sac.skill_dim`).
pub const DEFAULT_SKILL_DIM: usize = 8;

/// The `[planner.mppi]` table: every key concrete except `skill_dim` (see the module table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MppiConfig {
    /// Skill dim Z (tanh space); `None`: the SAC actor's in the registry,
    /// [`DEFAULT_SKILL_DIM`] otherwise ([`MppiConfig::effective_skill_dim`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skill_dim: Option<usize>,
    /// Planning horizon H in skill steps; the mean and std are `[H, Z]`.
    pub horizon: usize,
    /// MPPI iterations per decision.
    pub iterations: usize,
    /// Gaussian candidates per iteration.
    pub samples: usize,
    /// Policy trajectories P, rolled out once per decision and appended to every iteration
    /// (TD-MPC2 counts them inside its `num_samples`; here they come on top).
    pub policy_trajectories: usize,
    /// Elites K: the top K candidates by value are weighted; 0 weights all
    /// `samples + policy_trajectories` (Williams' MPPI).
    pub elites: usize,
    /// Inverse temperature of the weights, w ∝ exp(temperature · (V − max V)).
    pub temperature: f64,
    /// Lower clip of the std after each update.
    pub min_std: f64,
    /// Upper clip of the std after each update, and the std of the first iteration.
    pub max_std: f64,
    /// Gaussian samples and the output are clipped to ±sample_clip, at most 1 − 1e-5.
    pub sample_clip: f64,
    /// γ: V = Σ_t γ^t r_t + γ^H Q̄.
    pub discount: f64,
    /// Terminal value rule.
    pub terminal: Terminal,
    /// Planning reward.
    pub reward: PlanReward,
    /// Start from the previous decision's mean shifted by one step (last step 0); cleared
    /// by `Planner::reset`. The std always starts at `max_std`.
    pub warm_start: bool,
}

impl Default for MppiConfig {
    /// TD-MPC2's MPPI constants with the project's horizon 5 and γ = 0.99.
    fn default() -> Self {
        MppiConfig {
            skill_dim: None,
            horizon: 5,
            iterations: 6,
            samples: 512,
            policy_trajectories: 24,
            elites: 64,
            temperature: 0.5,
            min_std: 0.05,
            max_std: 2.0,
            sample_clip: 0.999,
            discount: 0.99,
            terminal: Terminal::MeanAll,
            reward: PlanReward::Model,
            warm_start: true,
        }
    }
}

impl MppiConfig {
    /// Z: `skill_dim`, or [`DEFAULT_SKILL_DIM`] when not set.
    pub fn effective_skill_dim(&self) -> usize {
        self.skill_dim.unwrap_or(DEFAULT_SKILL_DIM)
    }

    /// Candidates per iteration, `samples + policy_trajectories` (536 by default).
    pub fn candidates(&self) -> usize {
        self.samples + self.policy_trajectories
    }

    /// Candidates weighted per iteration: `elites`, or every candidate when it is 0.
    pub fn weighted(&self) -> usize {
        if self.elites == 0 { self.candidates() } else { self.elites }
    }

    /// Checks ranges; the error names the key (`planner.mppi.<key>`) and the allowed range.
    pub fn validate(&self) -> Result<(), InvalidMppiConfig> {
        fn bad(key: &str, value: impl std::fmt::Display, why: impl Into<String>) -> Result<(), InvalidMppiConfig> {
            Err(InvalidMppiConfig { key: format!("planner.mppi.{key}"), value: value.to_string(), why: why.into() })
        }
        for (key, v) in [
            ("skill_dim", self.effective_skill_dim()),
            ("horizon", self.horizon),
            ("iterations", self.iterations),
            ("samples", self.samples),
        ] {
            if v == 0 {
                return bad(key, v, "must be at least 1");
            }
        }
        if self.elites > self.candidates() {
            let why = format!(
                "must be at most samples + policy_trajectories = {} (0 weights every candidate)",
                self.candidates()
            );
            return bad("elites", self.elites, why);
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        for (key, v) in [("temperature", self.temperature), ("min_std", self.min_std)] {
            if !positive(v) {
                return bad(key, v, "must be a finite number > 0");
            }
        }
        if !(self.max_std.is_finite() && self.max_std >= self.min_std) {
            return bad("max_std", self.max_std, format!("must be a finite number ≥ min_std = {}", self.min_std));
        }
        if !(self.sample_clip > 0.0 && self.sample_clip <= 1.0 - TANH_EPS) {
            return bad("sample_clip", self.sample_clip, "must lie in (0, 1 − 1e-5] (tanh space)");
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return bad("discount", self.discount, "must lie in (0, 1]");
        }
        Ok(())
    }
}

/// A config value out of range; `key` is the full key (e.g. `planner.mppi.elites`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: {why}")]
pub struct InvalidMppiConfig {
    /// The full key, `planner.mppi.<key>`.
    pub key: String,
    /// The value as written.
    pub value: String,
    /// The allowed range.
    pub why: String,
}
