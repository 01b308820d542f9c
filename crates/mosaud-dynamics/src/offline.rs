//! Offline pretraining of D on the skill-labelled chunks (s₀, ã, s_H) of the dataset: the
//! paper's "trained at the same time" as the skill VAE (`reference-algorithm.md` §10.1 first
//! row), which the reference code does not do (it trains D online only, §7.2 step 9).
//!
//! Supervised regression with the online loss (§5.4) and the online optimiser:
//! - a validation set of **whole episodes** ([`split_by_episode`]): chunks of one demo are
//!   strongly correlated, so holding out single chunks would measure memorisation;
//! - minibatches from this crate's own seeded Xoshiro stream, not torch's, so the draw does
//!   not depend on how much dropout noise was taken (dropout stays torch's, as online);
//! - validation MSE before the first step and every `eval_every` steps, early stopping after
//!   `patience` measurements without a new best, and the best state (weights and Adam)
//!   restored at the end;
//! - the copy-state baseline (ŝ_H = s₀) on the same validation set, the number D has to beat.

use crate::config::{InvalidDynamicsConfig, OfflinePretrainConfig};
use crate::model::{ResidualDynamics, mean};
use crate::state_groups::group_means;
use mosaud_core::rng::{RandomStream, Xoshiro256};
use mosaud_core::seed::derive_seed;
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::{SkillBatch, SkillDynamics};
use serde::Serialize;
use std::path::Path;
use tch::{Kind, Tensor};

/// Why offline pretraining cannot run on the given data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OfflineError {
    #[error(
        "the labelled chunks come from {episodes} episode(s); holding whole episodes out for validation needs at least 2"
    )]
    TooFewEpisodes { episodes: usize },
    #[error("{chunks} chunks but {labels} episode labels: give one episode index per chunk")]
    EpisodeCount { chunks: usize, labels: usize },
    #[error("the {set} set is empty")]
    Empty { set: &'static str },
    #[error("the {set} set: {detail}")]
    Shape { set: &'static str, detail: String },
    #[error("the validation set gives a non-finite MSE ({mse}) before training: the data holds NaN or inf")]
    NonFinite { mse: f64 },
    #[error(
        "`{quantity}` is {value} at step {step}: the dynamics pretraining diverged and was stopped (nothing was saved). Fix: lower `dynamics.adam.lr`"
    )]
    Diverged { quantity: &'static str, value: f64, step: usize },
    #[error(transparent)]
    Config(#[from] InvalidDynamicsConfig),
}

/// Splits chunks into training and validation by episode: `episode_of_each_chunk[i]` is the
/// episode (any id) of chunk i. The distinct episodes are shuffled with a stream seeded from
/// `seed`, and the first `round(val_fraction · episodes)` of them, at least 1 and at most
/// all but one, are held out. Returns the chunk indices of each side, ascending; the same
/// input and seed always give the same split. Fails with fewer than two episodes.
pub fn split_by_episode(
    episode_of_each_chunk: &[usize],
    val_fraction: f64,
    seed: u64,
) -> Result<(Vec<usize>, Vec<usize>), OfflineError> {
    let mut episodes: Vec<usize> = episode_of_each_chunk.to_vec();
    episodes.sort_unstable();
    episodes.dedup();
    let n = episodes.len();
    if n < 2 {
        return Err(OfflineError::TooFewEpisodes { episodes: n });
    }
    let mut rng = Xoshiro256::seed_from_u64(derive_seed(seed, "dynamics/pretrain/split"));
    for i in (1..n).rev() {
        episodes.swap(i, rng.below(i + 1));
    }
    let n_val = ((val_fraction * n as f64).round() as usize).clamp(1, n - 1);
    let mut held: Vec<usize> = episodes[..n_val].to_vec();
    held.sort_unstable();
    let (mut train, mut val) = (Vec::new(), Vec::new());
    for (i, e) in episode_of_each_chunk.iter().enumerate() {
        if held.binary_search(e).is_ok() { val.push(i) } else { train.push(i) }
    }
    Ok((train, val))
}

/// [`split_by_episode`] applied to a labelled batch: `(train, val)` batches of its rows.
pub fn split_batch(
    chunks: &SkillBatch,
    episode_of_each_chunk: &[usize],
    val_fraction: f64,
    seed: u64,
) -> Result<(SkillBatch, SkillBatch), OfflineError> {
    if chunks.len() != episode_of_each_chunk.len() {
        return Err(OfflineError::EpisodeCount { chunks: chunks.len(), labels: episode_of_each_chunk.len() });
    }
    let (train, val) = split_by_episode(episode_of_each_chunk, val_fraction, seed)?;
    let rows = |idx: &[usize]| {
        let idx: Vec<i64> = idx.iter().map(|&i| i as i64).collect();
        chunks.select_rows(&Tensor::from_slice(&idx).to_device(chunks.obs.device()))
    };
    Ok((rows(&train), rows(&val)))
}

/// One validation measurement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalPoint {
    /// Adam steps done when it was taken (0: before training).
    pub step: usize,
    /// Mean `training/dynamics_loss` (with dropout) of the steps since the previous
    /// measurement; NaN at step 0.
    pub train_loss: f64,
    /// MSE of D on the validation set, eval mode, mean over rows and dims.
    pub val_mse: f64,
    /// The best `val_mse` so far, this one included.
    pub best_val_mse: f64,
    /// Whether this measurement is a new best (step 0 is).
    pub improved: bool,
    /// The validation MSE per kitchen state group ([`crate::state_groups`]); empty unless
    /// the observation is the kitchen's 30-d one.
    pub groups: Vec<(&'static str, f64)>,
}

/// What a pretraining run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OfflineReport {
    /// Every measurement, in order.
    pub history: Vec<EvalPoint>,
    /// Adam steps run (the returned model holds the state of `best_step`).
    pub steps: usize,
    pub best_step: usize,
    pub best_val_mse: f64,
    /// Validation MSE of the untrained model.
    pub initial_val_mse: f64,
    /// Validation MSE of ŝ_H = s₀.
    pub copy_baseline_mse: f64,
    /// The copy-state baseline per kitchen state group (empty unless 30-d).
    pub copy_baseline_groups: Vec<(&'static str, f64)>,
    /// Stopped by `patience` before `max_steps`.
    pub stopped_early: bool,
    pub train_rows: usize,
    pub val_rows: usize,
}

/// Draws minibatches without replacement within a batch: a partial Fisher–Yates shuffle of a
/// kept permutation, so each draw is a uniform k-subset whatever the previous draws were.
struct BatchSampler {
    perm: Vec<usize>,
    rng: Xoshiro256,
}

impl BatchSampler {
    fn new(n: usize, seed: u64) -> Self {
        Self { perm: (0..n).collect(), rng: Xoshiro256::seed_from_u64(seed) }
    }

    fn draw(&mut self, k: usize) -> Vec<i64> {
        let n = self.perm.len();
        for i in 0..k {
            let j = i + self.rng.below(n - i);
            self.perm.swap(i, j);
        }
        self.perm[..k].iter().map(|&i| i as i64).collect()
    }
}

fn check_set(model: &ResidualDynamics, set: &SkillBatch, name: &'static str) -> Result<(), OfflineError> {
    let c = model.config();
    set.check(c.obs_dim, c.skill_dim).map_err(|detail| OfflineError::Shape { set: name, detail })?;
    if set.is_empty() { Err(OfflineError::Empty { set: name }) } else { Ok(()) }
}

fn kitchen_groups(per_dim: &[f64]) -> Vec<(&'static str, f64)> {
    if per_dim.len() == mosaud_core::kitchen_dims::AGENT_OBS_DIM { group_means(per_dim) } else { Vec::new() }
}

/// Pretrains `model` on `train`, validating on `val` (labelled chunks: `obs` = s₀, `skills`
/// = ã in tanh space, `next_obs` = s_H; rewards and masks are ignored), with `cfg`. Each
/// step is one [`SkillDynamics::update`] on `batch_size` rows (all rows if fewer). `on_eval`
/// sees every measurement as it is taken (for logs). On return the model holds the state
/// (weights and optimiser) of the best measurement.
pub fn pretrain_offline(
    model: &mut ResidualDynamics,
    train: &SkillBatch,
    val: &SkillBatch,
    cfg: &OfflinePretrainConfig,
    on_eval: &mut dyn FnMut(&EvalPoint),
) -> Result<OfflineReport, OfflineError> {
    cfg.validate()?;
    check_set(model, train, "training")?;
    check_set(model, val, "validation")?;
    let copy_per_dim = tch::no_grad(|| {
        let d =
            (&val.obs - &val.next_obs).to_kind(Kind::Double).square().mean_dim([0i64].as_slice(), false, Kind::Double);
        Vec::<f64>::try_from(d.to_device(tch::Device::Cpu)).expect("f64 vector")
    });
    let measure = |model: &ResidualDynamics| {
        let per_dim = model.squared_error_per_dim(val);
        (mean(&per_dim), kitchen_groups(&per_dim))
    };
    let snapshot = |model: &ResidualDynamics| -> Vec<(String, Tensor)> {
        model.state_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect()
    };

    let (initial, groups) = measure(model);
    if !initial.is_finite() {
        return Err(OfflineError::NonFinite { mse: initial });
    }
    let first =
        EvalPoint { step: 0, train_loss: f64::NAN, val_mse: initial, best_val_mse: initial, improved: true, groups };
    on_eval(&first);
    let mut history = vec![first];
    let (mut best, mut best_step, mut best_state) = (initial, 0, snapshot(model));
    let (mut since_best, mut stopped_early, mut steps) = (0, false, 0);
    let (mut loss_sum, mut loss_n) = (0.0, 0usize);
    let mut sampler = BatchSampler::new(train.len(), derive_seed(cfg.seed, "dynamics/pretrain/batches"));
    let k = cfg.batch_size.min(train.len());
    let device = train.obs.device();
    while steps < cfg.max_steps {
        let idx = Tensor::from_slice(&sampler.draw(k)).to_device(device);
        let m = model.update(&train.select_rows(&idx));
        steps += 1;
        let loss = m.get("training/dynamics_loss").unwrap_or(f64::NAN);
        if !loss.is_finite() {
            return Err(OfflineError::Diverged { quantity: "training/dynamics_loss", value: loss, step: steps });
        }
        loss_sum += loss;
        loss_n += 1;
        if steps % cfg.eval_every != 0 && steps != cfg.max_steps {
            continue;
        }
        let (val_mse, groups) = measure(model);
        if !val_mse.is_finite() {
            return Err(OfflineError::Diverged { quantity: "validation/dynamics_mse", value: val_mse, step: steps });
        }
        // NaN never counts as an improvement (the comparison is false).
        let improved = val_mse < best;
        if improved {
            (best, best_step, best_state, since_best) = (val_mse, steps, snapshot(model), 0);
        } else {
            since_best += 1;
        }
        let train_loss = loss_sum / loss_n as f64;
        (loss_sum, loss_n) = (0.0, 0);
        let point = EvalPoint { step: steps, train_loss, val_mse, best_val_mse: best, improved, groups };
        on_eval(&point);
        history.push(point);
        if since_best >= cfg.patience && steps < cfg.max_steps {
            stopped_early = true;
            break;
        }
    }
    model
        .load_state(&mut StateReader::new(Path::new("<best pretraining state>"), best_state))
        .expect("the snapshot has the model's own names and shapes");
    Ok(OfflineReport {
        history,
        steps,
        best_step,
        best_val_mse: best,
        initial_val_mse: initial,
        copy_baseline_mse: mean(&copy_per_dim),
        copy_baseline_groups: kitchen_groups(&copy_per_dim),
        stopped_early,
        train_rows: train.len(),
        val_rows: val.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_holds_out_whole_episodes_deterministically() {
        // 20 episodes of 1–5 chunks each.
        let eps: Vec<usize> = (0..20).flat_map(|e| std::iter::repeat_n(e * 7, 1 + e % 5)).collect();
        let (train, val) = split_by_episode(&eps, 0.1, 3).unwrap();
        assert_eq!(split_by_episode(&eps, 0.1, 3).unwrap(), (train.clone(), val.clone()));
        assert_eq!(train.len() + val.len(), eps.len());
        let held: std::collections::BTreeSet<usize> = val.iter().map(|&i| eps[i]).collect();
        assert_eq!(held.len(), 2, "round(0.1 · 20) episodes");
        assert!(train.iter().all(|&i| !held.contains(&eps[i])), "an episode is on both sides");
        assert!(train.windows(2).all(|w| w[0] < w[1]) && val.windows(2).all(|w| w[0] < w[1]));
        let other: Vec<_> = (0..8).map(|s| split_by_episode(&eps, 0.1, s).unwrap().1).collect();
        assert!(other.iter().any(|v| *v != val), "the seed changes the split");
        // At least one episode, at most all but one.
        assert_eq!(split_by_episode(&[4, 4, 9], 0.01, 1).unwrap().1.len().min(1), 1);
        let (t, _) = split_by_episode(&[4, 4, 9], 0.99, 1).unwrap();
        assert!(!t.is_empty());
        assert_eq!(split_by_episode(&[2, 2, 2], 0.1, 1), Err(OfflineError::TooFewEpisodes { episodes: 1 }));
    }

    #[test]
    fn sampler_draws_distinct_rows() {
        let mut s = BatchSampler::new(10, 5);
        for _ in 0..50 {
            let mut d = s.draw(10);
            d.sort_unstable();
            assert_eq!(d, (0..10).collect::<Vec<i64>>());
        }
        let (a, b) = (BatchSampler::new(100, 1).draw(8), BatchSampler::new(100, 1).draw(8));
        assert_eq!(a, b);
    }
}
