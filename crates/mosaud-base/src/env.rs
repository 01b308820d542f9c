//! The environment contract.

use crate::error::EnvError;

/// Result of one low-level step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step<I> {
    /// Agent observation after the step, length [`Env::observation_dim`].
    pub observation: Vec<f32>,
    /// Reward of this step (its meaning depends on the environment's reward mode).
    pub reward: f32,
    /// The episode ended by the task's own logic (e.g. all kitchen tasks done): mask 0.
    pub terminated: bool,
    /// The episode was cut by the time limit: the state is not terminal, bootstrap through it.
    pub truncated: bool,
    /// Environment-specific details (per-task completion for kitchen).
    pub info: I,
}

impl<I> Step<I> {
    /// The episode is over, for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// An episodic environment with continuous actions.
///
/// Contract:
/// - `reset(seed)` starts an episode; the same seed gives the same episode bit for bit
///   (together with the same actions). The environment owns its RNG; it never touches torch's.
/// - `step(action)` takes exactly [`Env::action_dim`] finite values in `[-1, 1]` (values
///   outside are clipped, non-finite values are an error: [`EnvError::NonFiniteAction`]).
/// - After a step with `terminated || truncated`, `step` returns [`EnvError::EpisodeOver`]
///   until the next `reset`.
/// - A diverged simulation ends the episode with [`EnvError::Diverged`] instead of returning
///   NaN observations.
pub trait Env: Send {
    /// Per-step details returned with each [`Step`].
    type Info: Clone + Send + std::fmt::Debug;

    /// Length of the agent observation.
    fn observation_dim(&self) -> usize;
    /// Length of the action vector.
    fn action_dim(&self) -> usize;
    /// Time limit in steps (truncation happens at this step count).
    fn max_episode_steps(&self) -> usize;
    /// Start a new episode; returns the first agent observation.
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError>;
    /// Advance one step.
    fn step(&mut self, action: &[f32]) -> Result<Step<Self::Info>, EnvError>;
}

/// Checks an action's length and finiteness; shared by implementations so the errors match.
pub fn validate_action(action: &[f32], expected: usize) -> Result<(), EnvError> {
    if action.len() != expected {
        return Err(EnvError::ActionLength { expected, got: action.len() });
    }
    if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EnvError::NonFiniteAction { index, value });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_action_names_the_problem() {
        assert!(validate_action(&[0.0; 9], 9).is_ok());
        let e = validate_action(&[0.0; 8], 9).unwrap_err().to_string();
        assert!(e.contains("8 entries") && e.contains("expected 9"), "{e}");
        let mut a = [0.0f32; 9];
        a[4] = f32::NAN;
        let e = validate_action(&a, 9).unwrap_err().to_string();
        assert!(e.contains("action[4]") && e.contains("NaN"), "{e}");
    }
}
