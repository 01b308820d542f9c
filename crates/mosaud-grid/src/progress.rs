//! The scheduler's progress line on stderr (indicatif): steps done / running / left, the
//! online runs' env steps with each running run's position, and an ETA of the online runs
//! from their env-step rate over the last half hour ([`RateWindow`]; since the start before
//! that). Where stderr is not a terminal (a grid run under `nohup` into a log file), the bar
//! draws nothing, so the same text goes out as a plain line every `MOSAUD_PROGRESS_EVERY_S` seconds ([`LineInterval`], as for `mosaud`'s
//! own progress lines).

use crate::manifest::{Manifest, State};
use crate::plan::{DoneWhen, Plan};
use crate::rate_window::RateWindow;
use crate::status::Status;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mosaud_base::progress_interval::LineInterval;
use std::time::{Duration, Instant};

/// Counts and positions shown on one redraw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    pub done: usize,
    pub running: usize,
    pub failed: usize,
    pub left: usize,
    /// Env steps of all online runs so far (a finished run counts its total).
    pub env_steps: u64,
    /// Env steps of all online runs when finished.
    pub env_steps_total: u64,
    /// `(step id, at, total)` of the running steps whose files show a position: the last
    /// row of their log, at least their checkpoint ([`crate::live_position`]).
    pub positions: Vec<(String, u64, u64)>,
}

/// The ETA of `remaining` env steps at `steps_per_s`; `None` without a rate (no progress yet).
pub fn eta(remaining: u64, steps_per_s: Option<f64>) -> Option<Duration> {
    steps_per_s.filter(|r| *r > 0.0).map(|r| Duration::from_secs_f64(remaining as f64 / r))
}

/// The span the ETA's rate is measured over.
pub const ETA_SPAN: Duration = Duration::from_secs(30 * 60);

/// `1h05m`, `12m30s`, `45s`.
pub fn format_duration(d: Duration) -> String {
    let s = d.as_secs();
    match (s / 3600, (s / 60) % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, _) => format!("{h}h{m:02}m"),
    }
}

/// The counts of `m`'s states and the online runs' env steps: a finished run counts its
/// total, a running one its entry in `positions` (the step its log has reached,
/// [`crate::live_position`]), any other its checkpoint.
pub fn snapshot(plan: &Plan, m: &Manifest, positions: Vec<(String, u64, u64)>) -> Snapshot {
    let mut s = Snapshot { positions, ..Snapshot::default() };
    for (step, rec) in plan.steps.iter().zip(&m.steps) {
        match rec.state {
            State::Done => s.done += 1,
            State::Running => s.running += 1,
            State::Failed { .. } | State::Blocked { .. } => s.failed += 1,
            State::NotStarted | State::Interrupted { .. } => s.left += 1,
        }
        if let DoneWhen::OnlineRun { max_env_steps, .. } = step.done_when {
            s.env_steps_total += max_env_steps;
            let live = s.positions.iter().find(|(id, ..)| *id == step.id).map(|&(_, at, _)| at);
            s.env_steps += match rec.progress {
                Status::Done => max_env_steps,
                Status::Partial { at, .. } => live.unwrap_or(at).min(max_env_steps),
                Status::NotStarted => 0,
            };
        }
    }
    s
}

/// The progress line.
pub struct ProgressLine {
    bar: ProgressBar,
    /// The online runs' env steps over the last [`ETA_SPAN`].
    rate: RateWindow,
    /// `Some` when the bar is wanted but stderr is no terminal.
    plain: Option<LineInterval>,
}

impl ProgressLine {
    /// A bar over `steps` steps, drawn to stderr when `visible` (and stderr is a terminal;
    /// otherwise, when `visible`, plain lines).
    pub fn new(steps: usize, visible: bool) -> Self {
        let target = if visible { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
        let bar = ProgressBar::with_draw_target(Some(steps as u64), target);
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:24} {pos}/{len} steps done, {msg}")
                .expect("static template"),
        );
        bar.enable_steady_tick(Duration::from_millis(500));
        let plain = LineInterval::for_stderr().filter(|_| visible);
        Self { bar, rate: RateWindow::new(ETA_SPAN), plain }
    }

    /// Redraws with `s`.
    pub fn update(&mut self, s: &Snapshot) {
        self.rate.push(Instant::now(), s.env_steps);
        let message = self.message(s);
        if self.plain.as_mut().is_some_and(|p| p.due(Instant::now())) {
            eprintln!("{}/{} steps done, {message}", s.done, self.bar.length().unwrap_or(0));
        }
        self.bar.set_position(s.done as u64);
        self.bar.set_message(message);
    }

    fn message(&self, s: &Snapshot) -> String {
        let mut m = format!("{} running, {} left", s.running, s.left);
        if s.failed > 0 {
            m.push_str(&format!(", {} failed", s.failed));
        }
        if s.env_steps_total > 0 {
            m.push_str(&format!(" | online {}/{} env steps", s.env_steps, s.env_steps_total));
            let eta = eta(s.env_steps_total.saturating_sub(s.env_steps), self.rate.steps_per_s());
            m.push_str(&format!(", ETA {}", eta.map_or("–".into(), format_duration)));
        }
        for (id, at, total) in &s.positions {
            m.push_str(&format!(" | {id} {at}/{total}"));
        }
        m
    }

    /// Prints a line above the bar (also when the bar is hidden).
    pub fn println(&self, line: &str) {
        self.bar.suspend(|| eprintln!("{line}"));
    }

    /// Leaves the last state on screen.
    pub fn finish(&self) {
        self.bar.abandon();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_running_online_run_counts_its_logged_position_and_an_idle_one_its_checkpoint() {
        let mut spec = crate::GridSpec::new("out");
        spec.datasets = vec![crate::Dataset::Complete];
        spec.methods = crate::GridSpec::parse_methods("supe").unwrap();
        spec.seeds = vec![1, 2];
        let plan = crate::expand(&spec).unwrap();
        let mut m = Manifest::new(&plan, std::path::Path::new("."));
        let index = |id: &str| plan.steps.iter().position(|s| s.id == id).unwrap();
        let (seed1, seed2) = (index("online-kitchen-complete-supe-seed1"), index("online-kitchen-complete-supe-seed2"));
        let total = spec.preset.max_env_steps();
        for k in [seed1, seed2] {
            m.steps[k].progress = Status::Partial { at: 4_000, total };
        }
        m.steps[seed1].state = State::Running;
        let s = snapshot(&plan, &m, vec![(plan.steps[seed1].id.clone(), 5_200, total)]);
        assert_eq!((s.env_steps, s.env_steps_total), (5_200 + 4_000, 2 * total));
        assert_eq!((s.done, s.running, s.left), (0, 1, plan.steps.len() - 1));
    }

    #[test]
    fn eta_follows_the_rate_so_far() {
        assert_eq!(eta(900, None), None);
        let e = eta(750, Some(25.0)).unwrap();
        assert!((e.as_secs_f64() - 30.0).abs() < 1e-9, "{e:?}");
        assert_eq!(format_duration(Duration::from_secs(3725)), "1h02m");
        assert_eq!(format_duration(Duration::from_secs(750)), "12m30s");
        assert_eq!(format_duration(Duration::from_secs(7)), "7s");
    }
}
