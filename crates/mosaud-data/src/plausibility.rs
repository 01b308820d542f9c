//! Plausibility of a dataset's values: what no kitchen episode can produce.
//!
//! A file can be well-formed HDF5 with finite values and still be wrong: a flipped exponent
//! bit turns an action of 0.76 into −97.8, a mis-mapped column puts velocities where joint
//! angles belong. [`check`] flags every row that holds
//!
//! - an **action** outside the action space, `[-1, 1]` per dimension (`kitchen-env.md` §5),
//!   beyond [`ACTION_TOLERANCE`];
//! - an **observation** (columns 0–29: robot and object qpos) outside its joint's physical
//!   range (`kitchen-env.md` §3) widened by [`RANGE_MARGIN`] (observation noise ±0.01, soft
//!   joint limits, D4RL's start state slightly past joint 2's range), or outside the env's
//!   observation space `[-8, 8]` for the kettle's free joint;
//! - a **jump** of an arm joint (columns 0–6) by more than [`MAX_ARM_JUMP`] rad between two
//!   rows of one episode: the servo moves a joint at most 2 × 0.08 = 0.16 rad per step;
//! - a **reward** outside `[0, 7]` (the number of satisfied tasks).
//!
//! The reader reports the rows ([`PlausibilityReport`]); [`crate::read::ReadOptions`] says how
//! many may be implausible before the file is refused.

use crate::dataset::{ACTION_DIM, AGENT_OBS_DIM, Dataset, FULL_OBS_DIM};
use std::fmt;

/// How far past ±1 an action may be (f32 rounding of a clipped value).
pub const ACTION_TOLERANCE: f32 = 1e-3;
/// How far past its joint's range an observation may be.
pub const RANGE_MARGIN: f32 = 0.1;
/// Largest change of an arm joint between consecutive rows of an episode, in rad.
pub const MAX_ARM_JUMP: f32 = 0.5;
/// Largest plausible reward: all seven tasks satisfied.
pub const MAX_REWARD: f32 = 7.0;
/// Findings kept with their values, for messages (every implausible row is counted).
pub const MAX_EXAMPLES: usize = 3;
/// Implausible rows listed by number in a summary.
pub const MAX_ROWS_LISTED: usize = 8;

/// Physical range of each qpos entry (`kitchen-env.md` §3, MJCF ranges), before the margin.
/// The kettle's free joint has none; its entries take the observation space's `[-8, 8]`
/// (position) and `[-1, 1]` (quaternion, stored unnormalised at reset: ≈ 1.006).
pub const QPOS_RANGES: [(f32, f32); AGENT_OBS_DIM] = [
    (-2.8973, 2.8973), // 0 arm joint 1
    (-1.7628, 1.7628), // 1 arm joint 2
    (-2.8973, 2.8973), // 2 arm joint 3
    (-3.0718, -0.4),   // 3 arm joint 4
    (-2.8973, 2.8973), // 4 arm joint 5
    (-1.6573, 2.1127), // 5 arm joint 6
    (-2.8973, 2.8973), // 6 arm joint 7
    (0.0, 0.04),       // 7 finger 1
    (0.0, 0.04),       // 8 finger 2
    (-1.57, 0.0),      // 9 knob 1
    (-0.009, 0.0),     // 10 burner 1
    (-1.57, 0.0),      // 11 knob 2
    (-0.009, 0.0),     // 12 burner 2
    (-1.57, 0.0),      // 13 knob 3
    (-0.009, 0.0),     // 14 burner 3
    (-1.57, 0.0),      // 15 knob 4
    (-0.009, 0.0),     // 16 burner 4
    (-0.7, 0.0),       // 17 light switch
    (-0.05, 0.0),      // 18 light slide
    (0.0, 0.44),       // 19 slide cabinet
    (-1.57, 0.0),      // 20 left hinge door
    (0.0, 1.57),       // 21 right hinge door
    (-2.094, 0.0),     // 22 microwave door
    (-8.0, 8.0),       // 23 kettle x
    (-8.0, 8.0),       // 24 kettle y
    (-8.0, 8.0),       // 25 kettle z
    (-1.0, 1.0),       // 26 kettle qw
    (-1.0, 1.0),       // 27 kettle qx
    (-1.0, 1.0),       // 28 kettle qy
    (-1.0, 1.0),       // 29 kettle qz
];

/// What a finding is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rule {
    /// `actions[row][dim]` outside `[-1, 1]`.
    Action,
    /// `observations[row][dim]` outside its joint's range.
    JointRange,
    /// `observations[row][dim]` differs from the previous row's by more than [`MAX_ARM_JUMP`].
    ArmJump,
    /// `rewards[row]` outside `[0, 7]`.
    Reward,
}

/// One implausible value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finding {
    pub row: usize,
    pub rule: Rule,
    /// Column within the field (0 for rewards).
    pub dim: usize,
    pub value: f32,
}

/// A value as a person reads it: plain when moderate, in exponent form when huge or tiny.
struct Value(f32);

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a >= 1e5 || (a < 1e-4 && a > 0.0) { write!(f, "{:.4e}", self.0) } else { write!(f, "{}", self.0) }
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (row, d, v) = (self.row, self.dim, Value(self.value));
        match self.rule {
            Rule::Action => write!(f, "row {row} actions[{d}] = {v} (outside [-1, 1])"),
            Rule::JointRange => {
                let (lo, hi) = QPOS_RANGES[d];
                write!(f, "row {row} observations[{d}] = {v} (joint range [{lo}, {hi}] ± {RANGE_MARGIN})")
            }
            Rule::ArmJump => {
                write!(
                    f,
                    "row {row} observations[{d}] = {v} (arm joint moved more than {MAX_ARM_JUMP} rad in one step)"
                )
            }
            Rule::Reward => write!(f, "row {row} rewards = {v} (outside [0, {MAX_REWARD}])"),
        }
    }
}

/// The implausible rows of a dataset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlausibilityReport {
    /// Rows checked.
    pub rows: usize,
    /// Rows with at least one finding, ascending.
    pub implausible_rows: Vec<usize>,
    /// Findings per rule: actions, joint ranges, arm jumps, rewards.
    pub counts: [usize; 4],
    /// The first [`MAX_EXAMPLES`] findings.
    pub examples: Vec<Finding>,
}

impl PlausibilityReport {
    pub fn is_clean(&self) -> bool {
        self.implausible_rows.is_empty()
    }

    /// Share of the rows that are implausible.
    pub fn fraction(&self) -> f64 {
        self.implausible_rows.len() as f64 / self.rows.max(1) as f64
    }

    /// One line: the count, the rules, the first rows and values.
    pub fn summary(&self) -> String {
        if self.is_clean() {
            return format!("all {} rows plausible", self.rows);
        }
        let names =
            ["actions outside [-1, 1]", "observations outside joint ranges", "arm jumps", "rewards outside [0, 7]"];
        let kinds: Vec<String> =
            self.counts.iter().zip(names).filter(|(c, _)| **c > 0).map(|(c, n)| format!("{c} {n}")).collect();
        let mut rows: Vec<String> = self.implausible_rows.iter().take(MAX_ROWS_LISTED).map(|r| r.to_string()).collect();
        if self.implausible_rows.len() > MAX_ROWS_LISTED {
            rows.push("…".into());
        }
        let examples: Vec<String> = self.examples.iter().map(|f| f.to_string()).collect();
        format!(
            "{} of {} rows hold implausible values ({}; rows {}; e.g. {})",
            self.implausible_rows.len(),
            self.rows,
            kinds.join(", "),
            rows.join(", "),
            examples.join("; ")
        )
    }
}

/// Checks every row of `data` (see the module docs).
pub fn check(data: &Dataset) -> PlausibilityReport {
    let mut report = PlausibilityReport { rows: data.len(), ..Default::default() };
    let add = |report: &mut PlausibilityReport, row: usize, rule: Rule, dim: usize, value: f32| {
        report.counts[rule as usize] += 1;
        if report.implausible_rows.last() != Some(&row) {
            report.implausible_rows.push(row);
        }
        if report.examples.len() < MAX_EXAMPLES {
            report.examples.push(Finding { row, rule, dim, value });
        }
    };
    for ep in data.episodes() {
        for row in ep.clone() {
            for (d, &a) in data.actions[row * ACTION_DIM..(row + 1) * ACTION_DIM].iter().enumerate() {
                if !(0.0..=1.0 + ACTION_TOLERANCE).contains(&a.abs()) {
                    add(&mut report, row, Rule::Action, d, a);
                }
            }
            let obs = &data.observations[row * FULL_OBS_DIM..row * FULL_OBS_DIM + AGENT_OBS_DIM];
            for (d, (&q, &(lo, hi))) in obs.iter().zip(&QPOS_RANGES).enumerate() {
                if !(lo - RANGE_MARGIN..=hi + RANGE_MARGIN).contains(&q) {
                    add(&mut report, row, Rule::JointRange, d, q);
                }
            }
            if row > ep.start {
                let prev = &data.observations[(row - 1) * FULL_OBS_DIM..];
                for d in 0..7 {
                    if !(0.0..=MAX_ARM_JUMP).contains(&(obs[d] - prev[d]).abs()) {
                        add(&mut report, row, Rule::ArmJump, d, obs[d]);
                    }
                }
            }
            let r = data.rewards[row];
            if !(-ACTION_TOLERANCE..=MAX_REWARD + ACTION_TOLERANCE).contains(&r) {
                add(&mut report, row, Rule::Reward, 0, r);
            }
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rest(rows: usize) -> Dataset {
        // Mid-range qpos for every joint; the kettle at its start.
        let mut obs = vec![0.0f32; rows * FULL_OBS_DIM];
        for r in 0..rows {
            for (d, &(lo, hi)) in QPOS_RANGES.iter().enumerate() {
                obs[r * FULL_OBS_DIM + d] = (lo + hi) / 2.0;
            }
        }
        Dataset::new(
            "rest",
            obs,
            vec![0.5; rows * ACTION_DIM],
            vec![1.0; rows],
            vec![false; rows],
            vec![false; rows],
            vec![rows],
        )
        .unwrap()
    }

    #[test]
    fn clean_data_has_no_findings() {
        let r = check(&rest(5));
        assert!(r.is_clean(), "{}", r.summary());
        assert_eq!(r.summary(), "all 5 rows plausible");
    }

    #[test]
    fn each_rule_names_rows_and_values() {
        let mut d = rest(6);
        d.actions[2 * ACTION_DIM + 3] = -97.8;
        d.actions[2 * ACTION_DIM + 4] = 1.0009; // within the tolerance
        d.observations[4 * FULL_OBS_DIM + 22] = 0.3; // microwave past its range and the margin
        d.observations[3 * FULL_OBS_DIM + 1] += 0.6; // arm jump into row 3, and back in row 4
        d.rewards[5] = 12.0;
        let r = check(&d);
        assert_eq!(r.implausible_rows, vec![2, 3, 4, 5]);
        assert_eq!(r.counts, [1, 1, 2, 1]);
        let s = r.summary();
        for needle in
            ["4 of 6 rows", "row 2 actions[3] = -97.8", "row 4 observations[22] = 0.3", "1 rewards outside [0, 7]"]
        {
            assert!(s.contains(needle), "`{needle}` not in {s}");
        }
        // A jump is not counted across an episode boundary.
        let mut d = rest(4);
        d.episode_ends = vec![2, 4];
        d.observations[2 * FULL_OBS_DIM] += 0.6;
        d.observations[3 * FULL_OBS_DIM] += 0.6;
        assert!(check(&d).is_clean(), "{}", check(&d).summary());
    }
}
