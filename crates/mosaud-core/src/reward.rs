//! The optimistic reward (ExPLORe/SUPE) as two swappable parts: a learned reward-and-mask
//! model and a novelty bonus, composed by [`OptimisticReward`].

use crate::types::SkillBatch;
use mosaud_base::metrics::Metrics;
use tch::Tensor;

/// Reward model r̂ and mask model m̂ over `(s [B,S], skill [B,Z] tanh space)`.
///
/// Queries return `[B]`, run without gradients, and are deterministic.
pub trait RewardModel {
    /// r̂(s, ã): predicted skill reward (the H-step discounted sum).
    fn reward(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    /// m̂(s, ã) in `[0, 1]`: predicted probability that the transition is not terminal.
    fn mask(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    /// One reward- and mask-model step on ground-truth (bonus-free) rewards and masks.
    fn update(&mut self, batch: &SkillBatch) -> Metrics;
}

/// A novelty bonus b(s, ã) ≥ 0 over `(s [B,S], skill [B,Z] tanh space)`, unscaled (RND: the
/// mean squared error of a predictor against a frozen random network).
pub trait NoveltyBonus {
    /// `[B]`, without gradients, deterministic.
    fn novelty(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    /// One step of the novelty model on the batch's `(obs, skills)`.
    fn update(&mut self, batch: &SkillBatch) -> Metrics;
}

/// The composition the online phase relabels with: r̂ + coef · b.
///
/// Either part can be swapped alone (a different bonus, a different reward model); the
/// coefficient is 8.0 in the reference.
pub trait OptimisticReward {
    fn reward_model(&self) -> &dyn RewardModel;
    fn novelty_bonus(&self) -> &dyn NoveltyBonus;
    /// Scale of the bonus added to rewards.
    fn bonus_coef(&self) -> f64;

    /// r̂ + coef · b, the reward used to relabel offline data. `[B]`.
    fn optimistic(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.reward_model().reward(s, skill) + self.novelty_bonus().novelty(s, skill) * self.bonus_coef()
    }
}

/// The plain composition of a reward model and a bonus.
pub struct Optimism<R, N> {
    pub reward: R,
    pub novelty: N,
    pub bonus_coef: f64,
}

impl<R: RewardModel, N: NoveltyBonus> OptimisticReward for Optimism<R, N> {
    fn reward_model(&self) -> &dyn RewardModel {
        &self.reward
    }
    fn novelty_bonus(&self) -> &dyn NoveltyBonus {
        &self.novelty
    }
    fn bonus_coef(&self) -> f64 {
        self.bonus_coef
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct ConstReward(f64);
    impl RewardModel for ConstReward {
        fn reward(&self, s: &Tensor, _: &Tensor) -> Tensor {
            s.select(1, 0).zeros_like() + self.0
        }
        fn mask(&self, s: &Tensor, _: &Tensor) -> Tensor {
            s.select(1, 0).ones_like()
        }
        fn update(&mut self, _: &SkillBatch) -> Metrics {
            Metrics::new()
        }
    }
    struct NormBonus;
    impl NoveltyBonus for NormBonus {
        fn novelty(&self, _: &Tensor, skill: &Tensor) -> Tensor {
            skill.square().sum_dim_intlist(1, false, tch::Kind::Float)
        }
        fn update(&mut self, _: &SkillBatch) -> Metrics {
            Metrics::new()
        }
    }

    #[test]
    fn optimistic_is_reward_plus_scaled_bonus() {
        let o = Optimism { reward: ConstReward(0.5), novelty: NormBonus, bonus_coef: 8.0 };
        let s = Tensor::zeros([2, 3], (tch::Kind::Float, tch::Device::Cpu));
        let z = Tensor::from_slice(&[0.5f32, 0.0, 0.0, 0.25]).view([2, 2]);
        let got: Vec<f32> = Vec::try_from(o.optimistic(&s, &z)).unwrap();
        assert_eq!(got, [0.5 + 8.0 * 0.25, 0.5 + 8.0 * 0.0625]);
    }
}
