//! The planner contract: choose the next skill from the current state with learned models.

use crate::dynamics::SkillDynamics;
use crate::policy::{SkillPolicy, ValueFunction};
use crate::reward::OptimisticReward;
use tch::Tensor;

/// The learned pieces a planner may use, borrowed for one decision.
pub struct PlanningModels<'a> {
    pub dynamics: &'a dyn SkillDynamics,
    pub reward: &'a dyn OptimisticReward,
    pub policy: &'a dyn SkillPolicy,
    pub value: &'a dyn ValueFunction,
}

/// Picks one skill per decision (every H env steps).
///
/// `plan`: `s [S]` (one state, no batch dimension) → skill `[Z]` in tanh space, the skill to
/// execute (exploration noise included, as it will be stored in the replay). Randomness comes
/// from torch's RNG. `reset` is called at each episode start so a planner can drop warm-start
/// state.
pub trait Planner {
    fn plan(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> Tensor;
    fn reset(&mut self) {}
}
