//! # mosaud-skill-replay
//!
//! The skill-replay check of a pretrained skill model (`mosaud skills replay`): encode each
//! H-step chunk of demo episodes to its posterior mean and run the skill decoder closed-loop
//! in the kitchen from the demo's start state, one skill per H steps
//! ([`mosaud_env::execute_skill`]); count which of the demo's own task completions reappear.
//!
//! - [`options`]: [`ReplayOptions`]: which actions, which skill space, which start.
//! - [`report`]: [`ReplayReport`]: per-task counts, the start used, bit comparisons, the
//!   optional per-step qpos trace and its CSV form.
//! - [`protocol`]: [`replay_skills`], the protocol itself.
//!
//! **Start of each episode.** When the dataset stores each episode's env noise seed (files
//! from `mosaud data generate`), the env is reset with the demo's own seed, which recreates
//! its start state and observation noise exactly (no `set_state`; the first observation is
//! checked against the demo's). Otherwise, or with [`ReplayOptions::fresh_noise`], the env is
//! reset with `seed + e` and `set_state` to the demo's first recorded (noisy) qpos at zero
//! velocity. The report names the start used.

pub mod options;
pub mod protocol;
pub mod report;

pub use options::{ActionSource, ReplayOptions, SkillSpace};
pub use protocol::{ReplayError, replay_skills};
pub use report::{BitComparison, FreshNoiseReason, ReplayReport, StartMode, TaskCount, TraceRow};
