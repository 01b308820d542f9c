//! The pretraining and labelling benchmark behind `mosaud skills bench`: training steps with
//! the fused GRU and with plain autograd (interleaved step by step, so that machine noise hits
//! both alike), the phases of one step on a fixed batch, the optimiser alone, and labelling
//! throughput. Runs on an in-memory training state ([`Pretrainer::in_memory`]): no files.
//!
//! The caller sets the process-wide knobs first (torch threads, flush-to-zero).

use crate::chunks::{ChunkData, chunk_starts, segments};
use crate::config::{PretrainConfig, SkillsConfig};
use crate::cost::train_step_flops;
use crate::labels::label_dataset;
use crate::synthetic::{SyntheticSpec, synthetic_dataset};
use crate::trainer::{PretrainError, Pretrainer};
use crate::vae::SkillVae;
use mosaud_data::Dataset;
use mosaud_nn::Adam;
use std::path::PathBuf;
use std::time::Instant;

/// What to time; each field mirrors a flag of `mosaud skills bench`.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Chunks per batch (`--batch`).
    pub batch: usize,
    /// Timed training steps of each kind (`--steps`).
    pub steps: u64,
    /// Untimed steps of each kind first (`--warmup`).
    pub warmup: u64,
    /// Rows of synthetic data to label; 0 skips labelling (`--label-rows`).
    pub label_rows: usize,
    /// Peak sgemm throughput in GFLOP/s, for the fraction-of-floor figures (`--peak-gflops`).
    pub peak_gflops: f64,
    /// `cpu`, `cuda` or `cuda:N` (`--device`).
    pub device: String,
    /// Start from this checkpoint's weights and Adam moments (`--checkpoint`).
    pub checkpoint: Option<PathBuf>,
}

/// Labelling throughput.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelBench {
    pub chunks: usize,
    pub seconds: f64,
    /// Chunks per forward pass (`skills.labels.block_size`).
    pub block_size: usize,
}

/// The measurements, in milliseconds unless named otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    /// Fused-GRU training steps (what training uses): fastest, median, mean.
    pub step_min_ms: f64,
    pub step_median_ms: f64,
    pub step_mean_ms: f64,
    /// Plain-autograd GRU steps, interleaved with the fused ones: fastest, median.
    pub autograd_min_ms: f64,
    pub autograd_median_ms: f64,
    /// Phases on one fixed batch (fastest of up to 10): forward with the autograd graph,
    /// forward + backward with the fused GRU and with plain autograd, one Adam step.
    pub forward_ms: f64,
    pub forward_backward_ms: f64,
    pub forward_backward_autograd_ms: f64,
    pub adam_ms: f64,
    /// Analytic FLOPs of one training step ([`crate::cost::train_step_flops`]).
    pub flops_per_step: f64,
    /// The time `flops_per_step` takes at `peak_gflops`.
    pub floor_ms: f64,
    /// `None` when `label_rows` is 0.
    pub labelling: Option<LabelBench>,
}

/// A benchmark option out of range (`field` names the [`BenchOptions`] field).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("benchmark option `{field}` must be at least 1 (the `mosaud skills bench --{flag}` flag)")]
    Option { field: &'static str, flag: &'static str },
    #[error(transparent)]
    Pretrain(#[from] PretrainError),
}

/// The middle element after sorting (the upper one for an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The fastest of `n` timed calls, in milliseconds.
fn fastest_ms(n: u64, f: &mut dyn FnMut()) -> f64 {
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .min_by(|a, b| a.total_cmp(b))
        .unwrap_or(f64::NAN)
}

/// Times pretraining on `dataset` (default: synthetic kitchen-shaped data with enough distinct
/// chunks for batches without replacement) with the model of `skills`, then labelling.
pub fn run_bench(
    dataset: Option<&Dataset>,
    skills: &SkillsConfig,
    opts: &BenchOptions,
) -> Result<BenchReport, BenchError> {
    for (field, flag, v) in [("steps", "steps", opts.steps), ("batch", "batch", opts.batch as u64)] {
        if v == 0 {
            return Err(BenchError::Option { field, flag });
        }
    }
    let synthetic;
    let ds = match dataset {
        Some(ds) => ds,
        None => {
            let episodes = (opts.batch * 2 / 200 + 2).max(4);
            synthetic = synthetic_dataset(&SyntheticSpec { episodes, episode_len: 280, ..Default::default() });
            &synthetic
        }
    };
    let cfg =
        PretrainConfig { batch_size: opts.batch, val_fraction: 0.0, device: opts.device.clone(), ..Default::default() };
    let mut run = Pretrainer::in_memory(ds, skills, &cfg)?;
    if let Some(c) = &opts.checkpoint {
        run.warm_start(c)?;
    }
    for fused in [true, false] {
        run.set_fused_gru(fused);
        for _ in 0..opts.warmup {
            run.train_step();
        }
    }
    let (mut ms, mut ms_autograd) = (Vec::new(), Vec::new());
    for _ in 0..opts.steps {
        for (fused, out) in [(true, &mut ms), (false, &mut ms_autograd)] {
            run.set_fused_gru(fused);
            let t = Instant::now();
            run.train_step();
            out.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    run.set_fused_gru(true);
    // Phases on one fixed batch of valid chunk starts, spread over the dataset in use.
    let data = ChunkData::new(ds, skills.obs_dim, skills.horizon, run.vae().device());
    let valid = chunk_starts(&segments(ds, &skills.chunks), skills.horizon, false);
    let starts: Vec<usize> =
        valid.iter().step_by((valid.len() / opts.batch).max(1)).take(opts.batch).copied().collect();
    let (obs, actions) = data.gather(&starts);
    let n = opts.steps.min(10);
    let vae = run.vae();
    let forward_ms = fastest_ms(n, &mut || {
        let _ = vae.loss(&obs, &actions);
    });
    let forward_backward_ms = fastest_ms(n, &mut || {
        let _ = vae.loss_backward(&obs, &actions);
    });
    let forward_backward_autograd_ms = fastest_ms(n, &mut || {
        vae.loss(&obs, &actions).loss.backward();
    });
    // The optimiser alone, on a fresh copy of the model with gradients in place.
    let adam_ms = {
        let copy = SkillVae::new(skills, vae.device());
        let mut opt = Adam::new(copy.var_store(), PretrainConfig::default().adam);
        copy.loss(&obs, &actions).loss.backward();
        fastest_ms(n, &mut || opt.step())
    };
    let step_mean_ms = ms.iter().sum::<f64>() / ms.len() as f64;
    let step_median_ms = median(&mut ms);
    let autograd_median_ms = median(&mut ms_autograd);
    let flops_per_step = train_step_flops(skills, opts.batch);
    let labelling = (opts.label_rows > 0).then(|| {
        let episodes = opts.label_rows.div_ceil(280).max(1);
        let ds = synthetic_dataset(&SyntheticSpec { episodes, episode_len: 280, ..Default::default() });
        // Warm-up on a small set first.
        let _ = label_dataset(
            vae,
            &synthetic_dataset(&SyntheticSpec { episodes: 2, episode_len: 280, ..Default::default() }),
        );
        let t = Instant::now();
        let labels = label_dataset(vae, &ds);
        LabelBench { chunks: labels.len(), seconds: t.elapsed().as_secs_f64(), block_size: skills.labels.block_size }
    });
    Ok(BenchReport {
        // Sorted by `median`: the minimum is the best estimate of the uncontended cost.
        step_min_ms: ms[0],
        step_median_ms,
        step_mean_ms,
        autograd_min_ms: ms_autograd[0],
        autograd_median_ms,
        forward_ms,
        forward_backward_ms,
        forward_backward_autograd_ms,
        adam_ms,
        flops_per_step,
        floor_ms: flops_per_step / (opts.peak_gflops * 1e9) * 1e3,
        labelling,
    })
}
