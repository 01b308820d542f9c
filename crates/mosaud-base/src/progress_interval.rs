//! When long commands print a plain progress line: where stderr is not a terminal (a log file
//! under `nohup`, a grid step's log) a progress bar draws nothing, so `mosaud`'s commands and
//! the grid scheduler print their progress as a line every `MOSAUD_PROGRESS_EVERY_S` seconds
//! instead (default 60; 0: at every update).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// The environment variable that sets the interval, in seconds.
pub const EVERY_VAR: &str = "MOSAUD_PROGRESS_EVERY_S";
const DEFAULT_EVERY_S: f64 = 60.0;

/// When plain lines are due: the first at the first update, then every `every`.
#[derive(Debug)]
pub struct LineInterval {
    every: Duration,
    last: Option<Instant>,
}

impl LineInterval {
    pub fn new(every: Duration) -> Self {
        Self { every, last: None }
    }

    /// `None` when stderr is a terminal (the bar shows progress there); else the interval of
    /// [`EVERY_VAR`] (an unreadable value: the default).
    pub fn for_stderr() -> Option<Self> {
        if std::io::stderr().is_terminal() {
            return None;
        }
        let secs = std::env::var(EVERY_VAR).ok().and_then(|v| v.trim().parse::<f64>().ok()).unwrap_or(DEFAULT_EVERY_S);
        Some(Self::new(Duration::from_secs_f64(secs.max(0.0))))
    }

    /// Whether a line is due at `now`; if so, the next one is `every` later.
    pub fn due(&mut self, now: Instant) -> bool {
        if self.last.is_some_and(|t| now.duration_since(t) < self.every) {
            return false;
        }
        self.last = Some(now);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_come_at_the_first_update_then_every_interval() {
        let mut p = LineInterval::new(Duration::from_secs(60));
        let t0 = Instant::now();
        assert!(p.due(t0));
        assert!(!p.due(t0 + Duration::from_secs(59)));
        assert!(p.due(t0 + Duration::from_secs(60)));
        assert!(!p.due(t0 + Duration::from_secs(100)));
        assert!(p.due(t0 + Duration::from_secs(121)));
        let mut every = LineInterval::new(Duration::ZERO);
        assert!(every.due(t0) && every.due(t0));
    }
}
