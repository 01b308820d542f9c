//! # mosaud-online
//!
//! The online phase of SUPE (and MoSAUD, once a planner is plugged in), following
//! `reference-algorithm.md` §7: phases (prior skills, then SAC, then RND updates), one skill
//! step in the reference's order, the 50/50 interleaved offline/online batches and the update
//! counts, evaluation every `eval_interval` env steps, and checkpoints that a run resumes
//! from bit for bit.
//!
//! - [`config`]: `[online]` ([`OnlineConfig`]) and the run-size presets.
//! - [`replay`]: the online replay buffer of skill transitions.
//! - [`batches`]: sampling and interleaving the offline and online halves of a SAC round.
//! - [`eval`]: the evaluation protocol of §12; [`eval_planner`]: the same with the planner
//!   picking the skills (`online.eval_policy = "planner"`); [`eval_trained`]: either, on a
//!   trained run's weights outside its schedule (`mosaud eval`).
//! - [`run`]: [`OnlineRun`], the state and one skill step ([`OnlineRun::skill_step`]).
//! - [`checkpoint`]: checkpoints between episodes and exact resume.
//! - [`log`]: `metrics.csv` and `eval.csv`.
//! - [`video`]: evaluation episodes recorded for videos (`online.video_every`, `mosaud render agent`).
//! - [`train`]: driving a run to its end, stop requests, divergence.

pub mod batches;
pub mod checkpoint;
pub mod config;
pub mod diagnostics;
pub mod eval;
pub mod eval_planner;
pub mod eval_trained;
pub mod log;
pub mod planning;
pub mod presets;
pub mod replay;
pub mod run;
pub mod train;
mod updates;
pub mod video;

pub use checkpoint::{Provenance, RunCheckpointError, RunMeta};
pub use config::{EvalPolicy, HighLevelPolicy, OnlineConfig, OnlinePreset, PlanOutput};
pub use planning::{CheckpointedDynamics, CheckpointedPlanner, Planning};
pub use replay::ReplayBuffer;
pub use run::{Counters, OnlineRun, RunInputs, StepReport};
pub use train::{Finish, Progress, TrainError, open_run_dir, train};
