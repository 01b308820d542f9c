//! The environment's own RNG: xoshiro256** (Blackman & Vigna), seeded by SplitMix64.
//!
//! Hand-written (no dependency, ~20 lines) so the noise stream is fixed by this file alone:
//! the same seed gives the same observation noise on every platform and release. It never
//! touches torch's generator. Only observation noise is random in the kitchen (§6: the reset
//! state is fixed), so this is the whole randomness of an episode.

use mosaud_core::seed::splitmix64;

/// xoshiro256** state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256 {
    s: [u64; 4],
}

impl Xoshiro256 {
    /// Expands `seed` into the 256-bit state with SplitMix64 (the generator authors' advice),
    /// which never yields the forbidden all-zero state for distinct outputs.
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut x = seed;
        let mut s = [0u64; 4];
        for word in &mut s {
            // splitmix64 adds the golden-ratio increment itself; feed it a counter-like input.
            *word = splitmix64(x);
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        }
        if s == [0; 4] {
            s[0] = 1;
        }
        Self { s }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [-1, 1) (D4RL draws `uniform(low=-1, high=1)`).
    pub fn next_signed(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_distinct_and_in_range() {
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
    }
}
