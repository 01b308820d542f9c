//! Per-episode randomisation (`kitchen-env.md` §14.6 item 2): speed, gain, waypoint offsets,
//! pauses and action noise all come from the episode's seed, so data is diverse but the same
//! seed always gives the same episode.

use mosaud_base::rng::{RandomStream, Xoshiro256};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct Style {
    rng: Xoshiro256,
    /// Multiplies every phase's speed limit.
    pub speed: f64,
    /// Proportional gain of the Cartesian law, 1/s.
    pub kp: f64,
    /// Standard deviation of the Gaussian action noise.
    pub noise_sigma: f64,
    /// Scale of the waypoint offsets, m.
    pub offset: f64,
    /// Chance of an idle pause after a subtask.
    pub pause_chance: f64,
}

impl Style {
    pub fn new(seed: u64) -> Self {
        let mut rng = Xoshiro256::seed_from_u64(seed);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        let speed = u(0.9, 1.15);
        let kp = u(7.0, 9.0);
        let noise_sigma = u(0.01, 0.03);
        let offset = u(0.005, 0.015);
        let pause_chance = u(0.0, 0.5);
        Self { rng, speed, kp, noise_sigma, offset, pause_chance }
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.rng.uniform(lo, hi)
    }

    /// A waypoint offset with each coordinate uniform in ±`scale`·(style offset / 1 cm).
    pub fn jitter(&mut self, scale: f64) -> Vector3<f64> {
        let s = scale * self.offset / 0.01;
        Vector3::new(self.rng.next_signed() * s, self.rng.next_signed() * s, self.rng.next_signed() * s)
    }

    /// Standard normal ([`RandomStream::normal`]).
    pub fn normal(&mut self) -> f64 {
        self.rng.normal()
    }

    /// Idle steps to insert between subtasks (0 most of the time).
    pub fn pause_steps(&mut self) -> usize {
        if self.rng.next_f64() < self.pause_chance { 1 + (self.rng.next_f64() * 6.0) as usize } else { 0 }
    }
}
