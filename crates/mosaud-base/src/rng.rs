//! The project's one random-number generator for everything outside torch: environment
//! observation noise, scripted-data styles, batch sampling, synthetic test data.
//!
//! The generators are `rand_xoshiro`'s: xoshiro256** (Blackman & Vigna) seeded through
//! SplitMix64, and SplitMix64 itself where the whole state must be one `u64`. Their streams
//! are fixed by the algorithms, so the same seed gives the same noise on every platform and
//! release (the test below pins the first outputs). The float and integer draws on top are
//! written here, since `rand`'s distributions may change between its releases.

use rand_xoshiro::rand_core::{Rng, SeedableRng};

/// Draws built on a stream of 64-bit words.
pub trait RandomStream {
    /// Next 64 random bits.
    fn next_u64(&mut self) -> u64;

    /// Uniform in `[0, 1)` with 53 random bits.
    fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[-1, 1)` (D4RL draws `uniform(low=-1, high=1)`).
    fn next_signed(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }

    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Standard normal (Box–Muller, one value per two uniforms; the first is kept away from
    /// 0 so the log stays finite).
    fn normal(&mut self) -> f64 {
        let u1 = self.next_f64().max(1e-300);
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Uniform integer in `[0, n)` (Lemire's multiply-shift; bias < n / 2⁶⁴).
    fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

/// xoshiro256**: 256 bits of state, the general-purpose generator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256(rand_xoshiro::Xoshiro256StarStar);

impl Xoshiro256 {
    /// Expands `seed` into the 256-bit state with SplitMix64 (the authors' advice).
    pub fn seed_from_u64(seed: u64) -> Self {
        Self(rand_xoshiro::Xoshiro256StarStar::seed_from_u64(seed))
    }
}

impl RandomStream for Xoshiro256 {
    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
}

/// SplitMix64: one `u64` of state, for streams that are restarted from a number often (the
/// chunk sampler reseeds per training step).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64(rand_xoshiro::SplitMix64);

impl SplitMix64 {
    /// The stream from `state`: each draw adds φ = 0x9E37_79B9_7F4A_7C15 to the state and
    /// returns its mix.
    pub fn from_state(state: u64) -> Self {
        Self(rand_xoshiro::SplitMix64::seed_from_u64(state))
    }
}

impl RandomStream for SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// First outputs of the hand-written xoshiro256** the project used before (the one that
    /// generated the scripted datasets' noise): the crate's stream must equal it.
    #[test]
    fn streams_equal_the_project_s_earlier_generators() {
        let first = |seed| {
            let mut r = Xoshiro256::seed_from_u64(seed);
            (0..4).map(|_| r.next_u64()).collect::<Vec<_>>()
        };
        assert_eq!(first(0), [11091344671253066420, 13793997310169335082, 1900383378846508768, 7684712102626143532]);
        assert_eq!(first(3), [12740027877540924608, 11816633889728259310, 4026230140863905105, 9849853469235559402]);
        assert_eq!(first(2024), [1029197146548041518, 14427268137155694693, 1329179038587965441, 2946237779985736811]);
        // The chunk sampler's stream: state seed + φ, then mix(state + φ) per draw.
        let mut s = SplitMix64::from_state(3u64.wrapping_add(0x9E37_79B9_7F4A_7C15));
        let v: Vec<u64> = (0..4).map(|_| s.next_u64()).collect();
        assert_eq!(v, [12918135221727111561, 11307387092600937729, 1344154044715485647, 3992596847233833366]);
    }

    #[test]
    fn draws_are_deterministic_and_in_range() {
        let mut a = Xoshiro256::seed_from_u64(3);
        let mut b = Xoshiro256::seed_from_u64(3);
        let mut c = Xoshiro256::seed_from_u64(4);
        let xs: Vec<f64> = (0..1000).map(|_| a.next_signed()).collect();
        let ys: Vec<f64> = (0..1000).map(|_| b.next_signed()).collect();
        let zs: Vec<f64> = (0..1000).map(|_| c.next_signed()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs, zs);
        assert!(xs.iter().all(|x| (-1.0..1.0).contains(x)));
        let mean = xs.iter().sum::<f64>() / 1000.0;
        assert!(mean.abs() < 0.1, "mean {mean}");
        assert!(xs.iter().any(|&x| x < -0.9) && xs.iter().any(|&x| x > 0.9));
        let n: Vec<f64> = (0..4000).map(|_| a.normal()).collect();
        let m = n.iter().sum::<f64>() / 4000.0;
        let var = n.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 4000.0;
        assert!(m.abs() < 0.06 && (var - 1.0).abs() < 0.08, "normal mean {m}, var {var}");
        assert!((0..1000).map(|_| a.below(7)).all(|k| k < 7));
    }
}
