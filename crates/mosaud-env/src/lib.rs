//! # mosaud-env
//!
//! The D4RL FrankaKitchen benchmark on the gymnasium-robotics 1.4.2 MJCF assets, which load in
//! MuJoCo 3.17 (the D4RL XML does not). Facts and numbers: `shared/docs/kitchen-env.md`.
//!
//! - [`assets`]: finds and verifies the asset folder that `cargo xtask setup` extracts.
//! - [`model`]: loads the kitchen model (shareable `Arc<MjModel>`), MuJoCo messages → tracing.
//! - [`layout`]: qpos layout, D4RL `init_qpos`, observation noise amplitudes.
//! - [`control`]: D4RL's velocity-action → position-servo mapping and its bounds.
//! - [`tasks`]: the seven tasks, thresholds, goals and named task sets.
//! - [`config`]: [`KitchenConfig`] (TOML) and the reward modes.
//! - [`rng`]: the env's own noise RNG (xoshiro256**).
//! - [`kitchen`]: [`KitchenEnv`], the [`mosaud_core::Env`] implementation.
//! - [`skill`]: running a low-level policy for H steps with a fixed skill.
//! - [`eval`]: evaluation episodes spread over threads, identical to serial.

pub mod assets;
pub mod config;
pub mod control;
pub mod eval;
pub mod kitchen;
pub mod layout;
pub mod model;
pub mod rng;
pub mod skill;
pub mod tasks;

pub use assets::{AssetDir, KITCHEN_ASSET_MANIFEST};
pub use config::{KitchenConfig, RewardMode, TaskSelection};
pub use eval::{evaluate, EpisodeResult, EvalOptions};
pub use kitchen::{KitchenEnv, KitchenInfo};
pub use model::{load_kitchen_model, load_shared_model, mujoco_version, KITCHEN_MODEL_XML};
pub use skill::{execute_skill, SkillOutcome};
pub use tasks::{KitchenTask, TaskMask, TaskSetName, BONUS_THRESH};
