//! The reward model r̂ and the mask model m̂ (SUPE's `RM`, `reference-algorithm.md` §4,
//! §5.3, §7.2 step 6).
//!
//! Two fully separate networks `[s ‖ ã] (S+Z) → hidden… (ReLU after each, the last
//! included) → Dense(1)`, each with its own Adam. r̂ regresses the online skill reward R
//! (MSE), m̂ the online mask (BCE with logits); `mask` returns sigmoid(m̂), a soft
//! probability. Both learn from **bonus-free** online data only: the RND bonus is never
//! part of their targets (see [`RewardMaskModel::update_round`]).

use crate::config::ExploreConfig;
use crate::net::StateActionNet;
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::{CheckpointError, Metrics, RewardModel, SkillBatch};
use mosaud_nn::Adam;
use tch::{Device, Kind, Reduction, Tensor};

/// An RM update got an online batch of the wrong size.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "RM update: the online batch has {got} rows, but `explore.rm_slices` × `explore.rm_slice_size` = {slices} × {slice_size} = {}; make the online half of a SAC round equal to it",
    slices * slice_size
)]
pub struct RmBatchSize {
    pub got: usize,
    pub slices: usize,
    pub slice_size: usize,
}

/// r̂ and m̂ with their optimisers. Parameters are named `reward.l{i}.weight` / `.bias` and
/// `mask.l{i}.weight` / `.bias`.
#[derive(Debug)]
pub struct RewardMaskModel {
    config: ExploreConfig,
    reward: StateActionNet,
    mask: StateActionNet,
    reward_adam: Adam,
    mask_adam: Adam,
}

/// The two losses of a batch, 0-d, with gradients.
#[derive(Debug)]
pub struct RmLosses {
    /// mean over B of (r̂(s, ã) − reward)².
    pub reward: Tensor,
    /// mean over B of BCE-with-logits(m̂(s, ã), mask) (soft targets allowed).
    pub mask: Tensor,
}

impl RewardMaskModel {
    /// Fresh networks (r̂ drawn first, then m̂, from torch's RNG). The config must have passed
    /// [`ExploreConfig::validate`].
    pub fn new(config: &ExploreConfig, device: Device) -> Self {
        let input = (config.obs_dim + config.skill_dim) as i64;
        let precision = config.precision().resolve(device, "explore.precision");
        let reward = StateActionNet::new("reward", input, &config.reward_hidden, 1, device).with_precision(precision);
        let mask = StateActionNet::new("mask", input, &config.mask_hidden, 1, device).with_precision(precision);
        let reward_adam = Adam::new(reward.var_store(), config.reward_adam.clone());
        let mask_adam = Adam::new(mask.var_store(), config.mask_adam.clone());
        Self { config: config.clone(), reward, mask, reward_adam, mask_adam }
    }

    pub fn config(&self) -> &ExploreConfig {
        &self.config
    }

    /// r̂(s, ã) `[B]`, with gradients.
    pub fn reward_t(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.reward.forward(s, skill).squeeze_dim(-1)
    }

    /// The logit of m̂(s, ã) `[B]`, with gradients.
    pub fn mask_logit(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.mask.forward(s, skill).squeeze_dim(-1)
    }

    /// Both losses on `batch.rewards` and `batch.masks` (`[B]` each), with gradients.
    pub fn losses(&self, batch: &SkillBatch) -> RmLosses {
        if let Err(e) = batch.check(self.config.obs_dim, self.config.skill_dim) {
            panic!("RewardMaskModel: {e}");
        }
        let r = self.reward_t(&batch.obs, &batch.skills);
        let reward = (r - &batch.rewards).square().mean(Kind::Float);
        let logit = self.mask_logit(&batch.obs, &batch.skills);
        let mask = logit.binary_cross_entropy_with_logits::<Tensor>(&batch.masks, None, None, Reduction::Mean);
        RmLosses { reward, mask }
    }

    /// The reference's RM update (§7.2 step 6): `online` is the last SAC round's online batch
    /// **without the bonus** (the one sampled from replay; [`crate::add_bonus_online`] returns
    /// a new batch and leaves its input untouched, so the caller still holds it). It must have
    /// `rm_slices × rm_slice_size` rows (2,560); it is cut into `rm_slices` sequential slices
    /// of `rm_slice_size` (20 × 128) and each slice gets one r̂ step and one m̂ step. Returns
    /// the last slice's losses (as the reference logs), measured before that slice's step.
    ///
    /// The reference subtracts the bonus back out, `(R + 8b) − 8b`, which can differ from R in
    /// the last bit; taking the untouched batch uses R exactly.
    pub fn update_round(&mut self, online: &SkillBatch) -> Result<Metrics, RmBatchSize> {
        let (slices, slice_size) = (self.config.rm_slices, self.config.rm_slice_size);
        if online.len() != slices * slice_size {
            return Err(RmBatchSize { got: online.len(), slices, slice_size });
        }
        let mut last = None;
        for i in 0..slices {
            last = Some(self.step(&online.slice(i * slice_size, slice_size)));
        }
        Ok(last.map_or_else(Metrics::new, Self::metrics))
    }

    /// One r̂ step then one m̂ step; the losses before the steps, detached (not read back, so
    /// a round on a GPU does not wait for each slice).
    fn step(&mut self, batch: &SkillBatch) -> RmLosses {
        let l = self.losses(batch);
        self.reward_adam.backward_step(&l.reward);
        self.mask_adam.backward_step(&l.mask);
        RmLosses { reward: l.reward.detach(), mask: l.mask.detach() }
    }

    fn metrics(l: RmLosses) -> Metrics {
        let mut m = Metrics::new();
        m.insert("training/reward_loss", l.reward.double_value(&[]));
        m.insert("training/mask_loss", l.mask.double_value(&[]));
        m
    }

    /// The parameters of both networks by name, sorted (handles to the live tensors).
    pub fn parameters(&self) -> Vec<(String, Tensor)> {
        let mut v = self.reward.parameters();
        v.extend(self.mask.parameters());
        v
    }

    /// Adam steps taken by r̂'s and m̂'s optimisers.
    pub fn step_counts(&self) -> (u64, u64) {
        (self.reward_adam.step_count(), self.mask_adam.step_count())
    }
}

impl RewardModel for RewardMaskModel {
    /// r̂(s, ã) `[B]` for `s [B,S]`, `skill [B,Z]` (tanh space), without gradients.
    fn reward(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        tch::no_grad(|| self.reward_t(s, skill))
    }

    /// sigmoid(m̂(s, ã)) `[B]` in (0, 1), not thresholded, without gradients.
    fn mask(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        tch::no_grad(|| self.mask_logit(s, skill).sigmoid())
    }

    /// One r̂ step (MSE to `batch.rewards`) then one m̂ step (BCE with logits to
    /// `batch.masks`) on the whole batch, which must be bonus-free. Metrics
    /// `training/reward_loss`, `training/mask_loss`: the losses before the step.
    fn update(&mut self, batch: &SkillBatch) -> Metrics {
        let l = self.step(batch);
        Self::metrics(l)
    }
}

/// Weights of both nets under their names and each optimiser's state under `reward_adam.` /
/// `mask_adam.`.
impl Checkpointable for RewardMaskModel {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = self.parameters();
        for (prefix, adam) in [("reward_adam.", &self.reward_adam), ("mask_adam.", &self.mask_adam)] {
            out.extend(adam.state_tensors().into_iter().map(|(n, t)| (format!("{prefix}{n}"), t)));
        }
        out
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        reader.check_all(&self.state_tensors())?;
        let mut params = self.parameters();
        let mut pairs: Vec<(&str, &mut Tensor)> = params.iter_mut().map(|(n, t)| (n.as_str(), t)).collect();
        reader.copy_all(&mut pairs)?;
        reader.scoped("reward_adam.", |r| self.reward_adam.load_state(r))?;
        reader.scoped("mask_adam.", |r| self.mask_adam.load_state(r))
    }
}
