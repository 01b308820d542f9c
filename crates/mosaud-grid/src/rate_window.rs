//! The env-step rate over the last stretch of an invocation, for the progress line's ETA. A
//! grid runs for days, and its speed changes with what runs beside it and with which runs it
//! has on (a planned run is slower than a SUPE run), so the rate since the invocation began
//! can be hours out of date; the rate over the last [`RateWindow::span`] follows it.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Samples of (time, env steps) no further apart than needed, over one span.
#[derive(Debug, Clone)]
pub struct RateWindow {
    span: Duration,
    samples: VecDeque<(Instant, u64)>,
}

/// Samples closer together than this replace the newest (a redraw every 2 s would otherwise
/// keep 900 samples per half hour).
const MIN_SPACING: Duration = Duration::from_secs(10);

impl RateWindow {
    pub fn new(span: Duration) -> Self {
        Self { span, samples: VecDeque::new() }
    }

    pub fn span(&self) -> Duration {
        self.span
    }

    /// Records `steps` at `at` (times in order). Samples stay at least [`MIN_SPACING`] apart
    /// but for the newest, which replaces a newest one closer than that to the one before it;
    /// the newest sample at or before `at - span` stays, so that the window covers the whole
    /// span once the invocation is that old.
    pub fn push(&mut self, at: Instant, steps: u64) {
        let n = self.samples.len();
        if n >= 2 && self.samples[n - 1].0.duration_since(self.samples[n - 2].0) < MIN_SPACING {
            self.samples.pop_back();
        }
        self.samples.push_back((at, steps));
        while self.samples.len() > 2 && at.duration_since(self.samples[1].0) >= self.span {
            self.samples.pop_front();
        }
    }

    /// Env steps per second from the oldest kept sample to the newest; `None` before any
    /// progress. A flat start (no online run moving yet, e.g. preparation) is left out: the
    /// rate runs from the last sample before the steps first move.
    pub fn steps_per_s(&self) -> Option<f64> {
        let first = self.samples.front()?.1;
        let moving = self.samples.iter().position(|&(_, s)| s != first)?;
        let (&(t0, s0), &(t1, s1)) = (&self.samples[moving - 1], self.samples.back()?);
        let secs = t1.duration_since(t0).as_secs_f64();
        (s1 > s0 && secs > 0.0).then(|| (s1 - s0) as f64 / secs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_is_that_of_the_last_span_once_the_invocation_is_older() {
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        let mut w = RateWindow::new(Duration::from_secs(600));
        w.push(at(0), 0);
        assert_eq!(w.steps_per_s(), None, "no progress yet");
        // 10 steps/s for 20 minutes, then 1 step/s for 10 minutes (a redraw every 2 s).
        for s in (2..=1200).step_by(2) {
            w.push(at(s), 10 * s);
        }
        assert!((w.steps_per_s().unwrap() - 10.0).abs() < 1e-9);
        for s in (1202..=1800).step_by(2) {
            w.push(at(s), 12_000 + (s - 1200));
        }
        let rate = w.steps_per_s().unwrap();
        assert!((rate - 1.0).abs() < 0.05, "the last 10 minutes alone: {rate}");
        assert!(w.samples.len() <= 600 / 10 + 3, "{} samples kept", w.samples.len());
    }

    #[test]
    fn a_flat_start_does_not_count() {
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        let mut w = RateWindow::new(Duration::from_secs(1800));
        // 20 minutes of preparation at 5,000 adopted env steps, then 2 steps/s for 5 minutes.
        for s in (0..=1200).step_by(10) {
            w.push(at(s), 5000);
        }
        assert_eq!(w.steps_per_s(), None, "no progress yet");
        for s in (1210..=1500).step_by(10) {
            w.push(at(s), 5000 + 2 * (s - 1200));
        }
        assert!((w.steps_per_s().unwrap() - 2.0).abs() < 1e-9, "{:?}", w.steps_per_s());
    }

    #[test]
    fn before_one_span_the_rate_is_that_since_the_start() {
        let t0 = Instant::now();
        let mut w = RateWindow::new(Duration::from_secs(1800));
        w.push(t0, 100);
        w.push(t0 + Duration::from_secs(5), 150);
        w.push(t0 + Duration::from_secs(60), 700);
        assert!((w.steps_per_s().unwrap() - 10.0).abs() < 1e-9);
    }
}
