//! `[planner.cem]`: the CEM planner's constants (`reference-algorithm.md` §9.1) and the
//! reference's quirks (§10, §10.1) as switches, under three named profiles.
//!
//! A table names a `profile` (default `reference`) and may write any key explicitly; an
//! explicit key overrides the profile, an unknown key is rejected by name. In code,
//! [`CemConfig::profile`] gives a profile's values and struct-update syntax overrides them.
//!
//! | key | `reference` (code) | `paper` (§10.1) | `tdmpc` (TD-MPC / SkiMo) |
//! |---|---|---|---|
//! | `horizon`, `policy_trajectories`, `samples`, `iterations`, `elites` | 5, 25, 512, 6, 64 | same | same (§10 row 12) |
//! | `temperature`, `min_std`, `max_std`, `sample_clip` | 0.5, 0.05, 2.0, 0.999 | same | same (clip as SkiMo; TD-MPC clips at ±1) |
//! | `init_std` | 2.0 | **1.0** (Algorithm 2, line 1) | 2.0 |
//! | `momentum`, `momentum_on` | 0.1, `old` | same | 0.1, **`new`** |
//! | `discount` | 1.0 (none) | same | **0.99** |
//! | `terminal` | `mean_all` | same | **`min_two`** |
//! | `reward` | `model` (r̂ only) | same (r_ν) | **`optimistic`** (r̂ + coef·b) |
//! | `warm_start` | false | same | **true** |
//! | `output` | `elite_first_step` | **`mean_sample`** (Algorithm 2, line 8) | `elite_first_step` |
//! | `output_noise_scale` | 1.0 | same | same |
//!
//! `output_noise_scale` is this project's switch, in neither the reference nor the paper: it
//! scales the output noise's std (1 = as written there, 0 = the noise-free output, what
//! TD-MPC2 executes at evaluation).
//!
//! Not here: when the planner takes over (env step 20,000 in the reference, every skill
//! step in the paper) is the online loop's schedule; TD-MPC's horizon and min-std
//! schedules (§10 row 6) are not offered; the bonus coefficient of `optimistic` is the
//! [`mosaud_core::OptimisticReward`]'s own (8.0 in the reference).

pub use mosaud_core::imagination::{PlanReward, Terminal};
use mosaud_core::tanh_space::TANH_EPS;
use serde::{Deserialize, Serialize};

/// A named set of values for every key (the table above).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// The reference code, quirks included (§9).
    Reference,
    /// `reference` with the paper's σ⁰ = 1 and sampled output (§10.1).
    Paper,
    /// TD-MPC-style CEM: momentum kept on the old mean, discounting, min of two critics,
    /// warm start, optimistic reward.
    Tdmpc,
}

/// Which mean keeps the weight `1 − momentum` in the mean update (§10 row 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MomentumOn {
    /// `mean ← momentum·new + (1 − momentum)·old`: the sampling mean stays on the old mean
    /// (reference, paper). From 0 it covers 1 − 0.9ⁿ of the way to agreeing elites in n
    /// iterations.
    Old,
    /// `mean ← momentum·old + (1 − momentum)·new` (TD-MPC, SkiMo).
    New,
}

/// How the executed skill comes out of the last iteration (§9.2 step 4, §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Output {
    /// One elite of the last iteration drawn with probability w, its first step, plus
    /// N(0, `std[0]`²) noise, clipped (reference, TD-MPC).
    EliteFirstStep,
    /// `mean[0]` + N(0, `std[0]`²) of the last iteration's updated distribution, clipped (paper).
    MeanSample,
}

/// The planner's resolved configuration: every key concrete. Deserialises from the TOML
/// table through [`CemSection`](crate::CemSection) (profile first, then explicit keys); serialises with every
/// key explicit, so reading it back gives the same config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "crate::section::CemSection", into = "crate::section::CemSection")]
pub struct CemConfig {
    /// The profile the values started from (explicit keys may have changed any of them).
    pub profile: Profile,
    /// Skill dim Z (tanh space); the shape of the mean and std is `[horizon, skill_dim]`.
    pub skill_dim: usize,
    /// Planning horizon H in skill steps.
    pub horizon: usize,
    /// Policy trajectories P, rolled out once per decision and appended to every iteration.
    pub policy_trajectories: usize,
    /// Gaussian samples per iteration.
    pub samples: usize,
    /// CEM iterations.
    pub iterations: usize,
    /// Elites K kept per iteration (top K by value among samples + P).
    pub elites: usize,
    /// Softmax temperature of the elite weights, w ∝ exp(temperature · (V − max V)).
    pub temperature: f64,
    /// Initial std of every `[H, Z]` entry (the initial mean is 0).
    pub init_std: f64,
    /// Lower clip of the std after each update.
    pub min_std: f64,
    /// Upper clip of the std after each update.
    pub max_std: f64,
    /// Gaussian samples and the output are clipped to ±sample_clip, at most 1 − 1e-5 so the
    /// output stays in tanh space (TD-MPC's ±1 is therefore 1 − 1e-5 here).
    pub sample_clip: f64,
    /// Weight of the mean update (see [`MomentumOn`]).
    pub momentum: f64,
    /// Which mean keeps `1 − momentum`.
    pub momentum_on: MomentumOn,
    /// γ: V = Σ_t γ^t r_t + γ^H Q̄; 1.0 = no discount (reference).
    pub discount: f64,
    /// Terminal value rule.
    pub terminal: Terminal,
    /// Planning reward.
    pub reward: PlanReward,
    /// Start from the previous decision's mean shifted by one step (last step 0), std from
    /// `init_std`; cleared by `Planner::reset`.
    pub warm_start: bool,
    /// Output rule.
    pub output: Output,
    /// The output noise is N(0, (`output_noise_scale` · `std[0]`)²): 1 as in the reference
    /// and the paper, 0 executes the centre itself (a deviation from both).
    pub output_noise_scale: f64,
}

impl CemConfig {
    /// The values of `profile` (the module's table).
    pub fn profile(profile: Profile) -> Self {
        let reference = CemConfig {
            profile: Profile::Reference,
            skill_dim: 8,
            horizon: 5,
            policy_trajectories: 25,
            samples: 512,
            iterations: 6,
            elites: 64,
            temperature: 0.5,
            init_std: 2.0,
            min_std: 0.05,
            max_std: 2.0,
            sample_clip: 0.999,
            momentum: 0.1,
            momentum_on: MomentumOn::Old,
            discount: 1.0,
            terminal: Terminal::MeanAll,
            reward: PlanReward::Model,
            warm_start: false,
            output: Output::EliteFirstStep,
            output_noise_scale: 1.0,
        };
        match profile {
            Profile::Reference => reference,
            Profile::Paper => CemConfig { profile, init_std: 1.0, output: Output::MeanSample, ..reference },
            Profile::Tdmpc => CemConfig {
                profile,
                momentum_on: MomentumOn::New,
                discount: 0.99,
                terminal: Terminal::MinTwo,
                reward: PlanReward::Optimistic,
                warm_start: true,
                ..reference
            },
        }
    }

    /// Candidates per iteration, `samples + policy_trajectories` (537 in the reference).
    pub fn candidates(&self) -> usize {
        self.samples + self.policy_trajectories
    }

    /// Checks ranges; the error names the key (`planner.cem.<key>`) and the allowed range.
    pub fn validate(&self) -> Result<(), InvalidCemConfig> {
        fn bad(key: &str, value: impl std::fmt::Display, why: impl Into<String>) -> Result<(), InvalidCemConfig> {
            Err(InvalidCemConfig { key: format!("planner.cem.{key}"), value: value.to_string(), why: why.into() })
        }
        for (key, v) in [
            ("skill_dim", self.skill_dim),
            ("horizon", self.horizon),
            ("samples", self.samples),
            ("iterations", self.iterations),
            ("elites", self.elites),
        ] {
            if v == 0 {
                return bad(key, v, "must be at least 1");
            }
        }
        if self.elites > self.candidates() {
            let why = format!("must be at most samples + policy_trajectories = {}", self.candidates());
            return bad("elites", self.elites, why);
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        for (key, v) in [("temperature", self.temperature), ("init_std", self.init_std), ("min_std", self.min_std)] {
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
        if !(0.0..=1.0).contains(&self.momentum) {
            return bad("momentum", self.momentum, "must lie in [0, 1]");
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return bad("discount", self.discount, "must lie in (0, 1]");
        }
        if !(self.output_noise_scale.is_finite() && self.output_noise_scale >= 0.0) {
            return bad("output_noise_scale", self.output_noise_scale, "must be a finite number ≥ 0");
        }
        Ok(())
    }
}

impl Default for CemConfig {
    /// The `reference` profile.
    fn default() -> Self {
        Self::profile(Profile::Reference)
    }
}

/// A config value out of range; `key` is the full key (e.g. `planner.cem.elites`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: {why}")]
pub struct InvalidCemConfig {
    pub key: String,
    pub value: String,
    pub why: String,
}
