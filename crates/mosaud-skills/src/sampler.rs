//! Batch sampling of chunk starts: uniform, without replacement within a batch.

use mosaud_core::seed::splitmix64;

/// A SplitMix64 stream; the state is one `u64`, so it is trivially reseeded for exact resume.
#[derive(Debug, Clone)]
pub struct ChunkSampler {
    state: u64,
}

impl ChunkSampler {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// Restarts the stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.state = seed;
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        splitmix64(self.state)
    }

    /// Uniform integer in `[0, n)` (Lemire's multiply-shift; bias < n / 2⁶⁴).
    fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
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
