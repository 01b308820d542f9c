//! Synthetic kitchen-shaped datasets for tests and benchmarks (no files needed).
//!
//! Each episode follows a hidden "skill" code that changes every `code_len` steps; actions
//! are a smooth function of the robot state and the current code plus Gaussian noise, and
//! the state leakily integrates the actions. So actions are predictable from (state, latent), which
//! is what the VAE must discover, and chunks near a code switch are harder.

use mosaud_core::rng::{RandomStream, Xoshiro256};
use mosaud_data::plausibility::{MAX_REWARD, QPOS_RANGES};
use mosaud_data::{ACTION_DIM, AGENT_OBS_DIM, Dataset, FULL_OBS_DIM};

/// Shape of a synthetic dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticSpec {
    pub episodes: usize,
    pub episode_len: usize,
    /// Steps per hidden code.
    pub code_len: usize,
    /// Std of the action noise.
    pub noise: f64,
    pub seed: u64,
}

impl Default for SyntheticSpec {
    fn default() -> Self {
        Self { episodes: 8, episode_len: 120, code_len: 8, noise: 0.1, seed: 0 }
    }
}

/// Builds the dataset: episodes end with a `timeouts` flag and no terminals; the reward is
/// the number of robot joints above 0.5 (0–9).
pub fn synthetic_dataset(spec: &SyntheticSpec) -> Dataset {
    let mut rng = Xoshiro256::seed_from_u64(spec.seed ^ 0x5EED);
    let n = spec.episodes * spec.episode_len;
    let (mut obs, mut act, mut rew) =
        (Vec::with_capacity(n * FULL_OBS_DIM), Vec::with_capacity(n * ACTION_DIM), Vec::with_capacity(n));
    let mut timeouts = vec![false; n];
    let mut ends = Vec::with_capacity(spec.episodes);
    for e in 0..spec.episodes {
        let mut s = [0.0f64; FULL_OBS_DIM];
        for v in s.iter_mut() {
            *v = 0.3 * rng.normal();
        }
        let mut code = [0.0f64; ACTION_DIM];
        for t in 0..spec.episode_len {
            if t % spec.code_len.max(1) == 0 {
                for c in code.iter_mut() {
                    *c = 1.5 * rng.normal();
                }
            }
            obs.extend(s.iter().map(|&v| v as f32));
            let mut a = [0.0f64; ACTION_DIM];
            for j in 0..ACTION_DIM {
                let clean = (0.8 * s[j] - 0.4 * s[(j + 1) % ACTION_DIM] + code[j]).tanh() * 0.8;
                a[j] = (clean + spec.noise * rng.normal()).clamp(-1.0 + 1e-5, 1.0 - 1e-5);
            }
            act.extend(a.iter().map(|&v| v as f32));
            rew.push(s[..ACTION_DIM].iter().filter(|&&v| v > 0.5).count() as f32);
            // Leaky integration keeps the state distribution stationary, so held-out episodes
            // look like training ones.
            for j in 0..ACTION_DIM {
                s[j] = 0.9 * s[j] + 0.3 * a[j];
            }
            // Object and goal dims drift slowly, coupled to the arm.
            for j in ACTION_DIM..FULL_OBS_DIM {
                s[j] = 0.98 * s[j] + 0.02 * s[j % ACTION_DIM];
            }
        }
        timeouts[(e + 1) * spec.episode_len - 1] = true;
        ends.push((e + 1) * spec.episode_len);
    }
    Dataset::new("synthetic", obs, act, rew, vec![false; n], timeouts, ends)
        .expect("synthetic data is valid by construction")
}

/// `ds` moved into the kitchen's physical ranges, for tests that write a synthetic dataset to
/// a file and read it back: the reader refuses files whose rows no kitchen episode can produce
/// ([`mosaud_data::plausibility`]). Each qpos column (0–29) is mapped affinely to its joint's
/// range (the centre plus a quarter of the half-width per unit, clamped inside), so actions
/// stay as predictable from (state, latent) as before; rewards are capped at the seven tasks.
pub fn within_kitchen_ranges(ds: &Dataset) -> Dataset {
    let mut out = ds.clone();
    for row in out.observations.chunks_exact_mut(FULL_OBS_DIM) {
        for (v, &(lo, hi)) in row[..AGENT_OBS_DIM].iter_mut().zip(QPOS_RANGES.iter()) {
            let (centre, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            *v = (centre + 0.25 * half * *v).clamp(lo, hi);
        }
    }
    for r in out.rewards.iter_mut() {
        *r = r.min(MAX_REWARD);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kitchen_range_copy_passes_the_plausibility_check() {
        let ds = synthetic_dataset(&SyntheticSpec { episodes: 6, episode_len: 40, ..Default::default() });
        assert!(!mosaud_data::plausibility::check(&ds).is_clean(), "the raw data is not kitchen-like");
        let moved = within_kitchen_ranges(&ds);
        let report = mosaud_data::plausibility::check(&moved);
        assert!(report.is_clean(), "{}", report.summary());
        assert_eq!((moved.actions, moved.episode_ends), (ds.actions, ds.episode_ends));
    }
}
