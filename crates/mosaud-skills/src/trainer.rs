//! Pretraining: the Adam loop with validation, CSV/log output and exactly resumable
//! checkpoints.
//!
//! **Exact resume.** libtorch's generator state is not reachable from tch, so instead of
//! saving it the run reseeds torch's generator and the batch sampler from `(seed, step)`
//! at every step that is a multiple of `checkpoint_every`. A resumed run restarts at such a
//! step with the saved weights, Adam moments and step counter, reseeds identically, and
//! therefore continues bit for bit (given the same device and thread count; one CPU thread
//! is bit-reproducible). Validation uses the posterior mean and draws nothing.
//!
//! **Weight average.** With `pretrain.ema_decay > 0` a second copy of the model follows the
//! trained one by Polyak averaging after every step; validation scores the average, and it is
//! saved (`ema.<param>`) and resumed with the rest.
//!
//! **Which keys may change on resume** is declared beside each config struct
//! (`impl ResumeRules for PretrainConfig` / `SkillsConfig`); any other difference refuses the
//! resume and names the keys. The folder-bound half (open, resume, CSV, checkpoints, the
//! loop, warm starts) is in `run_dir`; [`Pretrainer::in_memory`] builds the same state
//! without a folder.

use crate::checkpoint::SkillCheckpointError;
use crate::chunks::{ChunkData, chunk_starts, segments};
use crate::config::{InvalidField, PretrainConfig, SkillsConfig};
use crate::device::parse_device;
use crate::fingerprint::{dataset_fingerprint, training_inputs_fingerprint};
use crate::sampler::ChunkSampler;
use crate::vae::SkillVae;
use mosaud_core::CheckpointError;
use mosaud_core::seed::{derive_seed, splitmix64};
use mosaud_core::state::copy_state;
use mosaud_core::torch_setup::seed_torch;
use mosaud_data::Dataset;
use mosaud_nn::{Adam, polyak_update};
use std::path::PathBuf;
use std::time::Instant;
use tch::{Device, Kind, Tensor};

mod run_dir;

/// Name of the metrics file in `out_dir`.
pub const METRICS_FILE: &str = "metrics.csv";
/// Checkpoint folder inside `out_dir`.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// Prefix of the weight average's tensors in a checkpoint.
pub const EMA_PREFIX: &str = "ema.";
const CSV_HEADER: &str = "step,train_loss,train_nll,train_kl,val_nll,val_kl,elapsed_s";

#[derive(Debug, thiserror::Error)]
pub enum PretrainError {
    #[error("config: {0}")]
    Config(#[from] InvalidField),
    #[error(transparent)]
    Checkpoint(#[from] SkillCheckpointError),
    #[error(transparent)]
    Io(#[from] CheckpointError),
    #[error("{path}: {source}")]
    File { path: PathBuf, source: std::io::Error },
    #[error("dataset `{name}`: {detail}")]
    Data { name: String, detail: String },
    #[error(
        "cannot resume from {path}: {detail}. Fix: use another `pretrain.out_dir`, or delete that folder to start over"
    )]
    Mismatch { path: PathBuf, detail: String },
    #[error(
        "this pretraining state was built with `Pretrainer::in_memory` and has no output folder, so it cannot {what}. Fix: build it with `Pretrainer::open`, which binds it to `pretrain.out_dir`"
    )]
    InMemory { what: &'static str },
    #[error(
        "cannot start from the checkpoint {path}: {detail}. Fix: give a checkpoint folder written by `mosaud pretrain` (`<out_dir>/checkpoint`) with the same `[skills]` config"
    )]
    WarmStart { path: PathBuf, detail: String },
    #[error(
        "`{quantity}` is {value} at step {step}: the pretraining diverged and was stopped before its next checkpoint, so the one in {dir} is the last sound state. Fix: lower `pretrain.adam.lr`, or check the dataset (`mosaud data stats`)"
    )]
    Diverged { quantity: &'static str, value: f64, step: u64, dir: PathBuf },
}

/// One line of `metrics.csv` (`NaN` where a value was not computed, e.g. train terms at step 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow {
    pub step: u64,
    pub train_loss: f64,
    pub train_nll: f64,
    pub train_kl: f64,
    pub val_nll: f64,
    pub val_kl: f64,
    pub elapsed_s: f64,
}

/// A pretraining run: bound to its output folder ([`Pretrainer::open`]) or held in memory
/// only ([`Pretrainer::in_memory`]).
pub struct Pretrainer {
    skills: SkillsConfig,
    cfg: PretrainConfig,
    vae: SkillVae,
    /// The Polyak average of `vae` (`pretrain.ema_decay > 0`), else `None`.
    ema: Option<SkillVae>,
    opt: Adam,
    data: ChunkData,
    train_starts: Vec<usize>,
    val_starts: Vec<usize>,
    sampler: ChunkSampler,
    step: u64,
    dataset_fp: String,
    inputs_fp: String,
    dataset_name: String,
    window: [f64; 3],
    window_n: u64,
    started: Instant,
    elapsed_before: f64,
    /// Bound to `out_dir` (from [`Pretrainer::open`]); `false` for [`Pretrainer::in_memory`].
    persistent: bool,
}

impl std::fmt::Debug for Pretrainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pretrainer").field("step", &self.step).field("out_dir", &self.cfg.out_dir).finish()
    }
}

/// Splits the spans into train and validation by a seeded shuffle of whole spans.
fn split_spans(n: usize, fraction: f64, seed: u64) -> Vec<bool> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = ChunkSampler::new(derive_seed(seed, "skills/val_split"));
    // Fisher–Yates with the sampler's uniform draws.
    for i in (1..n).rev() {
        let j = rng.distinct(i + 1, 1).expect("1 ≤ i + 1")[0];
        order.swap(i, j);
    }
    // At least one validation span when asked for, never all of them.
    let mut n_val = ((fraction * n as f64).round() as usize).min(n.saturating_sub(1));
    if fraction > 0.0 && n >= 2 {
        n_val = n_val.max(1);
    }
    let mut is_val = vec![false; n];
    for &k in &order[..n_val.min(n)] {
        is_val[k] = true;
    }
    is_val
}

impl Pretrainer {
    /// The training state for `cfg` at step 0, initialised from `pretrain.seed`; touches no
    /// file. `persistent`: whether it will be bound to `pretrain.out_dir` ([`Self::open`]).
    fn build(
        ds: &Dataset,
        skills: &SkillsConfig,
        cfg: &PretrainConfig,
        persistent: bool,
    ) -> Result<Self, PretrainError> {
        skills.validate()?;
        cfg.validate()?;
        let device =
            parse_device(&cfg.device).map_err(|m| InvalidField { field: "pretrain.device".into(), message: m })?;
        let data_err = |detail: String| PretrainError::Data { name: ds.name.clone(), detail };
        let spans = segments(ds, &skills.chunks);
        let is_val = split_spans(spans.len(), cfg.val_fraction, cfg.seed);
        let pick = |val: bool| {
            spans.iter().zip(&is_val).filter(|(_, v)| **v == val).map(|(s, _)| s.clone()).collect::<Vec<_>>()
        };
        let train_starts = chunk_starts(&pick(false), skills.horizon, false);
        let mut val_starts = chunk_starts(&pick(true), skills.horizon, false);
        if val_starts.len() > cfg.max_val_chunks {
            let n = val_starts.len();
            val_starts = (0..cfg.max_val_chunks).map(|k| val_starts[k * n / cfg.max_val_chunks]).collect();
        }
        if train_starts.len() < cfg.batch_size {
            return Err(data_err(format!(
                "{} training chunks of {} steps, fewer than `pretrain.batch_size` = {}",
                train_starts.len(),
                skills.horizon,
                cfg.batch_size
            )));
        }
        let data = ChunkData::new(ds, skills.obs_dim, skills.horizon, device);
        let dataset_fp = dataset_fingerprint(ds);
        let inputs_fp = training_inputs_fingerprint(ds, skills.obs_dim);

        seed_torch(derive_seed(cfg.seed, "skills/init"));
        let vae = SkillVae::new(skills, device);
        let opt = Adam::new(vae.var_store(), cfg.adam.clone());
        // The average starts at the initial weights; building it draws from torch's generator,
        // which the first step reseeds anyway.
        let ema = (cfg.ema_decay > 0.0).then(|| {
            let mut avg = SkillVae::new(skills, device);
            copy_state(&vae, &mut avg).expect("same constructor, same names");
            avg
        });
        Ok(Self {
            skills: skills.clone(),
            cfg: cfg.clone(),
            vae,
            ema,
            opt,
            data,
            train_starts,
            val_starts,
            sampler: ChunkSampler::new(0),
            step: 0,
            dataset_fp,
            inputs_fp,
            dataset_name: ds.name.clone(),
            window: [0.0; 3],
            window_n: 0,
            started: Instant::now(),
            elapsed_before: 0.0,
            persistent,
        })
    }

    /// A training state held in memory only, for benchmarks and experiments: the state
    /// [`Self::open`] starts a fresh run with (same seeds, same batches, same steps), but
    /// `pretrain.out_dir` is neither read nor written: no resume, no `metrics.csv`, no
    /// checkpoint ([`Self::run`] and [`Self::save_checkpoint`] refuse). Step it with
    /// [`Self::train_step`]; `pretrain.steps` and `log_every` play no part, and
    /// `checkpoint_every` still sets the steps where the RNG streams are reseeded.
    pub fn in_memory(ds: &Dataset, skills: &SkillsConfig, cfg: &PretrainConfig) -> Result<Self, PretrainError> {
        Self::build(ds, skills, cfg, false)
    }

    /// Adam steps done so far.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The model being trained.
    pub fn vae(&self) -> &SkillVae {
        &self.vae
    }

    /// The model this run hands on: the weight average when `pretrain.ema_decay > 0`, else
    /// the trained model itself.
    pub fn model(&self) -> &SkillVae {
        self.ema.as_ref().unwrap_or(&self.vae)
    }

    /// Chooses the fused GRU or plain autograd for the following steps (benchmarks compare
    /// the two; results agree to float rounding).
    pub fn set_fused_gru(&mut self, on: bool) {
        self.vae.set_fused_gru(on);
    }

    pub fn config(&self) -> &PretrainConfig {
        &self.cfg
    }

    /// Training and validation chunk counts.
    pub fn chunk_counts(&self) -> (usize, usize) {
        (self.train_starts.len(), self.val_starts.len())
    }

    fn reseed(&mut self) {
        let k = splitmix64(self.step);
        seed_torch(derive_seed(self.cfg.seed, "skills/torch") ^ k);
        self.sampler.reseed(derive_seed(self.cfg.seed, "skills/batches") ^ k);
    }

    /// One Adam step on a fresh batch; returns `(loss, nll, kl)`.
    pub fn train_step(&mut self) -> (f64, f64, f64) {
        if self.step.is_multiple_of(self.cfg.checkpoint_every) {
            self.reseed();
        }
        let picks = self.sampler.distinct(self.train_starts.len(), self.cfg.batch_size).expect("checked in open()");
        let starts: Vec<usize> = picks.iter().map(|&i| self.train_starts[i]).collect();
        let (obs, actions) = self.data.gather(&starts);
        self.opt.zero_grad();
        let l = self.vae.loss_backward(&obs, &actions);
        self.opt.set_lr(self.cfg.adam.lr * self.cfg.lr_schedule.factor(self.step));
        self.opt.step();
        if let Some(avg) = &self.ema {
            polyak_update(avg.var_store(), self.vae.var_store(), self.cfg.ema_decay);
        }
        self.step += 1;
        let terms = Tensor::stack(&[l.loss.detach(), l.nll.detach(), l.kl.detach()], 0).to_device(Device::Cpu);
        let v: Vec<f32> = Vec::try_from(terms).expect("3 floats");
        (f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
    }

    /// Validation `(nll, kl)` of [`Self::model`] at the posterior mean, over the held-out
    /// chunks (NaN if none).
    pub fn validate(&self) -> (f64, f64) {
        if self.val_starts.is_empty() {
            return (f64::NAN, f64::NAN);
        }
        let (mut nll, mut kl) = (0.0, 0.0);
        // No gradients here, so blocks as large as the labelling ones.
        for block in self.val_starts.chunks(self.skills.labels.block_size) {
            let (obs, actions) = self.data.gather(block);
            let t = self.model().eval_terms(&obs, &actions);
            let w = block.len() as f64;
            nll += w * t.nll.to_kind(Kind::Double).double_value(&[]);
            kl += w * t.kl.to_kind(Kind::Double).double_value(&[]);
        }
        let n = self.val_starts.len() as f64;
        (nll / n, kl / n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_keeps_both_sides() {
        let v = split_spans(10, 0.05, 1);
        assert_eq!(v.iter().filter(|&&x| x).count(), 1);
        assert_eq!(split_spans(1, 0.5, 1), vec![false], "a single span stays in training");
        assert_eq!(split_spans(4, 0.0, 1), vec![false; 4]);
    }
}
