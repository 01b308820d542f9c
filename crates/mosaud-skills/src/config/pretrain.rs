//! `[pretrain]`: one pretraining run, its size presets, and which keys may change on resume.

use super::{InvalidField, invalid};
use mosaud_core::config::ResumeRules;
use mosaud_nn::{AdamConfig, LrSchedule};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Named sizes of a pretraining run; `--preset` overrides the matching [`PretrainConfig`] keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Seconds: 30 steps of batch 32, for tests and wiring checks.
    Smoke,
    /// 25,000 steps of batch 256, for a CPU (docs/benchmarks.md has its duration). Skill
    /// replay on kitchen-complete peaks between 20,000 and 35,000 steps and falls after, as
    /// the model overfits its 19 demos (docs/skills.md).
    Cpu,
    /// The reference: 1,000,000 steps of batch 256.
    Reference,
}

/// One pretraining run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PretrainConfig {
    /// Offline dataset file (D4RL or Minari HDF5), relative to the working directory. May
    /// change on resume (the data itself may not: its fingerprint is checked).
    #[serde(default)]
    pub dataset: PathBuf,
    /// Output folder: checkpoints, `metrics.csv`, labels cache. May change on resume (a
    /// moved folder).
    #[serde(default = "d_out_dir")]
    pub out_dir: PathBuf,
    /// Adam steps. May change on resume (to extend or shorten a run).
    #[serde(default = "d_steps")]
    pub steps: u64,
    /// Chunks per batch (drawn without replacement within a batch).
    #[serde(default = "d_batch")]
    pub batch_size: usize,
    /// Master seed (torch init and sampling, batch sampling, validation split).
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Torch intra-op threads; 0 keeps libtorch's default. May change on resume (results stay
    /// bit-identical only on the same thread count).
    #[serde(default)]
    pub threads: usize,
    /// Flush subnormal floats to zero on the CPU (FTZ/DAZ, `torch.set_flush_denormal`).
    /// Trained weights produce subnormals, and x86 arithmetic on them is slow (the cost is
    /// measured in docs/benchmarks.md, `mosaud skills bench --keep-subnormals`); the logged
    /// losses are the same. `mosaud pretrain` sets it before torch starts its worker threads,
    /// which inherit it (`mosaud_nn::subnormals`). May change on resume.
    #[serde(default = "d_true")]
    pub flush_subnormals: bool,
    /// `cpu`, `cuda` or `cuda:N`.
    #[serde(default = "d_device")]
    pub device: String,
    /// Log train/validation NLL and KL every this many steps. May change on resume.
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

/// Keys that may differ between the run that wrote a checkpoint and the run that resumes it
/// (each field's doc comment says "may change on resume"); the data's fingerprint is checked
/// apart from the `dataset` path.
impl ResumeRules for PretrainConfig {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str] =
        &["steps", "log_every", "threads", "flush_subnormals", "dataset", "out_dir"];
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
    use mosaud_core::config::forbidden_changes;

    #[test]
    fn only_the_marked_keys_may_change_on_resume() {
        let a = PretrainConfig::default();
        let b = PretrainConfig {
            steps: 7,
            log_every: 3,
            threads: 2,
            flush_subnormals: false,
            dataset: "other.hdf5".into(),
            out_dir: "moved".into(),
            ..a.clone()
        };
        assert!(forbidden_changes(&a, &b).is_empty());
        let mut c = b.clone();
        c.batch_size = 128;
        c.adam.lr = 1e-3;
        assert_eq!(forbidden_changes(&a, &c), ["adam.lr", "batch_size"]);
    }
}
