//! 95% percentile-bootstrap intervals of a mean over seeds, and the band of a method's
//! learning curve: at every evaluation step, the mean over the seeds that have reached it and
//! the interval of that mean.
//!
//! The percentile bootstrap: draw `n` of the `n` values with replacement, take their mean;
//! repeat [`RESAMPLES`] times; the interval runs from the 2.5th to the 97.5th percentile of
//! those means (linear interpolation between order statistics). With one value, or identical
//! values, every resample has the same mean and the interval is that value. The draws come
//! from [`SplitMix64`] started from a fixed seed for every interval, so the same values
//! always give the same interval, whatever else was computed before.

use crate::EvalPoint;

/// Resamples per interval: enough that the 2.5 % and 97.5 % percentiles move by well under
/// a hundredth of a task between seeds of the generator, cheap enough for every eval step.
pub const RESAMPLES: usize = 4000;
/// The generator's seed of every interval.
pub const SEED: u64 = 0x6d6f_7361_7564_2031; // "mosaud 1"
/// The coverage of the intervals.
pub const LEVEL: f64 = 0.95;

/// SplitMix64 (Steele, Lea and Flood 2014): 64 bits of state, good enough statistically for
/// resampling indices and written here so the intervals never change with a dependency.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform index below `n` (> 0), without modulo bias (Lemire's multiply and reject).
    pub fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u128::from(self.next_u64()) * u128::from(n);
            if (m as u64) >= threshold {
                return (m >> 64) as usize;
            }
        }
    }
}

/// A mean with its bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    /// The number of values.
    pub n: usize,
}

impl Interval {
    /// Half the interval's width (the "±" of `mean ± half_width`, for a symmetric reading).
    pub fn half_width(&self) -> f64 {
        (self.hi - self.lo) / 2.0
    }
}

/// The mean of `xs`, summed left to right (resample means use the same order of operations,
/// so identical values give a mean equal to each of them).
fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n as f64
}

/// The `q`-quantile (0..=1) of sorted values, interpolating linearly between order
/// statistics (type 7 of Hyndman and Fan, as numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = q * (sorted.len() - 1) as f64;
    let (i, frac) = (h.floor() as usize, h - h.floor());
    match sorted.get(i + 1) {
        Some(&next) if frac > 0.0 => sorted[i] + frac * (next - sorted[i]),
        _ => sorted[i],
    }
}

/// The mean of `xs` and its [`LEVEL`] percentile-bootstrap interval from `resamples` resamples
/// drawn from `SplitMix64::new(seed)`; `None` for no values or no resamples. Non-finite
/// values are not expected (eval.csv returns are finite).
pub fn mean_interval_with(xs: &[f64], resamples: usize, seed: u64) -> Option<Interval> {
    if xs.is_empty() || resamples == 0 {
        return None;
    }
    let n = xs.len();
    let m = mean(xs.iter().copied());
    let (lo, hi) = if n == 1 || xs.iter().all(|&x| x == xs[0]) {
        (m, m)
    } else {
        let mut rng = SplitMix64::new(seed);
        let mut means: Vec<f64> = (0..resamples).map(|_| mean((0..n).map(|_| xs[rng.below(n)]))).collect();
        means.sort_by(f64::total_cmp);
        let tail = (1.0 - LEVEL) / 2.0;
        (quantile(&means, tail), quantile(&means, 1.0 - tail))
    };
    Some(Interval { mean: m, lo, hi, n })
}

/// [`mean_interval_with`] with [`RESAMPLES`] and [`SEED`].
pub fn mean_interval(xs: &[f64]) -> Option<Interval> {
    mean_interval_with(xs, RESAMPLES, SEED)
}

/// The return of `run` (sorted by env step) at `step`: its evaluation there, or the linear
/// interpolation between the evaluations around it; `None` outside the run's span (no
/// extrapolation: a run that has not reached `step` has no value there).
pub fn value_at(run: &[EvalPoint], step: u64) -> Option<f64> {
    let after = run.partition_point(|p| p.env_step < step);
    let next = run.get(after)?;
    if next.env_step == step {
        // The last evaluation of that step, if a step was logged twice.
        let same = run[after..].iter().take_while(|p| p.env_step == step).last()?;
        return Some(same.ret);
    }
    let prev = run.get(after.checked_sub(1)?)?;
    let t = (step - prev.env_step) as f64 / (next.env_step - prev.env_step) as f64;
    Some(prev.ret + t * (next.ret - prev.ret))
}

/// One step of a method's band: the mean over the `interval.n` seeds that have reached it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BandPoint {
    pub env_step: u64,
    pub interval: Interval,
}

/// The band of `runs` (the seeds of one method, each sorted by env step): at every env step
/// at which some run evaluated, in order, the mean over the runs whose span covers it
/// ([`value_at`]) with its bootstrap interval. Runs evaluated at the same steps (as a grid's
/// are) are thus averaged at exactly their evaluations; a shorter, still running seed drops
/// out after its last one.
pub fn curve_band(runs: &[Vec<EvalPoint>]) -> Vec<BandPoint> {
    let mut steps: Vec<u64> = runs.iter().flatten().map(|p| p.env_step).collect();
    steps.sort_unstable();
    steps.dedup();
    steps
        .into_iter()
        .filter_map(|step| {
            let values: Vec<f64> = runs.iter().filter_map(|r| value_at(r, step)).collect();
            mean_interval(&values).map(|interval| BandPoint { env_step: step, interval })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // The first outputs for seed 1234567 of the C reference implementation (Vigna).
        let mut r = SplitMix64::new(1_234_567);
        assert_eq!(r.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(r.next_u64(), 3_203_168_211_198_807_973);
        let mut counts = [0usize; 3];
        for _ in 0..3000 {
            counts[r.below(3)] += 1;
        }
        assert!(counts.iter().all(|&c| (900..1100).contains(&c)), "{counts:?}");
    }

    #[test]
    fn intervals_by_hand() {
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
        assert_eq!(quantile(&[1.0, 2.0], 1.0), 2.0);
        // Two values a < b: a resample's mean is a (1/4), (a + b)/2 (1/2) or b (1/4), so the
        // 2.5th and 97.5th percentiles are a and b.
        let i = mean_interval(&[1.0, 3.0]).unwrap();
        assert_eq!((i.mean, i.lo, i.hi, i.n), (2.0, 1.0, 3.0, 2));
        let same = mean_interval(&[0.7, 0.7, 0.7]).unwrap();
        assert_eq!((same.lo, same.hi), (same.mean, same.mean));
        assert_eq!(mean_interval(&[2.5]).unwrap().half_width(), 0.0);
        assert_eq!(mean_interval(&[]), None);
        let xs = [0.0, 1.0, 1.0, 2.0, 4.0];
        let (a, b) = (mean_interval(&xs).unwrap(), mean_interval(&xs).unwrap());
        assert_eq!(a, b, "deterministic");
        assert!(a.lo < a.mean && a.mean < a.hi && a.lo >= 0.0 && a.hi <= 4.0, "{a:?}");
        assert_ne!(mean_interval_with(&xs, 4000, 1).unwrap(), a, "the seed is used");
    }

    #[test]
    fn values_between_evaluations_are_interpolated_not_extrapolated() {
        let p = |env_step, ret| EvalPoint { env_step, skill_step: 0, ret };
        let run = vec![p(0, 0.0), p(1000, 1.0), p(3000, 3.0)];
        assert_eq!(value_at(&run, 1000), Some(1.0));
        assert_eq!(value_at(&run, 2000), Some(2.0));
        assert_eq!(value_at(&run, 3001), None);
        let short = vec![p(0, 1.0), p(1000, 2.0)];
        let band = curve_band(&[run, short]);
        let at: Vec<(u64, f64, usize)> = band.iter().map(|b| (b.env_step, b.interval.mean, b.interval.n)).collect();
        assert_eq!(at, [(0, 0.5, 2), (1000, 1.5, 2), (3000, 3.0, 1)]);
    }
}
