//! `[explore]`: the optimistic reward's networks, bonus and relabelling rules
//! (`reference-algorithm.md` §4, §5.3, §6 rows RM / RND / Relabel, §8). Every default is the
//! reference's kitchen value.
//!
//! When the models start learning (RM from env step 5,000, RND from 10,000, §7.1) is the
//! online loop's schedule, not a key here.

use mosaud_core::config::ResumeRules;
use mosaud_nn::AdamConfig;
use mosaud_nn::precision::Precision;
use serde::{Deserialize, Serialize};

/// What the offline half of a SAC batch is relabelled with (the reference's
/// `offline_relabel_type`; its third value, `min`, needs the dataset's minimum reward and is
/// not offered).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RelabelType {
    /// Reward r̂(s, ã) and mask sigmoid(m̂(s, ã)) (the reference's kitchen command).
    Pred,
    /// Keep the offline chunks' own rewards and masks.
    Gt,
}

/// The reward model r̂, the mask model m̂, the RND bonus and the relabelling switches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExploreConfig {
    /// Agent observation dim S.
    #[serde(default = "d_obs_dim")]
    pub obs_dim: usize,
    /// Skill dim Z (tanh space).
    #[serde(default = "d_skill_dim")]
    pub skill_dim: usize,
    /// r̂ hidden widths (ReLU after every hidden layer, the last included).
    #[serde(default = "d_hidden")]
    pub reward_hidden: Vec<i64>,
    /// m̂ hidden widths (ReLU after every hidden layer, the last included).
    #[serde(default = "d_hidden")]
    pub mask_hidden: Vec<i64>,
    /// Hidden widths of the RND predictor f and the frozen target g (ReLU after each).
    #[serde(default = "d_hidden")]
    pub rnd_hidden: Vec<i64>,
    /// Output features of f and g.
    #[serde(default = "d_feature_dim")]
    pub rnd_feature_dim: i64,
    /// The bonus added to rewards is `bonus_coef · b(s, ã)`.
    #[serde(default = "d_bonus_coef")]
    pub bonus_coef: f64,
    /// Optimiser of r̂.
    #[serde(default = "d_adam")]
    pub reward_adam: AdamConfig,
    /// Optimiser of m̂ (separate from r̂'s, same reference values).
    #[serde(default = "d_adam")]
    pub mask_adam: AdamConfig,
    /// Optimiser of the RND predictor.
    #[serde(default = "d_adam")]
    pub rnd_adam: AdamConfig,
    /// Sequential r̂/m̂ steps per RM update (the reference's `utd_ratio`).
    #[serde(default = "d_rm_slices")]
    pub rm_slices: usize,
    /// Rows per RM step; `rm_slices × rm_slice_size` is the online batch of one SAC round.
    #[serde(default = "d_rm_slice_size")]
    pub rm_slice_size: usize,
    /// Add the bonus to the relabelled offline rewards.
    #[serde(default = "d_true")]
    pub use_rnd_offline: bool,
    /// Add the bonus to the online rewards of SAC batches.
    #[serde(default = "d_true")]
    pub use_rnd_online: bool,
    /// How offline rewards and masks are relabelled.
    #[serde(default = "d_relabel")]
    pub offline_relabel_type: RelabelType,
    /// Matmuls of r̂, m̂ and both RND networks in `"fp32"` (the reference) or `"bf16"` (AMX;
    /// fp32 masters, Adam state and checkpoints; fp32 on a CPU without AMX). Unset: the run's
    /// `precision`, fp32 when the models are built alone. Left out of saved configs when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<Precision>,
}

impl ExploreConfig {
    /// The `precision` key, fp32 when unset.
    pub fn precision(&self) -> Precision {
        self.precision.unwrap_or_default()
    }
}

/// `precision` changes only the rounding (fp32 weights and Adam state either way).
impl ResumeRules for ExploreConfig {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str] = &["precision"];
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
fn d_feature_dim() -> i64 {
    256
}
fn d_bonus_coef() -> f64 {
    8.0
}
fn d_adam() -> AdamConfig {
    AdamConfig { lr: 3e-4, ..AdamConfig::default() }
}
fn d_rm_slices() -> usize {
    20
}
fn d_rm_slice_size() -> usize {
    128
}
fn d_true() -> bool {
    true
}
fn d_relabel() -> RelabelType {
    RelabelType::Pred
}

impl Default for ExploreConfig {
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

/// A config value out of range; `key` is the full key (e.g. `explore.bonus_coef`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: {why}")]
pub struct InvalidExploreConfig {
    pub key: String,
    pub value: String,
    pub why: &'static str,
}

impl ExploreConfig {
    /// Rows of the online batch one RM update takes (`rm_slices × rm_slice_size`, 2,560).
    pub fn rm_batch_size(&self) -> usize {
        self.rm_slices * self.rm_slice_size
    }

    /// Checks ranges; the error names the key and the rule.
    pub fn validate(&self) -> Result<(), InvalidExploreConfig> {
        fn bad(key: &str, value: impl std::fmt::Display, why: &'static str) -> Result<(), InvalidExploreConfig> {
            Err(InvalidExploreConfig { key: format!("explore.{key}"), value: value.to_string(), why })
        }
        for (key, v) in [
            ("obs_dim", self.obs_dim),
            ("skill_dim", self.skill_dim),
            ("rm_slices", self.rm_slices),
            ("rm_slice_size", self.rm_slice_size),
        ] {
            if v == 0 {
                return bad(key, v, "must be at least 1");
            }
        }
        for (key, h) in [
            ("reward_hidden", &self.reward_hidden),
            ("mask_hidden", &self.mask_hidden),
            ("rnd_hidden", &self.rnd_hidden),
        ] {
            if h.is_empty() || h.iter().any(|&w| w <= 0) {
                return bad(key, format!("{h:?}"), "must list at least one positive width");
            }
        }
        if self.rnd_feature_dim <= 0 {
            return bad("rnd_feature_dim", self.rnd_feature_dim, "must be at least 1");
        }
        if !(self.bonus_coef.is_finite() && self.bonus_coef >= 0.0) {
            return bad("bonus_coef", self.bonus_coef, "must be a finite number ≥ 0");
        }
        for (name, a) in
            [("reward_adam", &self.reward_adam), ("mask_adam", &self.mask_adam), ("rnd_adam", &self.rnd_adam)]
        {
            if !(a.lr.is_finite() && a.lr > 0.0) {
                return bad(&format!("{name}.lr"), a.lr, "must be a positive number");
            }
            for (k, b) in [("beta1", a.beta1), ("beta2", a.beta2)] {
                if !(0.0..1.0).contains(&b) {
                    return bad(&format!("{name}.{k}"), b, "must lie in [0, 1)");
                }
            }
            if !(a.eps.is_finite() && a.eps > 0.0) {
                return bad(&format!("{name}.eps"), a.eps, "must be a positive number");
            }
            if !(a.weight_decay.is_finite() && a.weight_decay >= 0.0) {
                return bad(&format!("{name}.weight_decay"), a.weight_decay, "must be a finite number ≥ 0");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference() {
        let c = ExploreConfig::default();
        assert_eq!((c.obs_dim, c.skill_dim), (30, 8));
        assert_eq!(
            (c.reward_hidden.clone(), c.mask_hidden.clone(), c.rnd_hidden.clone()),
            (d_hidden(), d_hidden(), d_hidden())
        );
        assert_eq!((c.rnd_feature_dim, c.bonus_coef), (256, 8.0));
        assert_eq!((c.reward_adam.lr, c.mask_adam.lr, c.rnd_adam.lr), (3e-4, 3e-4, 3e-4));
        assert_eq!((c.rm_slices, c.rm_slice_size, c.rm_batch_size()), (20, 128, 2_560));
        assert!(c.use_rnd_offline && c.use_rnd_online);
        assert_eq!(c.offline_relabel_type, RelabelType::Pred);
        c.validate().unwrap();
    }

    #[test]
    fn unknown_keys_and_values_are_named() {
        let e = toml::from_str::<ExploreConfig>("bonus_coeff = 1.0").unwrap_err().to_string();
        assert!(e.contains("bonus_coeff"), "{e}");
        let e = toml::from_str::<ExploreConfig>("[rnd_adam]\nlearning_rate = 1.0").unwrap_err().to_string();
        assert!(e.contains("learning_rate"), "{e}");
        let e = toml::from_str::<ExploreConfig>("offline_relabel_type = \"min\"").unwrap_err().to_string();
        assert!(e.contains("min") && e.contains("pred"), "{e}");
        let c: ExploreConfig = toml::from_str("offline_relabel_type = \"gt\"\nuse_rnd_online = false").unwrap();
        assert_eq!((c.offline_relabel_type, c.use_rnd_online), (RelabelType::Gt, false));
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        let key = |c: ExploreConfig| c.validate().unwrap_err().key;
        let d = ExploreConfig::default;
        assert_eq!(key(ExploreConfig { rm_slices: 0, ..d() }), "explore.rm_slices");
        assert_eq!(key(ExploreConfig { rm_slice_size: 0, ..d() }), "explore.rm_slice_size");
        assert_eq!(key(ExploreConfig { mask_hidden: vec![], ..d() }), "explore.mask_hidden");
        assert_eq!(key(ExploreConfig { rnd_hidden: vec![256, 0], ..d() }), "explore.rnd_hidden");
        assert_eq!(key(ExploreConfig { rnd_feature_dim: 0, ..d() }), "explore.rnd_feature_dim");
        assert_eq!(key(ExploreConfig { bonus_coef: -1.0, ..d() }), "explore.bonus_coef");
        assert_eq!(key(ExploreConfig { bonus_coef: f64::NAN, ..d() }), "explore.bonus_coef");
        let adam = AdamConfig { lr: 0.0, ..d_adam() };
        assert_eq!(key(ExploreConfig { rnd_adam: adam, ..d() }), "explore.rnd_adam.lr");
        let adam = AdamConfig { beta2: 1.0, ..d_adam() };
        let e = ExploreConfig { mask_adam: adam, ..d() }.validate().unwrap_err().to_string();
        assert!(e.contains("`explore.mask_adam.beta2` = 1"), "{e}");
    }
}
