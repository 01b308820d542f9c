//! The batches of one SAC round (`reference-algorithm.md` §7.2 step 5): online rows from the
//! replay and offline rows from the labelled chunks, drawn uniformly with replacement, then
//! interleaved (offline on even rows, online on odd) and cut into `utd` minibatches.

use mosaud_base::rng::{RandomStream, SplitMix64};
use mosaud_base::seed::derive_seed;
use mosaud_core::SkillBatch;
use tch::Tensor;

/// The row sampler of one skill step: a stream that depends only on the run's seed and the
/// skill step, so a resumed run draws the same rows.
pub fn step_sampler(seed: u64, skill_step: u64) -> SplitMix64 {
    SplitMix64::from_state(derive_seed(seed, "online/batches") ^ skill_step.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// `n` indices uniform in `0..len`, with replacement (as the reference's buffers sample).
pub fn uniform_indices(rng: &mut SplitMix64, len: usize, n: usize) -> Vec<i64> {
    assert!(len > 0, "uniform_indices: nothing to sample from");
    (0..n).map(|_| rng.below(len) as i64).collect()
}

/// Rows `idx` of a batch held whole (the offline labelled chunks).
pub fn gather(all: &SkillBatch, idx: &[i64]) -> SkillBatch {
    all.select_rows(&Tensor::from_slice(idx).to_device(all.obs.device()))
}

/// Offline rows on even indices and online rows on odd ones (equal lengths).
pub fn interleave(offline: &SkillBatch, online: &SkillBatch) -> SkillBatch {
    assert_eq!(offline.len(), online.len(), "interleave: the halves differ in length");
    let zip = |a: &Tensor, b: &Tensor| {
        let mut shape = a.size();
        shape[0] *= 2;
        Tensor::stack(&[a, b], 1).reshape(shape.as_slice())
    };
    SkillBatch {
        obs: zip(&offline.obs, &online.obs),
        skills: zip(&offline.skills, &online.skills),
        rewards: zip(&offline.rewards, &online.rewards),
        masks: zip(&offline.masks, &online.masks),
        next_obs: zip(&offline.next_obs, &online.next_obs),
    }
}

/// `n` consecutive minibatches of equal size (views).
pub fn minibatches(batch: &SkillBatch, n: usize) -> Vec<SkillBatch> {
    let size = batch.len() / n;
    assert_eq!(size * n, batch.len(), "minibatches: {} rows do not split into {n}", batch.len());
    (0..n).map(|i| batch.slice(i * size, size)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    fn batch(values: &[f32]) -> SkillBatch {
        let n = values.len() as i64;
        let r = Tensor::from_slice(values);
        SkillBatch {
            obs: r.unsqueeze(1).repeat([1, 3]),
            skills: r.unsqueeze(1).repeat([1, 2]),
            rewards: r.shallow_clone(),
            masks: Tensor::ones([n], (Kind::Float, Device::Cpu)),
            next_obs: r.unsqueeze(1).repeat([1, 3]),
        }
    }

    #[test]
    fn offline_on_even_rows_online_on_odd_then_minibatches() {
        let b = interleave(&batch(&[0.0, 2.0, 4.0, 6.0]), &batch(&[1.0, 3.0, 5.0, 7.0]));
        let r: Vec<f32> = Vec::try_from(&b.rewards).unwrap();
        assert_eq!(r, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        assert_eq!(b.obs.double_value(&[3, 2]), 3.0);
        let m = minibatches(&b, 2);
        assert_eq!(m[1].rewards.double_value(&[0]), 4.0);
        // Each minibatch is half offline, half online.
        assert_eq!(m[0].len(), 4);
    }

    #[test]
    fn the_sampler_repeats_per_step() {
        let a = uniform_indices(&mut step_sampler(1, 10), 100, 8);
        assert_eq!(a, uniform_indices(&mut step_sampler(1, 10), 100, 8));
        assert_ne!(a, uniform_indices(&mut step_sampler(1, 11), 100, 8));
        assert!(a.iter().all(|&i| (0..100).contains(&i)));
    }
}
