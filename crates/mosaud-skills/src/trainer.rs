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

use crate::checkpoint::{read_meta, read_tensors, write_checkpoint, CheckpointMeta, SkillCheckpointError};
use crate::chunks::{chunk_starts, segments, ChunkData};
use crate::config::{InvalidField, PretrainConfig, SkillsConfig};
use crate::device::parse_device;
use crate::fingerprint::dataset_fingerprint;
use crate::sampler::ChunkSampler;
use crate::vae::SkillVae;
use mosaud_core::seed::{derive_seed, seed_torch, splitmix64};
use mosaud_core::CheckpointError;
use mosaud_data::Dataset;
use mosaud_nn::{polyak_update, Adam, AdamStateError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Kind, Tensor};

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
    #[error("{path}: optimiser state: {source}")]
    Adam { path: PathBuf, source: AdamStateError },
    #[error("dataset `{name}`: {detail}")]
    Data { name: String, detail: String },
    #[error("cannot resume from {path}: {detail}. Fix: use another `pretrain.out_dir`, or delete that folder to start over")]
    Mismatch { path: PathBuf, detail: String },
    #[error("cannot start from the checkpoint {path}: {detail}. Fix: give a checkpoint folder written by `mosaud pretrain` (`<out_dir>/checkpoint`) with the same `[skills]` config")]
    WarmStart { path: PathBuf, detail: String },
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

/// A pretraining run bound to its output folder.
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
    dataset_name: String,
    window: [f64; 3],
    window_n: u64,
    started: Instant,
    elapsed_before: f64,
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
    /// Opens the run in `pretrain.out_dir`: resumes from its checkpoint when there is one
    /// (it must come from the same configs and dataset), otherwise initialises from the seed.
    pub fn open(ds: &Dataset, skills: &SkillsConfig, cfg: &PretrainConfig) -> Result<Self, PretrainError> {
        skills.validate()?;
        cfg.validate()?;
        let device = parse_device(&cfg.device).map_err(|m| InvalidField { field: "pretrain.device".into(), message: m })?;
        let data_err = |detail: String| PretrainError::Data { name: ds.name.clone(), detail };
        let spans = segments(ds, &skills.chunks);
        let is_val = split_spans(spans.len(), cfg.val_fraction, cfg.seed);
        let pick = |val: bool| spans.iter().zip(&is_val).filter(|(_, v)| **v == val).map(|(s, _)| s.clone()).collect::<Vec<_>>();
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

        seed_torch(derive_seed(cfg.seed, "skills/init"));
        let vae = SkillVae::new(skills, device);
        let opt = Adam::new(vae.var_store(), cfg.adam.clone());
        // The average starts at the initial weights; building it draws from torch's generator,
        // which the first step reseeds anyway.
        let ema = (cfg.ema_decay > 0.0).then(|| {
            let mut avg = SkillVae::new(skills, device);
            avg.load_named(&vae.named_tensors(), "").expect("same constructor, same names");
            avg
        });
        let mut run = Self {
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
            dataset_name: ds.name.clone(),
            window: [0.0; 3],
            window_n: 0,
            started: Instant::now(),
            elapsed_before: 0.0,
        };
        let dir = run.checkpoint_dir();
        match read_meta(&dir)? {
            Some(meta) => run.resume(&dir, meta)?,
            None => run.start_csv()?,
        }
        Ok(run)
    }

    fn checkpoint_dir(&self) -> PathBuf {
        self.cfg.out_dir.join(CHECKPOINT_DIR)
    }

    fn csv_path(&self) -> PathBuf {
        self.cfg.out_dir.join(METRICS_FILE)
    }

    fn resume(&mut self, dir: &Path, meta: CheckpointMeta) -> Result<(), PretrainError> {
        let mismatch = |detail: String| PretrainError::Mismatch { path: dir.to_path_buf(), detail };
        if !meta.skills.same_model(&self.skills) {
            return Err(mismatch("it was trained with a different `[skills]` config".into()));
        }
        // Steps and intervals may change between sessions (e.g. extend a run); the rest may not.
        let comparable = |c: &PretrainConfig| PretrainConfig { steps: 0, log_every: 0, out_dir: PathBuf::new(), dataset: PathBuf::new(), threads: 0, flush_subnormals: true, ..c.clone() };
        if comparable(&meta.pretrain) != comparable(&self.cfg) {
            return Err(mismatch("it was trained with a different `[pretrain]` config (only steps, log_every, threads, flush_subnormals, dataset path and out_dir may change)".into()));
        }
        if meta.dataset_fingerprint != self.dataset_fp {
            return Err(mismatch(format!("it was trained on other data (dataset fingerprint {} ≠ {})", &meta.dataset_fingerprint[..12], &self.dataset_fp[..12])));
        }
        self.load_weights_and_moments(dir, &meta)?;
        self.step = meta.step;
        // Keep the CSV consistent with the checkpoint: rows after it are redone.
        let csv = self.csv_path();
        let kept: Vec<String> = match std::fs::read_to_string(&csv) {
            Ok(text) => text
                .lines()
                .skip(1)
                .filter(|l| l.split(',').next().and_then(|s| s.parse::<u64>().ok()).is_some_and(|s| s <= meta.step))
                .map(str::to_string)
                .collect(),
            Err(_) => Vec::new(),
        };
        self.elapsed_before = kept.last().and_then(|l| l.rsplit(',').next()?.parse().ok()).unwrap_or(0.0);
        let mut text = format!("{CSV_HEADER}\n");
        for l in kept {
            text.push_str(&l);
            text.push('\n');
        }
        mosaud_core::checkpoint::atomic_write(&csv, text.as_bytes())?;
        tracing::info!(step = self.step, checkpoint = %dir.display(), "resumed pretraining");
        Ok(())
    }

    fn start_csv(&mut self) -> Result<(), PretrainError> {
        mosaud_core::checkpoint::atomic_write(&self.csv_path(), format!("{CSV_HEADER}\n").as_bytes())?;
        // The untrained model's validation terms start the curve.
        let (val_nll, val_kl) = self.validate();
        let nan = f64::NAN;
        self.append_row(&LogRow { step: 0, train_loss: nan, train_nll: nan, train_kl: nan, val_nll, val_kl, elapsed_s: 0.0 })
    }

    fn append_row(&self, r: &LogRow) -> Result<(), PretrainError> {
        let path = self.csv_path();
        let io = |source| PretrainError::File { path: path.clone(), source };
        let mut f = std::fs::OpenOptions::new().append(true).open(&path).map_err(io)?;
        writeln!(f, "{},{},{},{},{},{},{:.3}", r.step, r.train_loss, r.train_nll, r.train_kl, r.val_nll, r.val_kl, r.elapsed_s).map_err(io)?;
        Ok(())
    }

    /// Copies the weights and Adam moments of the checkpoint in `dir` into this run (and, when
    /// this run keeps a weight average, the checkpoint's average or else its weights), keeping
    /// its step counter, RNG streams and config: benchmarks use it to time steps on trained
    /// values (whose subnormals cost time that fresh weights do not show). Not a resume.
    pub fn warm_start(&mut self, dir: &Path) -> Result<(), PretrainError> {
        let refuse = |detail: &str| PretrainError::WarmStart { path: dir.to_path_buf(), detail: detail.into() };
        let meta = read_meta(dir)?.ok_or_else(|| refuse("no checkpoint.json there"))?;
        if !meta.skills.same_model(&self.skills) {
            return Err(refuse("it was trained with a different `[skills]` config"));
        }
        self.load_weights_and_moments(dir, &meta)
    }

    /// The model weights and Adam moments of the checkpoint `meta` in `dir`.
    fn load_weights_and_moments(&mut self, dir: &Path, meta: &CheckpointMeta) -> Result<(), PretrainError> {
        let tensors = read_tensors(dir, meta)?;
        let wpath = dir.join(&meta.weights_file);
        self.vae.load_named(&tensors, "model.").map_err(|source| SkillCheckpointError::Weights { path: wpath.clone(), source })?;
        self.opt.load_state(&tensors, "adam.").map_err(|source| PretrainError::Adam { path: wpath.clone(), source })?;
        if let Some(avg) = self.ema.as_mut() {
            // A checkpoint written without an average (warm start only: resume insists on the
            // same `ema_decay`) starts it at the loaded weights.
            let prefix = if tensors.iter().any(|(n, _)| n.starts_with(EMA_PREFIX)) { EMA_PREFIX } else { "model." };
            avg.load_named(&tensors, prefix).map_err(|source| SkillCheckpointError::Weights { path: wpath, source })?;
        }
        Ok(())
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

    /// Writes the resumable checkpoint for the current step.
    pub fn save_checkpoint(&self) -> Result<(), PretrainError> {
        let meta = CheckpointMeta {
            format: String::new(),
            step: self.step,
            weights_file: String::new(),
            weights_sha256: String::new(),
            skills: self.skills.clone(),
            pretrain: self.cfg.clone(),
            dataset_fingerprint: self.dataset_fp.clone(),
            dataset_name: self.dataset_name.clone(),
        };
        let mut extra = self.opt.state_tensors("adam.");
        if let Some(avg) = &self.ema {
            extra.extend(avg.named_tensors().into_iter().map(|(n, t)| (format!("{EMA_PREFIX}{n}"), t)));
        }
        write_checkpoint(&self.checkpoint_dir(), &self.vae, extra, meta)?;
        Ok(())
    }

    /// Trains until `pretrain.steps` or `stop_at` (whichever comes first; `stop_at` simulates an
    /// interruption in tests). Logs every `log_every` steps, checkpoints every
    /// `checkpoint_every` steps and at `pretrain.steps`. `on_step` sees every finished step.
    pub fn run(&mut self, stop_at: Option<u64>, on_step: &mut dyn FnMut(u64, Option<&LogRow>)) -> Result<Vec<LogRow>, PretrainError> {
        let end = stop_at.map_or(self.cfg.steps, |s| s.min(self.cfg.steps));
        let mut rows = Vec::new();
        while self.step < end {
            let (loss, nll, kl) = self.train_step();
            self.window[0] += loss;
            self.window[1] += nll;
            self.window[2] += kl;
            self.window_n += 1;
            let mut row = None;
            let last = self.step == self.cfg.steps;
            if self.step.is_multiple_of(self.cfg.log_every) || last {
                let n = self.window_n as f64;
                let (val_nll, val_kl) = self.validate();
                let r = LogRow {
                    step: self.step,
                    train_loss: self.window[0] / n,
                    train_nll: self.window[1] / n,
                    train_kl: self.window[2] / n,
                    val_nll,
                    val_kl,
                    elapsed_s: self.elapsed_before + self.started.elapsed().as_secs_f64(),
                };
                self.window = [0.0; 3];
                self.window_n = 0;
                tracing::info!(step = r.step, train_loss = r.train_loss, train_nll = r.train_nll, train_kl = r.train_kl, val_nll = r.val_nll, val_kl = r.val_kl, "pretrain");
                self.append_row(&r)?;
                rows.push(r);
                row = rows.last();
            }
            if self.step.is_multiple_of(self.cfg.checkpoint_every) || last {
                self.save_checkpoint()?;
            }
            on_step(self.step, row);
        }
        Ok(rows)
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
