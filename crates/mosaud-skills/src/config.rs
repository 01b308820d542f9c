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

use mosaud_nn::{AdamConfig, LrSchedule};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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
    /// depend on it (tested), and it may change on resume. The reference uses 32,768; 4,096
    /// labels 1.6× faster here (10,752 vs 6,618 rows/s, blocks that fit the caches).
    #[serde(default = "d_block")]
    pub block_size: usize,
}

/// Named sizes of a pretraining run; `--preset` overrides the matching [`PretrainConfig`] keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Seconds: 30 steps of batch 32, for tests and wiring checks.
    Smoke,
    /// 25,000 steps of batch 256: ≈ 21 minutes on 2 idle CPU cores (≈ 51 ms per step sustained,
    /// validation and checkpoints included). Skill replay on kitchen-complete peaks between
    /// 20,000 and 35,000 steps and falls after, as the model overfits its 19 demos
    /// (docs/skills.md).
    Cpu,
    /// The reference: 1,000,000 steps of batch 256.
    Reference,
}

/// One pretraining run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PretrainConfig {
    /// Offline dataset file (D4RL or Minari HDF5), relative to the working directory.
    #[serde(default)]
    pub dataset: PathBuf,
    /// Output folder: checkpoints, `metrics.csv`, labels cache.
    #[serde(default = "d_out_dir")]
    pub out_dir: PathBuf,
    /// Adam steps.
    #[serde(default = "d_steps")]
    pub steps: u64,
    /// Chunks per batch (drawn without replacement within a batch).
    #[serde(default = "d_batch")]
    pub batch_size: usize,
    /// Master seed (torch init and sampling, batch sampling, validation split).
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Torch intra-op threads; 0 keeps libtorch's default.
    #[serde(default)]
    pub threads: usize,
    /// Flush subnormal floats to zero on the CPU (FTZ/DAZ, `torch.set_flush_denormal`).
    /// Trained weights produce subnormals, and x86 arithmetic on them is slow: from the cpu
    /// preset's 30,000-step checkpoint a step takes 53.6 ms kept and 49.4 ms flushed (62.4 vs
    /// 53.7 before Adam and the GRU cells ran on torch's OpenMP team), with the same logged
    /// losses. `mosaud pretrain` sets it before torch starts its worker threads,
    /// which inherit it (`mosaud_nn::subnormals`). Like `threads`, it may change on resume.
    #[serde(default = "d_true")]
    pub flush_subnormals: bool,
    /// `cpu`, `cuda` or `cuda:N`.
    #[serde(default = "d_device")]
    pub device: String,
    /// Log train/validation NLL and KL every this many steps.
    #[serde(default = "d_log_every")]
    pub log_every: u64,
    /// Write a resumable checkpoint every this many steps (and at the end).
    #[serde(default = "d_ckpt_every")]
    pub checkpoint_every: u64,
    /// Fraction of episodes held out for validation (at least one when there are ≥ 2).
    #[serde(default = "d_val_fraction")]
    pub val_fraction: f64,
    /// Cap on validation chunks (evenly spaced over the held-out ones).
    #[serde(default = "d_max_val")]
    pub max_val_chunks: usize,
    #[serde(default)]
    pub adam: AdamConfig,
    /// Factor on `adam.lr` by step. The reference keeps the rate constant (the default).
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    /// Polyak average of the weights kept beside the trained ones (`mosaud_nn::polyak`):
    /// `avg ← d · avg + (1 − d) · w` after every Adam step. 0 (the reference): none, and the
    /// last iterate is the model. With `d > 0` the average is what validation scores and what
    /// `load_skill_model` hands on; the checkpoint stores it as `ema.<param>`.
    #[serde(default)]
    pub ema_decay: f64,
}

fn d_obs_dim() -> usize {
    30
}
fn d_action_dim() -> usize {
    9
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
fn d_out_dir() -> PathBuf {
    PathBuf::from("runs/pretrain")
}
fn d_steps() -> u64 {
    1_000_000
}
fn d_batch() -> usize {
    256
}
fn d_seed() -> u64 {
    1
}
fn d_true() -> bool {
    true
}
fn d_device() -> String {
    "cpu".into()
}
fn d_log_every() -> u64 {
    1_000
}
fn d_ckpt_every() -> u64 {
    10_000
}
fn d_val_fraction() -> f64 {
    0.05
}
fn d_max_val() -> usize {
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
        }
    }
}

impl Default for LabelConfig {
    fn default() -> Self {
        Self { discount: d_discount(), block_size: d_block() }
    }
}

impl Default for PretrainConfig {
    fn default() -> Self {
        Self {
            dataset: PathBuf::new(),
            out_dir: d_out_dir(),
            steps: d_steps(),
            batch_size: d_batch(),
            seed: d_seed(),
            threads: 0,
            flush_subnormals: true,
            device: d_device(),
            log_every: d_log_every(),
            checkpoint_every: d_ckpt_every(),
            val_fraction: d_val_fraction(),
            max_val_chunks: d_max_val(),
            adam: AdamConfig::default(),
            lr_schedule: LrSchedule::default(),
            ema_decay: 0.0,
        }
    }
}

/// A config value out of range: `field` is the full key path (e.g. `skills.horizon`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}`: {message}")]
pub struct InvalidField {
    pub field: String,
    pub message: String,
}

fn invalid(field: &str, message: impl Into<String>) -> InvalidField {
    InvalidField { field: field.into(), message: message.into() }
}

impl SkillsConfig {
    /// Whether a model trained with `other` is this model: every key but the speed-only
    /// `labels.block_size` (resume and warm starts accept a changed block size).
    pub fn same_model(&self, other: &SkillsConfig) -> bool {
        let speed_only = |c: &SkillsConfig| SkillsConfig { labels: LabelConfig { block_size: 0, ..c.labels.clone() }, ..c.clone() };
        speed_only(self) == speed_only(other)
    }

    /// Checks ranges; errors name the key under `[skills]`.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (k, v) in [("obs_dim", self.obs_dim), ("action_dim", self.action_dim), ("skill_dim", self.skill_dim), ("horizon", self.horizon), ("gru_layers", self.gru_layers)] {
            if v == 0 {
                return Err(invalid(&format!("skills.{k}"), "must be at least 1"));
            }
        }
        for (k, v) in [("encoder_obs_hidden", &self.encoder_obs_hidden), ("prior_hidden", &self.prior_hidden), ("decoder_hidden", &self.decoder_hidden)] {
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
        if !(0.0..=1.0).contains(&self.labels.discount) {
            return Err(invalid("skills.labels.discount", "must lie in [0, 1]"));
        }
        if self.labels.block_size == 0 {
            return Err(invalid("skills.labels.block_size", "must be at least 1"));
        }
        Ok(())
    }
}

impl Preset {
    /// Sets the preset's steps, batch size, log and checkpoint intervals.
    pub fn apply(self, c: &mut PretrainConfig) {
        let (steps, batch, log, ckpt) = match self {
            Preset::Smoke => (30, 32, 10, 15),
            Preset::Cpu => (25_000, 256, 250, 1_000),
            Preset::Reference => (1_000_000, 256, 1_000, 10_000),
        };
        c.steps = steps;
        c.batch_size = batch;
        c.log_every = log;
        c.checkpoint_every = ckpt;
    }
}

impl PretrainConfig {
    /// Checks ranges; errors name the key under `[pretrain]`.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if self.batch_size == 0 {
            return Err(invalid("pretrain.batch_size", "must be at least 1"));
        }
        if self.log_every == 0 {
            return Err(invalid("pretrain.log_every", "must be at least 1"));
        }
        if self.checkpoint_every == 0 {
            return Err(invalid("pretrain.checkpoint_every", "must be at least 1"));
        }
        if !(0.0..1.0).contains(&self.val_fraction) {
            return Err(invalid("pretrain.val_fraction", "must lie in [0, 1)"));
        }
        if !self.adam.lr.is_finite() || self.adam.lr <= 0.0 {
            return Err(invalid("pretrain.adam.lr", "must be > 0"));
        }
        if let Err((field, message)) = self.lr_schedule.validate() {
            return Err(InvalidField { field: format!("pretrain.lr_schedule.{field}"), message: message.into() });
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            return Err(invalid("pretrain.ema_decay", "must lie in [0, 1) (0: no average, the reference)"));
        }
        crate::device::parse_device(&self.device).map_err(|m| invalid("pretrain.device", m))?;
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
