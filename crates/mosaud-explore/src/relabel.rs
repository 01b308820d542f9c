//! The rewards and masks a SAC batch is trained on (`reference-algorithm.md` §7.2 step 5,
//! §8):
//!
//! | part    | reward                                   | mask               |
//! |---------|------------------------------------------|--------------------|
//! | offline | r̂(s, ã) + coef · b(s, ã)                 | sigmoid(m̂(s, ã))   |
//! | online  | R + coef · b(s, ã)                       | the stored mask    |
//!
//! with coef = 8 and b the unscaled novelty. Both functions return **new** batches and
//! leave their input untouched (new reward and mask tensors; observations, skills and next
//! observations are shared, not copied), and run without gradients.
//!
//! **The bonus never reaches the RM targets:** the reward and mask models learn only from
//! the online batch as sampled from replay (the input of [`add_bonus_online`], not its
//! output), see [`crate::RewardMaskModel::update_round`]. Nor is the bonus part of r̂, so a
//! planner that scores skills with r̂ sees no bonus.

use crate::config::{ExploreConfig, RelabelType};
use mosaud_core::{Metrics, OptimisticReward, SkillBatch};
use tch::Tensor;

fn with_rewards_masks(batch: &SkillBatch, rewards: Tensor, masks: Tensor) -> SkillBatch {
    SkillBatch {
        obs: batch.obs.shallow_clone(),
        skills: batch.skills.shallow_clone(),
        rewards,
        masks,
        next_obs: batch.next_obs.shallow_clone(),
    }
}

/// coef · b(s, ã), `[B]`.
fn scaled_bonus(batch: &SkillBatch, optimism: &dyn OptimisticReward) -> Tensor {
    optimism.novelty_bonus().novelty(&batch.obs, &batch.skills) * optimism.bonus_coef()
}

/// The relabelled batch and the bonus added to it (when one was).
fn relabel(
    batch: &SkillBatch,
    optimism: &dyn OptimisticReward,
    config: &ExploreConfig,
) -> (SkillBatch, Option<Tensor>) {
    tch::no_grad(|| {
        let (rewards, masks) = match config.offline_relabel_type {
            RelabelType::Pred => {
                let rm = optimism.reward_model();
                (rm.reward(&batch.obs, &batch.skills), rm.mask(&batch.obs, &batch.skills))
            }
            RelabelType::Gt => (batch.rewards.copy(), batch.masks.copy()),
        };
        if !config.use_rnd_offline {
            return (with_rewards_masks(batch, rewards, masks), None);
        }
        let bonus = scaled_bonus(batch, optimism);
        (with_rewards_masks(batch, rewards + &bonus, masks), Some(bonus))
    })
}

/// The offline half of a SAC batch (labelled chunks `obs [B,S]`, `skills [B,Z]` in tanh
/// space): with `offline_relabel_type = "pred"`, rewards ← r̂(s, ã) and masks ←
/// sigmoid(m̂(s, ã)) (soft, not thresholded); with `"gt"` the chunks' own. Then, if
/// `use_rnd_offline`, rewards += coef · b(s, ã).
pub fn relabel_offline(batch: &SkillBatch, optimism: &dyn OptimisticReward, config: &ExploreConfig) -> SkillBatch {
    relabel(batch, optimism, config).0
}

/// [`relabel_offline`] plus diagnostics of the relabelled half: `training/offline_reward`
/// (mean reward fed to SAC), `training/offline_mask` (mean mask), and the scaled bonus
/// coef · b as `training/offline_bonus_{mean,std,max,min}` (the reference's `rnd/` stats;
/// absent without `use_rnd_offline`).
pub fn relabel_offline_with_metrics(
    batch: &SkillBatch,
    optimism: &dyn OptimisticReward,
    config: &ExploreConfig,
) -> (SkillBatch, Metrics) {
    let (out, bonus) = relabel(batch, optimism, config);
    let mut m = Metrics::new();
    m.insert("training/offline_reward", out.rewards.mean(tch::Kind::Float).double_value(&[]));
    m.insert("training/offline_mask", out.masks.mean(tch::Kind::Float).double_value(&[]));
    if let Some(b) = bonus {
        m.insert("training/offline_bonus_mean", b.mean(tch::Kind::Float).double_value(&[]));
        // Population std, as jnp.std.
        m.insert("training/offline_bonus_std", b.std(false).double_value(&[]));
        m.insert("training/offline_bonus_max", b.max().double_value(&[]));
        m.insert("training/offline_bonus_min", b.min().double_value(&[]));
    }
    (out, m)
}

/// The online half of a SAC batch: rewards + coef · b(s, ã) if `use_rnd_online`, masks as
/// stored. The input stays bonus-free: keep it for [`crate::RewardMaskModel::update_round`].
pub fn add_bonus_online(batch: &SkillBatch, optimism: &dyn OptimisticReward, config: &ExploreConfig) -> SkillBatch {
    tch::no_grad(|| {
        let rewards =
            if config.use_rnd_online { &batch.rewards + scaled_bonus(batch, optimism) } else { batch.rewards.copy() };
        with_rewards_masks(batch, rewards, batch.masks.copy())
    })
}
