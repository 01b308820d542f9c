//! Batch sampling of chunk starts: uniform, without replacement within a batch.

use mosaud_core::rng::{RandomStream, SplitMix64};

/// A SplitMix64 stream, reseeded per training step for exact resume.
#[derive(Debug, Clone)]
pub struct ChunkSampler {
    rng: SplitMix64,
}

/// SplitMix64 starts `seed` one increment on: the stream the sampler has always drawn, so
/// pretraining runs repeat across releases.
fn stream(seed: u64) -> SplitMix64 {
    SplitMix64::from_state(seed.wrapping_add(0x9E37_79B9_7F4A_7C15))
}

impl ChunkSampler {
    pub fn new(seed: u64) -> Self {
        Self { rng: stream(seed) }
    }

    /// Restarts the stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = stream(seed);
    }

    fn below(&mut self, n: usize) -> usize {
        self.rng.below(n)
    }

    /// `k` distinct indices into `0..n` (Floyd's algorithm), or `None` when `k > n`.
    pub fn distinct(&mut self, n: usize, k: usize) -> Option<Vec<usize>> {
        if k > n {
            return None;
        }
        let mut out: Vec<usize> = Vec::with_capacity(k);
        for j in n - k..n {
            let t = self.below(j + 1);
            out.push(if out.contains(&t) { j } else { t });
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distinct_and_reproducible() {
        let mut s = ChunkSampler::new(3);
        let a = s.distinct(300, 256).unwrap();
        let mut sorted = a.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 256);
        assert!(sorted.iter().all(|&i| i < 300));
        s.reseed(3);
        assert_eq!(s.distinct(300, 256).unwrap(), a);
        assert!(s.distinct(3, 4).is_none());
    }
}
