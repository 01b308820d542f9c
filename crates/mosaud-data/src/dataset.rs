//! The in-memory dataset type.

use std::ops::Range;

pub use mosaud_base::kitchen_dims::{ACTION_DIM, AGENT_OBS_DIM, FULL_OBS_DIM};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("dataset `{name}`: {}", self.detail())]
    Length { name: String, field: &'static str, got: usize, expected: usize, rows: usize, width: usize },
    #[error("dataset `{name}`: {}", self.detail())]
    NonFinite { name: String, field: &'static str, row: usize },
    #[error("dataset `{name}`: {}", self.detail())]
    Episodes { name: String, detail: String },
}

impl DatasetError {
    /// The problem without the dataset's name (for messages that already name the file).
    pub fn detail(&self) -> String {
        match self {
            Self::Length { field, got, expected, rows, width, .. } => {
                format!("field `{field}` has {got} values, expected {expected} ({rows} rows × {width})")
            }
            Self::NonFinite { field, row, .. } => format!("field `{field}` row {row} holds a non-finite value"),
            Self::Episodes { detail, .. } => format!("episode boundaries are invalid: {detail}"),
        }
    }
}

/// Offline trajectories, row-major, with episode boundaries.
///
/// Row `i` is the observation *before* action `i`; `rewards[i]` follows action `i`.
/// `episode_ends` holds the exclusive end row of every episode, strictly increasing, the
/// last one equal to [`Dataset::len`]. `terminals`/`timeouts` are kept as the file stored
/// them (they are *not* the source of episode boundaries: see `reference-algorithm.md` §3.1).
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// A name for messages (file name or dataset id).
    pub name: String,
    /// `[N, FULL_OBS_DIM]`.
    pub observations: Vec<f32>,
    /// `[N, ACTION_DIM]`.
    pub actions: Vec<f32>,
    /// `[N]`.
    pub rewards: Vec<f32>,
    /// `[N]`.
    pub terminals: Vec<bool>,
    /// `[N]`.
    pub timeouts: Vec<bool>,
    /// Exclusive end row of each episode.
    pub episode_ends: Vec<usize>,
}

impl Dataset {
    /// Builds and validates a dataset.
    pub fn new(
        name: impl Into<String>,
        observations: Vec<f32>,
        actions: Vec<f32>,
        rewards: Vec<f32>,
        terminals: Vec<bool>,
        timeouts: Vec<bool>,
        episode_ends: Vec<usize>,
    ) -> Result<Self, DatasetError> {
        let d = Self { name: name.into(), observations, actions, rewards, terminals, timeouts, episode_ends };
        d.validate()?;
        Ok(d)
    }

    /// Checks lengths, finiteness and boundaries; every error names the field.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let n = self.rewards.len();
        let name = || self.name.clone();
        let check_len = |field: &'static str, got: usize, width: usize| {
            if got != n * width {
                return Err(DatasetError::Length { name: name(), field, got, expected: n * width, rows: n, width });
            }
            Ok(())
        };
        check_len("observations", self.observations.len(), FULL_OBS_DIM)?;
        check_len("actions", self.actions.len(), ACTION_DIM)?;
        check_len("terminals", self.terminals.len(), 1)?;
        check_len("timeouts", self.timeouts.len(), 1)?;
        for (field, data, width) in [
            ("observations", &self.observations, FULL_OBS_DIM),
            ("actions", &self.actions, ACTION_DIM),
            ("rewards", &self.rewards, 1),
        ] {
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(DatasetError::NonFinite { name: name(), field, row: i / width });
            }
        }
        let bad = |detail: String| Err(DatasetError::Episodes { name: name(), detail });
        if n == 0 {
            return if self.episode_ends.is_empty() {
                Ok(())
            } else {
                bad("episodes given for an empty dataset".into())
            };
        }
        if self.episode_ends.last() != Some(&n) {
            return bad(format!("the last episode must end at row {n}, got {:?}", self.episode_ends.last()));
        }
        let mut start = 0;
        for &end in &self.episode_ends {
            if end <= start {
                return bad(format!("episode ends must increase strictly, got {end} after {start}"));
            }
            start = end;
        }
        Ok(())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Row ranges of the episodes, in order.
    pub fn episodes(&self) -> Vec<Range<usize>> {
        let mut start = 0;
        self.episode_ends
            .iter()
            .map(|&end| {
                let r = start..end;
                start = end;
                r
            })
            .collect()
    }

    /// Full 60-d observation of row `i`.
    pub fn observation(&self, i: usize) -> &[f32] {
        &self.observations[i * FULL_OBS_DIM..(i + 1) * FULL_OBS_DIM]
    }

    /// What the agent sees of row `i` (goal block dropped).
    pub fn agent_observation(&self, i: usize) -> &[f32] {
        &self.observation(i)[..AGENT_OBS_DIM]
    }

    /// Action of row `i`.
    pub fn action(&self, i: usize) -> &[f32] {
        &self.actions[i * ACTION_DIM..(i + 1) * ACTION_DIM]
    }

    /// Episode boundaries from `terminals` and `timeouts` (each marks the last row of an
    /// episode), for files that carry no explicit boundaries.
    pub fn ends_from_flags(terminals: &[bool], timeouts: &[bool]) -> Vec<usize> {
        let n = terminals.len();
        let mut ends: Vec<usize> =
            (0..n).filter(|&i| terminals[i] || timeouts.get(i).copied().unwrap_or(false)).map(|i| i + 1).collect();
        if n > 0 && ends.last() != Some(&n) {
            ends.push(n);
        }
        ends
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny(rows: usize, ends: Vec<usize>) -> Result<Dataset, DatasetError> {
        Dataset::new(
            "tiny",
            vec![0.0; rows * FULL_OBS_DIM],
            vec![0.0; rows * ACTION_DIM],
            vec![0.0; rows],
            vec![false; rows],
            vec![false; rows],
            ends,
        )
    }

    #[test]
    fn episodes_and_validation() {
        let d = tiny(5, vec![2, 5]).unwrap();
        assert_eq!(d.episodes(), vec![0..2, 2..5]);
        assert!(tiny(5, vec![2, 4]).unwrap_err().to_string().contains("row 5"));
        assert!(tiny(5, vec![3, 3, 5]).unwrap_err().to_string().contains("strictly"));
        let mut d = tiny(3, vec![3]).unwrap();
        d.actions[ACTION_DIM + 2] = f32::NAN;
        let e = d.validate().unwrap_err().to_string();
        assert!(e.contains("`actions`") && e.contains("row 1"), "{e}");
        d.actions.pop();
        assert!(d.validate().unwrap_err().to_string().contains("`actions` has 26 values"));
    }

    #[test]
    fn ends_from_flags_closes_the_last_episode() {
        let t = [false, true, false, false];
        let o = [false, false, false, false];
        assert_eq!(Dataset::ends_from_flags(&t, &o), vec![2, 4]);
    }
}
