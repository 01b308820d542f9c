//! The `[planner.cem]` table as written: a `profile` plus any keys that override it, resolved
//! into a [`CemConfig`]. Every key is optional; an unknown key is rejected by name.

use crate::config::{CemConfig, MomentumOn, Output, PlanReward, Profile, Terminal};
use serde::{Deserialize, Serialize};

/// The `[planner.cem]` table as written: a profile and any keys that override it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CemSection {
    /// Default `reference`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<Profile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skill_dim: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_trajectories: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elites: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_std: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_std: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_std: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_clip: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub momentum: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub momentum_on: Option<MomentumOn>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discount: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminal: Option<Terminal>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward: Option<PlanReward>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<Output>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_noise_scale: Option<f64>,
}

impl CemSection {
    /// The profile's values with every explicit key written over them.
    pub fn resolve(&self) -> CemConfig {
        let p = CemConfig::profile(self.profile.unwrap_or(Profile::Reference));
        CemConfig {
            profile: p.profile,
            skill_dim: self.skill_dim.unwrap_or(p.skill_dim),
            horizon: self.horizon.unwrap_or(p.horizon),
            policy_trajectories: self.policy_trajectories.unwrap_or(p.policy_trajectories),
            samples: self.samples.unwrap_or(p.samples),
            iterations: self.iterations.unwrap_or(p.iterations),
            elites: self.elites.unwrap_or(p.elites),
            temperature: self.temperature.unwrap_or(p.temperature),
            init_std: self.init_std.unwrap_or(p.init_std),
            min_std: self.min_std.unwrap_or(p.min_std),
            max_std: self.max_std.unwrap_or(p.max_std),
            sample_clip: self.sample_clip.unwrap_or(p.sample_clip),
            momentum: self.momentum.unwrap_or(p.momentum),
            momentum_on: self.momentum_on.unwrap_or(p.momentum_on),
            discount: self.discount.unwrap_or(p.discount),
            terminal: self.terminal.unwrap_or(p.terminal),
            reward: self.reward.unwrap_or(p.reward),
            warm_start: self.warm_start.unwrap_or(p.warm_start),
            output: self.output.unwrap_or(p.output),
            output_noise_scale: self.output_noise_scale.unwrap_or(p.output_noise_scale),
        }
    }
}

impl From<CemSection> for CemConfig {
    fn from(section: CemSection) -> Self {
        section.resolve()
    }
}

impl From<CemConfig> for CemSection {
    fn from(c: CemConfig) -> Self {
        CemSection {
            profile: Some(c.profile),
            skill_dim: Some(c.skill_dim),
            horizon: Some(c.horizon),
            policy_trajectories: Some(c.policy_trajectories),
            samples: Some(c.samples),
            iterations: Some(c.iterations),
            elites: Some(c.elites),
            temperature: Some(c.temperature),
            init_std: Some(c.init_std),
            min_std: Some(c.min_std),
            max_std: Some(c.max_std),
            sample_clip: Some(c.sample_clip),
            momentum: Some(c.momentum),
            momentum_on: Some(c.momentum_on),
            discount: Some(c.discount),
            terminal: Some(c.terminal),
            reward: Some(c.reward),
            warm_start: Some(c.warm_start),
            output: Some(c.output),
            output_noise_scale: Some(c.output_noise_scale),
        }
    }
}
