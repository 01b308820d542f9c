//! What MoSAUD adds to the SUPE loop, as trait objects: a skill dynamics model and a planner
//! that acts from `online.planner_start` on. The loop never names a concrete type; the
//! caller (the CLI, through `mosaud_config::planners`) resolves `online.planner` to one.

use mosaud_core::state::Checkpointable;
use mosaud_core::{Planner, PlanningModels, SkillDynamics};
use mosaud_explore::Explore;
use mosaud_sac::SacAgent;

/// A planner whose state (e.g. a warm start) goes into the run's checkpoint.
pub trait CheckpointedPlanner: Planner + Checkpointable {}
impl<T: Planner + Checkpointable> CheckpointedPlanner for T {}

/// A dynamics model whose weights and optimiser state go into the run's checkpoint.
pub trait CheckpointedDynamics: SkillDynamics + Checkpointable {}
impl<T: SkillDynamics + Checkpointable> CheckpointedDynamics for T {}

/// The model-based half of a run.
pub struct Planning {
    pub planner: Box<dyn CheckpointedPlanner>,
    /// D as the planner sees it (pretrained offline or fresh, per `dynamics.offline`).
    pub dynamics: Box<dyn CheckpointedDynamics>,
    /// `dynamics.online`: one D step per skill step from `online.start_training` on the last
    /// SAC round's combined (offline + online) batch, as the reference does (§7.2 step 9).
    pub train_dynamics_online: bool,
    /// The resolved `[planner]` and `[dynamics]` settings, kept in the checkpoint so that a
    /// resume with other settings is refused by key.
    pub settings: serde_json::Value,
    /// The keys of `settings` (dotted, e.g. `dynamics.precision`) that a resume may change;
    /// the rest must equal the checkpoint's.
    pub settings_may_change: Vec<String>,
}

/// What a plan call reads: the run's D, its optimistic reward (r̂ and the RND bonus), and the
/// SAC agent as both the policy and the value function.
pub(crate) fn planning_models<'a>(
    dynamics: &'a dyn CheckpointedDynamics,
    explore: &'a Explore,
    agent: &'a SacAgent,
) -> PlanningModels<'a> {
    PlanningModels { dynamics, reward: explore, policy: agent, value: agent }
}
