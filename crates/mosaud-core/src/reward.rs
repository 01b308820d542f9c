//! The optimistic reward contract (ExPLORe/SUPE): a learned reward, a learned mask and a
//! novelty bonus.

use crate::metrics::Metrics;
use crate::types::SkillBatch;
use tch::Tensor;

/// Reward model r̂, mask model m̂ and novelty b over `(s [B,S], skill [B,Z] tanh space)`.
///
/// All query methods return `[B]`, run without gradients, and are deterministic.
pub trait OptimisticReward {
    /// r̂(s, ã): predicted skill reward (the H-step discounted sum).
    fn reward(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    /// m̂(s, ã) in `[0, 1]`: predicted probability that the transition is not terminal.
    fn mask(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    /// b(s, ã) ≥ 0: unscaled novelty (RND: mean squared feature error).
    fn novelty(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    /// Scale of the bonus added to rewards (8.0 in the reference).
    fn bonus_coef(&self) -> f64;

    /// r̂ + coef · b, the reward used to relabel offline data.
    fn optimistic(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.reward(s, skill) + self.novelty(s, skill) * self.bonus_coef()
    }

    /// One reward- and mask-model step on ground-truth (bonus-free) rewards and masks.
    fn update_reward(&mut self, batch: &SkillBatch) -> Metrics;
    /// One novelty-model step on the batch's `(obs, skills)`.
    fn update_novelty(&mut self, batch: &SkillBatch) -> Metrics;
}
