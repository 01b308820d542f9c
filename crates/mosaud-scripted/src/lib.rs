//! # mosaud-scripted
//!
//! Scripted play data for the kitchen, standing in for the unobtainable D4RL teleop demos
//! (`kitchen-env.md` §13.4, §14):
//!
//! - [`scene`]: privileged poses the controllers aim at (sites, kettle, hinge axes);
//! - [`arm`]: the shared Cartesian control law, turned into D4RL velocity actions;
//! - [`phase`]: one waypoint-with-exit step of a state machine;
//! - [`style`]: per-episode randomisation from the seed;
//! - [`subtasks`]: a state machine per subtask;
//! - [`episode`]: running a plan in a [`mosaud_env::KitchenEnv`] and recording it;
//! - [`plans`]: the original demo folders' plans and counts;
//! - [`generate`]: parallel, seed-deterministic assembly of kitchen-complete/-partial/-mixed;
//! - [`stats`]: the dataset report of `mosaud data stats`;
//! - [`plot`]: its PNG (no system fonts needed).

pub mod arm;
pub mod episode;
pub mod generate;
pub mod phase;
pub mod plans;
pub mod plot;
pub mod scene;
pub mod stats;
pub mod style;
pub mod subtasks;

pub use episode::{Episode, EpisodeError, ScriptedKitchen};
pub use generate::{EndMarker, GenerateSpec, GenerationReport, generate};
