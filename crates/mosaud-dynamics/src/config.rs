//! `[dynamics]`: the skill dynamics model D, its optimiser, when it learns, and its offline
//! pretraining (`reference-algorithm.md` §4 row "Dynamics D", §5.4, §6 rows Dynamics, §7.2
//! step 9, §10.1 first row). Every default is the reference's kitchen value; `offline` is the
//! paper's addition, on by default, and `[dynamics.pretrain]` only matters when it is on.

use mosaud_core::config::ResumeRules;
use mosaud_nn::AdamConfig;
use mosaud_nn::precision::Precision;
use serde::{Deserialize, Serialize};

/// The network, its optimiser and the two training switches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsConfig {
    /// Agent observation dim S (the kitchen's 30: qpos without the goal block).
    #[serde(default = "d_obs_dim")]
    pub obs_dim: usize,
    /// Skill dim Z; skills enter in tanh space.
    #[serde(default = "d_skill_dim")]
    pub skill_dim: usize,
    /// Hidden widths; each hidden Dense is followed by ReLU and dropout.
    #[serde(default = "d_hidden")]
    pub hidden: Vec<i64>,
    /// Dropout probability after every hidden ReLU, in training only (predictions run in eval
    /// mode).
    #[serde(default = "d_dropout")]
    pub dropout: f64,
    /// The optimiser: the reference's AdamW with weight decay 0, i.e. Adam (lr 3e-4, β 0.9 /
    /// 0.999, ε 1e-8).
    #[serde(default = "d_adam")]
    pub adam: AdamConfig,
    /// Pretrain D offline on the labelled chunks (s₀, ã, s_H) before the online phase. The
    /// paper trains D "at the same time" as the skill VAE; the reference code does not
    /// pretrain it at all. Here it runs after the VAE, on the VAE's labels
    /// (`mosaud dynamics pretrain`), with `[dynamics.pretrain]`.
    #[serde(default = "d_true")]
    pub offline: bool,
    /// Update D online, as the reference does: from env step 5,000 (`online.start_training`),
    /// one step per skill step on the 5,120-row combined batch of the last SAC round (2,560
    /// offline labelled chunks + 2,560 online transitions), target s_{t+H}. The schedule is
    /// the online loop's; this switch only says whether it runs.
    #[serde(default = "d_true")]
    pub online: bool,
    /// Offline pretraining (used when `offline` is on).
    #[serde(default)]
    pub pretrain: OfflinePretrainConfig,
    /// Matmuls of D in `"fp32"` (the reference) or `"bf16"` (AMX; fp32 masters, Adam state
    /// and checkpoints, so an fp32 offline checkpoint serves a bf16 run and back; fp32 on a
    /// CPU without AMX). Unset: the run's `precision`, fp32 when D is built alone. Left out
    /// of saved configs when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<Precision>,
}

impl DynamicsConfig {
    /// The `precision` key, fp32 when unset.
    pub fn precision(&self) -> Precision {
        self.precision.unwrap_or_default()
    }
}

/// `precision` changes only the rounding (fp32 weights and Adam state either way), so it may
/// differ between D's offline checkpoint or a run's checkpoint and the config that continues.
impl ResumeRules for DynamicsConfig {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str] = &["precision"];
}

/// `[dynamics.pretrain]`: supervised regression on labelled chunks with a held-out set of
/// whole episodes and early stopping. None of it is in the reference (which has no offline
/// phase for D) or in the paper (which gives no numbers); these are this project's choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OfflinePretrainConfig {
    /// Upper bound on Adam steps.
    #[serde(default = "d_max_steps")]
    pub max_steps: usize,
    /// Chunks per step (drawn without replacement within a step).
    #[serde(default = "d_batch_size")]
    pub batch_size: usize,
    /// Fraction of the *episodes* held out for validation (at least one episode is).
    #[serde(default = "d_val_fraction")]
    pub val_fraction: f64,
    /// Steps between validation measurements (one is also taken before the first step).
    #[serde(default = "d_eval_every")]
    pub eval_every: usize,
    /// Stop after this many validation measurements in a row without a new best.
    #[serde(default = "d_patience")]
    pub patience: usize,
    /// Seed of the episode split and the minibatch stream (not of torch's dropout).
    #[serde(default = "d_seed")]
    pub seed: u64,
}

fn d_obs_dim() -> usize {
    mosaud_core::kitchen_dims::AGENT_OBS_DIM
}
fn d_skill_dim() -> usize {
    8
}
fn d_hidden() -> Vec<i64> {
    vec![256, 256]
}
fn d_dropout() -> f64 {
    0.1
}
fn d_adam() -> AdamConfig {
    AdamConfig { lr: 3e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 }
}
fn d_true() -> bool {
    true
}
fn d_max_steps() -> usize {
    20_000
}
fn d_batch_size() -> usize {
    256
}
fn d_val_fraction() -> f64 {
    0.1
}
fn d_eval_every() -> usize {
    500
}
fn d_patience() -> usize {
    5
}
fn d_seed() -> u64 {
    1
}

impl Default for DynamicsConfig {
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

impl Default for OfflinePretrainConfig {
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

/// A config value out of range; `key` is the full key (e.g. `dynamics.dropout`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: {why}")]
pub struct InvalidDynamicsConfig {
    pub key: String,
    pub value: String,
    pub why: &'static str,
}

fn bad(key: &str, value: impl std::fmt::Display, why: &'static str) -> Result<(), InvalidDynamicsConfig> {
    Err(InvalidDynamicsConfig { key: format!("dynamics.{key}"), value: value.to_string(), why })
}

impl DynamicsConfig {
    /// Checks ranges (the pretraining section included); the error names the key and the rule.
    pub fn validate(&self) -> Result<(), InvalidDynamicsConfig> {
        for (key, v) in [("obs_dim", self.obs_dim), ("skill_dim", self.skill_dim)] {
            if v == 0 {
                return bad(key, v, "must be at least 1");
            }
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&w| w <= 0) {
            return bad("hidden", format!("{:?}", self.hidden), "must list at least one positive width");
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad("dropout", self.dropout, "must lie in [0, 1)");
        }
        let a = &self.adam;
        if !(a.lr.is_finite() && a.lr > 0.0) {
            return bad("adam.lr", a.lr, "must be a positive number");
        }
        for (k, b) in [("beta1", a.beta1), ("beta2", a.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return bad(&format!("adam.{k}"), b, "must lie in [0, 1)");
            }
        }
        if !(a.eps.is_finite() && a.eps > 0.0) {
            return bad("adam.eps", a.eps, "must be a positive number");
        }
        if !(a.weight_decay.is_finite() && a.weight_decay >= 0.0) {
            return bad("adam.weight_decay", a.weight_decay, "must be a finite number ≥ 0");
        }
        self.pretrain.validate()
    }
}

impl OfflinePretrainConfig {
    /// Checks ranges; keys are named `dynamics.pretrain.*`.
    pub fn validate(&self) -> Result<(), InvalidDynamicsConfig> {
        for (key, v) in [
            ("pretrain.max_steps", self.max_steps),
            ("pretrain.batch_size", self.batch_size),
            ("pretrain.eval_every", self.eval_every),
            ("pretrain.patience", self.patience),
        ] {
            if v == 0 {
                return bad(key, v, "must be at least 1");
            }
        }
        if !(self.val_fraction > 0.0 && self.val_fraction < 1.0) {
            return bad("pretrain.val_fraction", self.val_fraction, "must lie in (0, 1)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference() {
        let c = DynamicsConfig::default();
        assert_eq!((c.obs_dim, c.skill_dim, c.hidden.clone(), c.dropout), (30, 8, vec![256, 256], 0.1));
        assert_eq!(c.adam, AdamConfig { lr: 3e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 });
        assert!(c.offline && c.online);
        let p = &c.pretrain;
        assert_eq!((p.max_steps, p.batch_size, p.eval_every, p.patience, p.seed), (20_000, 256, 500, 5, 1));
        assert_eq!(p.val_fraction, 0.1);
        c.validate().unwrap();
    }

    #[test]
    fn unknown_keys_are_named_and_sections_parse() {
        let e = toml::from_str::<DynamicsConfig>("drop_out = 0.2").unwrap_err().to_string();
        assert!(e.contains("drop_out"), "{e}");
        let e = toml::from_str::<DynamicsConfig>("[pretrain]\nearly_stop = 3").unwrap_err().to_string();
        assert!(e.contains("early_stop"), "{e}");
        let c: DynamicsConfig = toml::from_str("offline = false\n[pretrain]\npatience = 2").unwrap();
        assert_eq!((c.offline, c.online, c.pretrain.patience, c.pretrain.batch_size), (false, true, 2, 256));
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        let key = |c: DynamicsConfig| c.validate().unwrap_err().key;
        let d = DynamicsConfig::default;
        assert_eq!(key(DynamicsConfig { obs_dim: 0, ..d() }), "dynamics.obs_dim");
        assert_eq!(key(DynamicsConfig { hidden: vec![], ..d() }), "dynamics.hidden");
        assert_eq!(key(DynamicsConfig { hidden: vec![256, -1], ..d() }), "dynamics.hidden");
        assert_eq!(key(DynamicsConfig { dropout: 1.0, ..d() }), "dynamics.dropout");
        assert_eq!(key(DynamicsConfig { dropout: f64::NAN, ..d() }), "dynamics.dropout");
        let adam = AdamConfig { beta2: 1.0, ..d_adam() };
        assert_eq!(key(DynamicsConfig { adam, ..d() }), "dynamics.adam.beta2");
        let adam = AdamConfig { weight_decay: -0.1, ..d_adam() };
        assert_eq!(key(DynamicsConfig { adam, ..d() }), "dynamics.adam.weight_decay");
        let p = |pretrain: OfflinePretrainConfig| DynamicsConfig { pretrain, ..d() };
        let dp = OfflinePretrainConfig::default;
        assert_eq!(key(p(OfflinePretrainConfig { val_fraction: 1.0, ..dp() })), "dynamics.pretrain.val_fraction");
        assert_eq!(key(p(OfflinePretrainConfig { patience: 0, ..dp() })), "dynamics.pretrain.patience");
        let e = DynamicsConfig { dropout: 1.5, ..d() }.validate().unwrap_err().to_string();
        assert!(e.contains("`dynamics.dropout` = 1.5") && e.contains("[0, 1)"), "{e}");
    }
}
