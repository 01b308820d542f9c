//! Configuration of the skill model, its chunk rule, labelling and pretraining.
//!
//! One struct per component, every number a key, unknown keys rejected. Defaults are the
//! reference (`reference-algorithm.md` §3). TOML layout:
//!
//! ```toml
//! [skills]          # SkillsConfig: architecture and loss
//! [skills.chunks]   # ChunkConfig: which H-step windows are valid
//! [skills.labels]   # LabelConfig: offline skill labels for the online phase
//! [pretrain]        # PretrainConfig: the training run
//! [pretrain.adam]   # mosaud_nn::AdamConfig
//! [pretrain.lr_schedule] # mosaud_nn::LrSchedule (constant in the reference)
//! ```

use mosaud_core::config::{ResumeRules, forbidden_changes};
use serde::{Deserialize, Serialize};

mod pretrain;
pub use pretrain::{Preset, PretrainConfig};

/// The trajectory VAE (architecture and loss weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillsConfig {
    /// Agent observation width S (kitchen: 30, the goal block dropped).
    #[serde(default = "d_obs_dim")]
    pub obs_dim: usize,
    /// Low-level action width A.
    #[serde(default = "d_action_dim")]
    pub action_dim: usize,
    /// Skill (latent) width Z.
    #[serde(default = "d_skill_dim")]
    pub skill_dim: usize,
    /// Env steps per skill H.
    #[serde(default = "d_horizon")]
    pub horizon: usize,
    /// Encoder per-step observation MLP widths (ReLU after every layer).
    #[serde(default = "d_hidden")]
    pub encoder_obs_hidden: Vec<i64>,
    /// GRU hidden width per direction.
    #[serde(default = "d_gru_hidden")]
    pub gru_hidden: i64,
    /// Stacked bidirectional GRU layers.
    #[serde(default = "d_gru_layers")]
    pub gru_layers: usize,
    /// Prior p(z|s0) hidden widths.
    #[serde(default = "d_hidden")]
    pub prior_hidden: Vec<i64>,
    /// Decoder π(a|s,z) hidden widths.
    #[serde(default = "d_hidden")]
    pub decoder_hidden: Vec<i64>,
    /// Clip of the prior's and decoder's log-std (the posterior's is not clipped).
    #[serde(default = "d_log_std_min")]
    pub log_std_min: f64,
    #[serde(default = "d_log_std_max")]
    pub log_std_max: f64,
    /// Scale of the variance-scaling init of the prior/decoder mean and log-std heads.
    #[serde(default = "d_head_init_scale")]
    pub head_init_scale: f64,
    /// Weight of KL(q‖p) in the loss.
    #[serde(default = "d_kl_coef")]
    pub kl_coef: f64,
    #[serde(default)]
    pub chunks: ChunkConfig,
    #[serde(default)]
    pub labels: LabelConfig,
    /// Matmuls of the pretraining steps in `"fp32"` (the reference) or `"bf16"` (AMX; fp32
    /// masters, Adam state and checkpoints; the fused GRU's matmuls too, with f32 cells;
    /// fp32 on a CPU without AMX). Validation, labels and the prior and decoder at run time
    /// stay fp32. Unset: the run's `precision`, fp32 alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<mosaud_nn::Precision>,
}

/// Which H-step windows of the dataset are chunks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ChunkConfig {
    /// `false` (default, correct): a chunk lies inside one episode of `Dataset::episodes()`.
    /// `true` (reference behaviour, `reference-algorithm.md` §3.1 boundary caveat): chunks
    /// are cut only at rows flagged `timeouts` (where D4RL's `qlearning_dataset` dropped a
    /// transition, so SUPE's 1e-6 continuity test fires) and cross plain terminals into the
    /// next demo.
    #[serde(default)]
    pub cross_episode_boundaries: bool,
}

/// Skill labels of the offline data (`reference-algorithm.md` §3.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelConfig {
    /// Per-env-step discount inside the H-step reward sum.
    #[serde(default = "d_discount")]
    pub discount: f64,
    /// Chunks encoded per forward pass (labelling and validation). Speed only: labels do not
    /// depend on it (tested). May change on resume. The reference uses 32,768; the default
    /// 4,096 keeps a block in the caches (docs/benchmarks.md).
    #[serde(default = "d_block")]
    pub block_size: usize,
}

fn d_obs_dim() -> usize {
    mosaud_core::kitchen_dims::AGENT_OBS_DIM
}
fn d_action_dim() -> usize {
    mosaud_core::kitchen_dims::ACTION_DIM
}
fn d_skill_dim() -> usize {
    8
}
fn d_horizon() -> usize {
    4
}
fn d_hidden() -> Vec<i64> {
    vec![256, 256]
}
fn d_gru_hidden() -> i64 {
    256
}
fn d_gru_layers() -> usize {
    2
}
fn d_log_std_min() -> f64 {
    -20.0
}
fn d_log_std_max() -> f64 {
    2.0
}
fn d_head_init_scale() -> f64 {
    0.01
}
fn d_kl_coef() -> f64 {
    0.1
}
fn d_discount() -> f64 {
    0.99
}
fn d_block() -> usize {
    4_096
}

impl Default for SkillsConfig {
    fn default() -> Self {
        Self {
            obs_dim: d_obs_dim(),
            action_dim: d_action_dim(),
            skill_dim: d_skill_dim(),
            horizon: d_horizon(),
            encoder_obs_hidden: d_hidden(),
            gru_hidden: d_gru_hidden(),
            gru_layers: d_gru_layers(),
            prior_hidden: d_hidden(),
            decoder_hidden: d_hidden(),
            log_std_min: d_log_std_min(),
            log_std_max: d_log_std_max(),
            head_init_scale: d_head_init_scale(),
            kl_coef: d_kl_coef(),
            chunks: ChunkConfig::default(),
            labels: LabelConfig::default(),
            precision: None,
        }
    }
}

impl Default for LabelConfig {
    fn default() -> Self {
        Self { discount: d_discount(), block_size: d_block() }
    }
}

/// Largest `skills.head_init_scale`. Building the model draws the heads' init from
/// ±sqrt(3 · scale / fan) in f32, which libtorch refuses (a panic) past f32's range (scale ≈
/// 1e76); a loaded checkpoint's weights replace the init, but the model is built first. The
/// reference is 0.01.
pub const MAX_HEAD_INIT_SCALE: f64 = 1e30;

/// A config value out of range: `field` is the full key path (e.g. `skills.horizon`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}`: {message}")]
pub struct InvalidField {
    pub field: String,
    pub message: String,
}

pub(crate) fn invalid(field: &str, message: impl Into<String>) -> InvalidField {
    InvalidField { field: field.into(), message: message.into() }
}

/// Resume and warm starts accept a changed speed-only label block size and another
/// `precision` (rounding only); every other key of `[skills]` defines the model.
impl ResumeRules for SkillsConfig {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str] = &["labels.block_size", "precision"];
}

/// `changes` (dotted paths inside one section) as a list of full keys, e.g. "`skills.kl_coef`".
pub fn name_keys(section: &str, changes: &[String]) -> String {
    changes.iter().map(|c| format!("`{section}.{c}`")).collect::<Vec<_>>().join(", ")
}

impl SkillsConfig {
    /// The `precision` key, fp32 when unset.
    pub fn precision(&self) -> mosaud_nn::Precision {
        self.precision.unwrap_or_default()
    }

    /// Whether a model trained with `other` is this model: every key but those of
    /// [`ResumeRules::MAY_CHANGE_ON_RESUME`] (`labels.block_size`, `precision`).
    pub fn same_model(&self, other: &SkillsConfig) -> bool {
        self.model_changes(other).is_empty()
    }

    /// The keys (inside `[skills]`) in which `other` describes a different model.
    pub fn model_changes(&self, other: &SkillsConfig) -> Vec<String> {
        forbidden_changes(self, other)
    }

    /// Checks ranges; errors name the key under `[skills]`.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (k, v) in [
            ("obs_dim", self.obs_dim),
            ("action_dim", self.action_dim),
            ("skill_dim", self.skill_dim),
            ("horizon", self.horizon),
            ("gru_layers", self.gru_layers),
        ] {
            if v == 0 {
                return Err(invalid(&format!("skills.{k}"), "must be at least 1"));
            }
        }
        for (k, v) in [
            ("encoder_obs_hidden", &self.encoder_obs_hidden),
            ("prior_hidden", &self.prior_hidden),
            ("decoder_hidden", &self.decoder_hidden),
        ] {
            if v.is_empty() || v.iter().any(|&w| w < 1) {
                return Err(invalid(&format!("skills.{k}"), format!("needs at least one positive width, got {v:?}")));
            }
        }
        if self.gru_hidden < 1 {
            return Err(invalid("skills.gru_hidden", "must be at least 1"));
        }
        if self.log_std_min >= self.log_std_max {
            return Err(invalid("skills.log_std_min", format!("must be below log_std_max ({})", self.log_std_max)));
        }
        if !self.kl_coef.is_finite() || self.kl_coef < 0.0 {
            return Err(invalid("skills.kl_coef", "must be ≥ 0"));
        }
        if !self.head_init_scale.is_finite() || self.head_init_scale <= 0.0 {
            return Err(invalid("skills.head_init_scale", "must be > 0"));
        }
        if self.head_init_scale > MAX_HEAD_INIT_SCALE {
            return Err(invalid(
                "skills.head_init_scale",
                format!("must be at most {MAX_HEAD_INIT_SCALE:e}: larger cannot initialise f32 weights"),
            ));
        }
        if !(0.0..=1.0).contains(&self.labels.discount) {
            return Err(invalid("skills.labels.discount", "must lie in [0, 1]"));
        }
        if self.labels.block_size == 0 {
            return Err(invalid("skills.labels.block_size", "must be at least 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference_and_unknown_keys_fail() {
        let c: SkillsConfig = toml::from_str("").unwrap();
        assert_eq!(c, SkillsConfig::default());
        assert_eq!((c.horizon, c.skill_dim, c.gru_hidden, c.kl_coef), (4, 8, 256, 0.1));
        assert!(!c.chunks.cross_episode_boundaries);
        let e = toml::from_str::<SkillsConfig>("horizn = 3").unwrap_err().to_string();
        assert!(e.contains("horizn"), "{e}");
        let e = toml::from_str::<SkillsConfig>("[chunks]\ncross = true").unwrap_err().to_string();
        assert!(e.contains("cross"), "{e}");
        let p: PretrainConfig = toml::from_str("[adam]\nlr = 1e-3").unwrap();
        assert_eq!((p.steps, p.batch_size, p.adam.lr, p.adam.beta2), (1_000_000, 256, 1e-3, 0.999));
    }

    #[test]
    fn only_the_label_block_size_may_differ_for_the_same_model() {
        let a = SkillsConfig::default();
        let b = SkillsConfig { labels: LabelConfig { block_size: 32_768, ..a.labels.clone() }, ..a.clone() };
        assert!(a.same_model(&b));
        let c = SkillsConfig { labels: LabelConfig { discount: 0.9, ..a.labels.clone() }, ..a.clone() };
        assert!(!a.same_model(&c));
        assert!(!a.same_model(&SkillsConfig { kl_coef: 0.2, ..a.clone() }));
        assert_eq!(a.model_changes(&SkillsConfig { kl_coef: 0.2, ..c.clone() }), ["kl_coef", "labels.discount"]);
        assert_eq!(name_keys("skills", &a.model_changes(&c)), "`skills.labels.discount`");
        let p: PretrainConfig = toml::from_str("").unwrap();
        assert!(p.flush_subnormals, "flushing subnormals is the default");
    }

    #[test]
    fn validation_names_the_field() {
        let c = SkillsConfig { horizon: 0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().field, "skills.horizon");
        let p = PretrainConfig { device: "tpu".into(), ..Default::default() };
        assert_eq!(p.validate().unwrap_err().field, "pretrain.device");
        let mut p = PretrainConfig::default();
        Preset::Smoke.apply(&mut p);
        assert_eq!(p.steps, 30);
        p.validate().unwrap();
    }
}
