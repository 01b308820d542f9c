//! # mosaud-explore
//!
//! The optimistic reward of SUPE/ExPLORe (`reference-algorithm.md` §4, §5.3, §7.2 steps 5–7,
//! §8): a learned reward r̂ and mask m̂, an RND novelty bonus b, and the relabelling of the
//! SAC batches with r̂ + 8·b.
//!
//! - [`config`]: [`ExploreConfig`] (`[explore]`), every number a key, reference defaults.
//! - [`reward_mask`]: [`RewardMaskModel`], r̂ and m̂ as two separate networks and optimisers;
//!   implements [`mosaud_core::RewardModel`].
//! - [`rnd`]: [`Rnd`], predictor f and frozen target g; implements
//!   [`mosaud_core::NoveltyBonus`].
//! - [`relabel`]: [`relabel_offline`] (offline half: r̂ + coef·b, soft mask) and
//!   [`add_bonus_online`] (online half: R + coef·b).
//! - [`net`]: the `[s ‖ ã] → MLP` shape all four networks share.
//!
//! [`Explore`] is the composition the online loop holds: `Optimism<RewardMaskModel, Rnd>`
//! with the coefficient from the config.
//!
//! **Contract.** Inputs are `s [B,S]` (S = 30) and `skill [B,Z]` (Z = 8) in **tanh space**;
//! every query returns `[B]` without gradients. The bonus goes only into SAC batches: r̂ and
//! m̂ learn from bonus-free online rewards and masks, and RND from the newest transition's
//! `(s, ã)`. Both models implement [`mosaud_core::Checkpointable`] (weights, the RND target
//! included, and Adam states), so a resumed run continues bit for bit.

pub mod config;
pub mod net;
pub mod relabel;
pub mod reward_mask;
pub mod rnd;

pub use config::{ExploreConfig, InvalidExploreConfig, RelabelType};
pub use relabel::{add_bonus_online, relabel_offline, relabel_offline_with_metrics};
pub use reward_mask::{RewardMaskModel, RmBatchSize, RmLosses};
pub use rnd::Rnd;

use mosaud_core::Optimism;
use tch::Device;

/// r̂/m̂ and RND composed as r̂ + coef·b.
pub type Explore = Optimism<RewardMaskModel, Rnd>;

/// Fresh models for `config` (r̂, m̂, then RND's predictor and target, in that order from
/// torch's RNG), coefficient `config.bonus_coef`. Validates the config first.
pub fn build(config: &ExploreConfig, device: Device) -> Result<Explore, InvalidExploreConfig> {
    config.validate()?;
    Ok(Optimism {
        reward: RewardMaskModel::new(config, device),
        novelty: Rnd::new(config, device),
        bonus_coef: config.bonus_coef,
    })
}
