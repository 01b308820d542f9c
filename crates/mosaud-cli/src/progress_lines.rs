//! Plain progress lines for long commands whose stderr is not a terminal (a log file under
//! `nohup`, a grid step's log), where the progress bar draws nothing: one line on stderr every
//! `MOSAUD_PROGRESS_EVERY_S` seconds ([`LineInterval`]), with the position, the rate since the
//! command started and the time left at that rate.

use mosaud_base::progress_interval::LineInterval;
use std::time::{Duration, Instant};

pub struct ProgressLines {
    /// `None`: stderr is a terminal (the bar shows progress there).
    every: Option<LineInterval>,
    started: (Instant, u64),
    total: u64,
    unit: &'static str,
}

impl ProgressLines {
    /// For a command at `at` of `total` `unit`s (e.g. "env steps").
    pub fn new(total: u64, at: u64, unit: &'static str) -> Self {
        Self { every: LineInterval::for_stderr(), started: (Instant::now(), at), total, unit }
    }

    /// Prints a line if the interval has passed since the last one (or the first update came);
    /// `detail` adds to it (e.g. the last evaluation).
    pub fn update(&mut self, pos: u64, detail: impl FnOnce() -> String) {
        let now = Instant::now();
        if !self.every.as_mut().is_some_and(|e| e.due(now)) {
            return;
        }
        eprintln!("{}", self.line(pos, now.duration_since(self.started.0), &detail()));
    }

    fn line(&self, pos: u64, elapsed: Duration, detail: &str) -> String {
        let (total, done) = (self.total.max(1), pos.saturating_sub(self.started.1));
        let rate = done as f64 / elapsed.as_secs_f64().max(1e-9);
        let eta = if rate > 0.0 { clock((self.total.saturating_sub(pos)) as f64 / rate) } else { "–".into() };
        let pct = 100.0 * pos.min(total) as f64 / total as f64;
        // Slow work (planned evaluation episodes) reads better as time per unit.
        let speed = if rate > 0.0 && rate < 1.0 {
            format!("{:.1} s per {}", 1.0 / rate, self.unit.strip_suffix('s').unwrap_or(self.unit))
        } else {
            format!("{rate:.1} {}/s", self.unit)
        };
        format!("{pos}/{} {} ({pct:.0} %), {speed}, ETA {eta}, {detail}", self.total, self.unit)
    }
}

/// `h:mm:ss`.
fn clock(secs: f64) -> String {
    let s = secs.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_has_the_position_rate_and_time_left() {
        let p = ProgressLines { every: None, started: (Instant::now(), 1_000), total: 61_000, unit: "env steps" };
        let line = p.line(7_000, Duration::from_secs(600), "last eval return 0.50");
        assert_eq!(line, "7000/61000 env steps (11 %), 10.0 env steps/s, ETA 1:30:00, last eval return 0.50");
        assert_eq!(clock(59.6), "0:01:00");
        let slow = ProgressLines { every: None, started: (Instant::now(), 0), total: 20, unit: "episodes" };
        assert_eq!(
            slow.line(4, Duration::from_secs(100), "planner"),
            "4/20 episodes (20 %), 25.0 s per episode, ETA 0:06:40, planner"
        );
        let stalled = p.line(1_000, Duration::from_secs(5), "");
        assert!(stalled.contains("ETA –"), "{stalled}");
    }
}
