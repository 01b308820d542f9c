//! Learning-rate schedules: a factor on the configured learning rate, by update count.
//!
//! The reference trains every network at a constant learning rate ([`LrScheduleKind::Constant`],
//! the default). A shortened run (the skills' `cpu` preset, 25,000 of the reference's 1,000,000
//! steps) can instead decay the rate over its last steps, "warmup-stable-decay" style: constant
//! until `decay_start`, then down to `final_fraction` of the rate at `decay_end`, and flat after.
//! The schedule is a pure function of the step, so a resumed run continues it exactly.

use serde::{Deserialize, Serialize};

/// How the rate falls between `decay_start` and `decay_end`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrScheduleKind {
    /// No decay (the reference).
    #[default]
    Constant,
    /// Straight line from 1 to `final_fraction`.
    Linear,
    /// Half a cosine from 1 to `final_fraction`.
    Cosine,
}

/// A learning-rate factor over the updates `0, 1, 2, …` (the update about to be applied).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrSchedule {
    /// `constant` (the reference), `linear` or `cosine`.
    #[serde(default)]
    pub kind: LrScheduleKind,
    /// Updates before this one use the full rate.
    #[serde(default)]
    pub decay_start: u64,
    /// From this update on the rate is `final_fraction` of the configured one.
    #[serde(default)]
    pub decay_end: u64,
    /// Rate at `decay_end` as a fraction of the configured one, in [0, 1].
    #[serde(default)]
    pub final_fraction: f64,
}

impl Default for LrSchedule {
    fn default() -> Self {
        Self { kind: LrScheduleKind::Constant, decay_start: 0, decay_end: 0, final_fraction: 0.0 }
    }
}

impl LrSchedule {
    /// Decay over `[start, end)` of `kind`, down to `final_fraction`.
    pub fn decay(kind: LrScheduleKind, start: u64, end: u64, final_fraction: f64) -> Self {
        Self { kind, decay_start: start, decay_end: end, final_fraction }
    }

    /// The factor for update number `step` (0-based: the first update is step 0).
    pub fn factor(&self, step: u64) -> f64 {
        if self.kind == LrScheduleKind::Constant || step < self.decay_start {
            return 1.0;
        }
        if step >= self.decay_end {
            return self.final_fraction;
        }
        let progress = (step - self.decay_start) as f64 / (self.decay_end - self.decay_start) as f64;
        let shape = match self.kind {
            LrScheduleKind::Constant => unreachable!("returned above"),
            LrScheduleKind::Linear => 1.0 - progress,
            LrScheduleKind::Cosine => 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()),
        };
        self.final_fraction + (1.0 - self.final_fraction) * shape
    }

    /// Checks the fields; `Err((field, message))` names the key relative to the schedule's table.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        if self.kind == LrScheduleKind::Constant {
            return Ok(());
        }
        if self.decay_end <= self.decay_start {
            return Err(("decay_end", "must be greater than decay_start for a decaying schedule"));
        }
        if !(0.0..=1.0).contains(&self.final_fraction) {
            return Err(("final_fraction", "must lie in [0, 1]"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_is_the_default_and_ignores_the_window() {
        let s: LrSchedule = toml::from_str("").unwrap();
        assert_eq!(s, LrSchedule::default());
        let s = LrSchedule { decay_start: 1, decay_end: 2, ..Default::default() };
        assert!((0..10).all(|t| s.factor(t) == 1.0));
    }

    #[test]
    fn linear_and_cosine_run_from_one_to_the_final_fraction() {
        for kind in [LrScheduleKind::Linear, LrScheduleKind::Cosine] {
            let s = LrSchedule::decay(kind, 100, 200, 0.1);
            assert_eq!(s.factor(0), 1.0);
            assert_eq!(s.factor(100), 1.0, "{kind:?}: the first decayed update still has the full rate");
            assert!((s.factor(150) - 0.55).abs() < 1e-12, "{kind:?}: the midpoint is halfway for both shapes");
            assert_eq!(s.factor(200), 0.1);
            assert_eq!(s.factor(10_000), 0.1);
            let f: Vec<f64> = (100..=200).map(|t| s.factor(t)).collect();
            assert!(f.windows(2).all(|w| w[1] < w[0]), "{kind:?}: strictly falling inside the window");
        }
        let lin = LrSchedule::decay(LrScheduleKind::Linear, 0, 4, 0.0);
        assert_eq!((0..5).map(|t| lin.factor(t)).collect::<Vec<_>>(), vec![1.0, 0.75, 0.5, 0.25, 0.0]);
    }

    #[test]
    fn bad_windows_and_fractions_name_their_field() {
        assert_eq!(LrSchedule::decay(LrScheduleKind::Linear, 5, 5, 0.0).validate().unwrap_err().0, "decay_end");
        assert_eq!(LrSchedule::decay(LrScheduleKind::Cosine, 0, 5, 1.5).validate().unwrap_err().0, "final_fraction");
        let e = toml::from_str::<LrSchedule>("kind = \"step\"").unwrap_err().to_string();
        assert!(e.contains("step"), "{e}");
        let e = toml::from_str::<LrSchedule>("decay_stop = 3").unwrap_err().to_string();
        assert!(e.contains("decay_stop"), "{e}");
    }
}
