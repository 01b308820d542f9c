//! What a replay found: per-task counts, the start used, bit comparisons and the trace.

use mosaud_env::KitchenTask;

/// How the episodes were started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartMode {
    /// Reset with each episode's stored noise seed, no `set_state`; the first observations
    /// equal the demos'.
    DemoNoiseSeeds,
    /// Reset with `seed + e`, `set_state` to the demo's first recorded qpos at zero velocity.
    FreshNoise { reason: FreshNoiseReason, seed: u64 },
}

/// Why an episode did not start from the demo's own noise seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FreshNoiseReason {
    /// The dataset stores no noise seeds (e.g. D4RL's files).
    NoSeedsInFile,
    /// [`crate::ReplayOptions::fresh_noise`] asked for it.
    Asked,
}

impl StartMode {
    /// The start, in words.
    pub fn describe(&self) -> String {
        match self {
            StartMode::DemoNoiseSeeds => {
                "the demos' own noise seeds (reset with each episode's stored seed, no set_state; \
                 first observations equal the demos')"
                    .into()
            }
            StartMode::FreshNoise { reason, seed } => {
                let why = match reason {
                    FreshNoiseReason::NoSeedsInFile => "the dataset stores no noise seeds",
                    FreshNoiseReason::Asked => "--fresh-noise",
                };
                format!(
                    "fresh noise ({why}): reset with seed {seed} + e, \
                     set_state to the demo's first recorded qpos at zero velocity"
                )
            }
        }
    }
}

/// One task over the replayed episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskCount {
    pub task: KitchenTask,
    /// Episodes whose demo completes the task (not satisfied at its start).
    pub demos: usize,
    /// Of those, the replays that complete it too.
    pub reproduced: usize,
}

/// With the demos' actions: replayed observations after each episode's first row, and how
/// many of them equal the recorded ones bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BitComparison {
    pub compared: usize,
    pub equal: usize,
}

/// The qpos after one replayed step, beside the demo's at the same step (its last row once it
/// has ended).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRow {
    pub episode: usize,
    /// Steps since the episode's start (1 after the first step).
    pub step: usize,
    pub replay_qpos: Vec<f32>,
    pub demo_qpos: Vec<f32>,
}

/// The outcome of [`crate::replay_skills`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Episodes replayed.
    pub episodes: usize,
    pub start: StartMode,
    /// One per task of [`KitchenTask::ALL`], in that order.
    pub tasks: Vec<TaskCount>,
    /// `Some` when the demos' actions were replayed.
    pub bit_comparison: Option<BitComparison>,
    /// `Some` when [`crate::ReplayOptions::trace`] asked for it: one row per replayed step.
    pub trace: Option<Vec<TraceRow>>,
}

impl ReplayReport {
    /// `(demos, reproduced)` summed over the tasks.
    pub fn totals(&self) -> (usize, usize) {
        self.tasks.iter().fold((0, 0), |(d, r), t| (d + t.demos, r + t.reproduced))
    }
}

/// The trace as CSV: a header `episode,step,replay_q0,…,demo_q0,…`, then one line per row.
pub fn trace_csv(rows: &[TraceRow]) -> String {
    let nq = mosaud_env::layout::NQ;
    let cols: Vec<String> = ["replay", "demo"].iter().flat_map(|w| (0..nq).map(move |q| format!("{w}_q{q}"))).collect();
    let mut out = format!("episode,step,{}\n", cols.join(","));
    for r in rows {
        let vals: Vec<String> = r.replay_qpos.iter().chain(&r.demo_qpos).map(|x| x.to_string()).collect();
        out += &format!("{},{},{}\n", r.episode, r.step, vals.join(","));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_csv_has_a_header_and_one_line_per_row() {
        let nq = mosaud_env::layout::NQ;
        let row = TraceRow { episode: 1, step: 2, replay_qpos: vec![0.5; nq], demo_qpos: vec![-0.0; nq] };
        let csv = trace_csv(&[row]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 2);
        assert!(
            lines[0].starts_with("episode,step,replay_q0,replay_q1,")
                && lines[0].ends_with(&format!("demo_q{}", nq - 1))
        );
        assert!(lines[1].starts_with("1,2,0.5,") && lines[1].ends_with(",-0"), "{}", lines[1]);
        assert_eq!(lines[1].split(',').count(), 2 + 2 * nq);
    }

    #[test]
    fn totals_sum_the_tasks() {
        let t = |task, demos, reproduced| TaskCount { task, demos, reproduced };
        let r = ReplayReport {
            episodes: 2,
            start: StartMode::DemoNoiseSeeds,
            tasks: vec![t(KitchenTask::ALL[0], 2, 1), t(KitchenTask::ALL[1], 1, 1)],
            bit_comparison: None,
            trace: None,
        };
        assert_eq!(r.totals(), (3, 2));
    }
}
