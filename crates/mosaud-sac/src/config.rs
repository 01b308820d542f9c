//! `[sac]`: the high-level SAC's networks and update rules (`reference-algorithm.md` §4, §5.1,
//! §5.2, §6). Every default is the reference's kitchen value.

use mosaud_core::config::ResumeRules;
use mosaud_nn::{AdamConfig, Precision};
use serde::{Deserialize, Serialize};

/// The SAC agent over skills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacConfig {
    /// Agent observation dim S.
    #[serde(default = "d_obs_dim")]
    pub obs_dim: usize,
    /// Skill dim Z (the actor's action, tanh space).
    #[serde(default = "d_skill_dim")]
    pub skill_dim: usize,
    /// Actor trunk widths (ReLU, no LayerNorm).
    #[serde(default = "d_hidden")]
    pub actor_hidden: Vec<i64>,
    /// Critic widths (each Dense → LayerNorm → ReLU).
    #[serde(default = "d_hidden")]
    pub critic_hidden: Vec<i64>,
    /// LayerNorm in the critics (the reference: yes).
    #[serde(default = "d_true")]
    pub critic_layer_norm: bool,
    /// LayerNorm epsilon (Flax's 1e-6, not torch's 1e-5).
    #[serde(default = "d_ln_eps")]
    pub layer_norm_eps: f64,
    /// Critics in the ensemble.
    #[serde(default = "d_num_qs")]
    pub num_qs: usize,
    /// Target critics drawn (without replacement) for the min in the backup.
    #[serde(default = "d_num_min_qs")]
    pub num_min_qs: usize,
    /// Discount per skill step.
    #[serde(default = "d_gamma")]
    pub gamma: f64,
    /// Polyak rate of the target critics, after every critic step.
    #[serde(default = "d_tau")]
    pub tau: f64,
    /// Initial α (the reference's kitchen command sets 1.0).
    #[serde(default = "d_init_temperature")]
    pub init_temperature: f64,
    /// Target entropy; `None` means −skill_dim / 2 (the reference).
    #[serde(default)]
    pub target_entropy: Option<f64>,
    /// Subtract α·log π in the critic backup (the reference: no).
    #[serde(default)]
    pub backup_entropy: bool,
    /// Actor log-std clip.
    #[serde(default = "d_log_std_min")]
    pub log_std_min: f64,
    #[serde(default = "d_log_std_max")]
    pub log_std_max: f64,
    /// Optimisers (one each for actor, critic ensemble, temperature).
    #[serde(default = "d_adam")]
    pub actor_adam: AdamConfig,
    #[serde(default = "d_adam")]
    pub critic_adam: AdamConfig,
    #[serde(default = "d_adam")]
    pub temperature_adam: AdamConfig,
    /// Matmuls of the actor and critics in `"fp32"` (the reference) or `"bf16"` (AMX units;
    /// fp32 master weights, optimiser state and checkpoints; falls back to fp32 on a CPU
    /// without AMX). Unset: the run's `precision` (mosaud-config fills it in), fp32 when the
    /// agent is built alone; an unset key is left out of saved configs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<Precision>,
}

fn d_obs_dim() -> usize {
    mosaud_core::kitchen_dims::AGENT_OBS_DIM
}
fn d_skill_dim() -> usize {
    8
}
fn d_hidden() -> Vec<i64> {
    vec![256, 256, 256]
}
fn d_true() -> bool {
    true
}
fn d_ln_eps() -> f64 {
    1e-6
}
fn d_num_qs() -> usize {
    10
}
fn d_num_min_qs() -> usize {
    2
}
fn d_gamma() -> f64 {
    0.99
}
fn d_tau() -> f64 {
    0.005
}
fn d_init_temperature() -> f64 {
    1.0
}
fn d_log_std_min() -> f64 {
    -20.0
}
fn d_log_std_max() -> f64 {
    2.0
}
fn d_adam() -> AdamConfig {
    AdamConfig { lr: 3e-4, ..AdamConfig::default() }
}

impl Default for SacConfig {
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

impl SacConfig {
    /// The `precision` key, fp32 when unset.
    pub fn precision(&self) -> Precision {
        self.precision.unwrap_or_default()
    }
}

/// `precision` only changes rounding (the checkpoint holds fp32 weights and Adam moments in
/// either precision), like a thread count: a run may resume in the other one.
impl ResumeRules for SacConfig {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str] = &["precision"];
}

/// A config value out of range; names the key.
#[derive(Debug, thiserror::Error)]
#[error("`sac.{key}` = {value}: {why}")]
pub struct InvalidSacConfig {
    pub key: &'static str,
    pub value: String,
    pub why: &'static str,
}

impl SacConfig {
    /// The target entropy in use: the configured one, or −Z/2.
    pub fn target_entropy(&self) -> f64 {
        self.target_entropy.unwrap_or(-(self.skill_dim as f64) / 2.0)
    }

    /// Checks ranges; the error names the key and the rule.
    pub fn validate(&self) -> Result<(), InvalidSacConfig> {
        let bad =
            |key, value: &dyn std::fmt::Display, why| Err(InvalidSacConfig { key, value: value.to_string(), why });
        if self.obs_dim == 0 || self.skill_dim == 0 {
            return bad("obs_dim / skill_dim", &format!("{} / {}", self.obs_dim, self.skill_dim), "must be at least 1");
        }
        if self.num_qs == 0 {
            return bad("num_qs", &self.num_qs, "must be at least 1");
        }
        if self.num_min_qs == 0 || self.num_min_qs > self.num_qs {
            return bad("num_min_qs", &self.num_min_qs, "must be in 1..=num_qs");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", &self.gamma, "must be in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad("tau", &self.tau, "must be in [0, 1]");
        }
        if !(self.init_temperature > 0.0 && self.init_temperature.is_finite()) {
            return bad("init_temperature", &self.init_temperature, "must be a positive number");
        }
        if self.log_std_min >= self.log_std_max {
            return bad("log_std_min", &self.log_std_min, "must be below log_std_max");
        }
        if self.layer_norm_eps <= 0.0 {
            return bad("layer_norm_eps", &self.layer_norm_eps, "must be positive");
        }
        for (key, h) in [("actor_hidden", &self.actor_hidden), ("critic_hidden", &self.critic_hidden)] {
            if h.is_empty() || h.iter().any(|&w| w <= 0) {
                return bad(key, &format!("{h:?}"), "must list at least one positive width");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference_and_bad_values_are_named() {
        let c = SacConfig::default();
        assert_eq!((c.num_qs, c.num_min_qs, c.gamma, c.tau, c.init_temperature), (10, 2, 0.99, 0.005, 1.0));
        assert_eq!(c.target_entropy(), -4.0);
        assert!(!c.backup_entropy && c.critic_layer_norm);
        c.validate().unwrap();
        let e = SacConfig { num_min_qs: 11, ..c.clone() }.validate().unwrap_err().to_string();
        assert!(e.contains("sac.num_min_qs"), "{e}");
        let e = toml::from_str::<SacConfig>("num_q = 3").unwrap_err().to_string();
        assert!(e.contains("num_q"), "{e}");
    }

    #[test]
    fn precision_defaults_to_fp32_saves_as_before_and_may_change_on_resume() {
        use mosaud_core::config::forbidden_changes;
        let fp32 = SacConfig::default();
        assert_eq!((fp32.precision, fp32.precision()), (None, Precision::Fp32));
        assert!(!toml::to_string(&fp32).unwrap().contains("precision"));
        let bf16: SacConfig = toml::from_str("precision = \"bf16\"").unwrap();
        assert_eq!(bf16.precision(), Precision::Bf16);
        assert_eq!(toml::from_str::<SacConfig>(&toml::to_string(&bf16).unwrap()).unwrap(), bf16);
        let e = toml::from_str::<SacConfig>("precision = \"fp16\"").unwrap_err().to_string();
        assert!(e.contains("precision") && e.contains("bf16"), "{e}");
        assert!(forbidden_changes(&fp32, &bf16).is_empty());
        let other = SacConfig { gamma: 0.9, ..bf16 };
        assert_eq!(forbidden_changes(&fp32, &other), ["gamma"]);
    }
}
