//! The planner contract: choose the next skill from the current state with learned models.

use crate::dynamics::SkillDynamics;
use crate::policy::{SkillPolicy, ValueFunction};
use crate::reward::OptimisticReward;
use mosaud_base::metrics::Metrics;
use tch::Tensor;

/// The learned pieces a planner may use, borrowed for one decision.
pub struct PlanningModels<'a> {
    pub dynamics: &'a dyn SkillDynamics,
    pub reward: &'a dyn OptimisticReward,
    pub policy: &'a dyn SkillPolicy,
    pub value: &'a dyn ValueFunction,
}

/// One decision: the skill to execute and what the planner saw.
#[derive(Debug)]
pub struct Plan {
    /// `[Z]` in tanh space, exploration noise included, as it will be stored in the replay.
    pub skill: Tensor,
    /// `[Z]` in tanh space: the same decision before the output noise was added (`skill`
    /// itself for a planner that adds none). TD-MPC2 executes this at evaluation; training
    /// always executes `skill`.
    pub centre: Tensor,
    /// Diagnostics under `planner/` (e.g. elite value, final std).
    pub metrics: Metrics,
}

/// Picks one skill per decision (every H env steps).
///
/// `plan`: `s [S]` (one state, no batch dimension) → a [`Plan`]. Randomness comes from
/// torch's RNG. `reset` is called at each episode start so a planner can drop warm-start
/// state. A planner with state across decisions (a warm start) also implements
/// [`crate::state::Checkpointable`] so that resume continues it exactly.
pub trait Planner {
    fn plan(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> Plan;
    fn reset(&mut self) {}
}
