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
//! - observation noise comes from [`mosaud_base::rng::Xoshiro256`], seeded by `reset`.
//! - [`kitchen`]: [`KitchenEnv`], the [`mosaud_base::Env`] implementation.
//! - [`skill`]: running a low-level policy for H steps with a fixed skill.
//! - [`eval`]: evaluation episodes spread over threads, identical to serial.
//! - [`view`]: the render model (offscreen buffer, the `tasks` camera) for `mosaud-render`.
//!
//! Usage (marked `ignore` because doctest binaries cannot find libtorch/MuJoCo through the
//! workspace run paths; the same code runs as the `usage_example` integration test):
//!
//! ```ignore
//! use mosaud_base::Env;
//! use mosaud_env::{evaluate, execute_skill, load_shared_model, EvalOptions, KitchenConfig, KitchenEnv};
//!
//! # fn main() -> Result<(), mosaud_base::EnvError> {
//! let model = load_shared_model()?; // verified assets, loaded once, shared by every env
//! let mut env = KitchenEnv::with_model(model.clone(), KitchenConfig::default())?;
//! let s0 = env.reset(7)?; // 30-d agent observation (goal block masked)
//! let decoder = |obs: &[f32], skill: &[f32]| vec![0.1 * skill[0] - 0.01 * obs[0]; 9];
//! let out = execute_skill(&mut env, &s0, &[0.5; 8], 4, 0.99, decoder)?;
//! println!("R = {}, mask = {}, done = {}", out.transition.reward, out.transition.mask, out.transition.done);
//!
//! // Ten eval episodes on two threads, one policy worker each; identical to `threads: 1`.
//! let seeds: Vec<u64> = (43..53).collect();
//! let results = evaluate(&model, &KitchenConfig::default(), &seeds, EvalOptions { threads: 2 }, || |_seed| {
//!     |_obs: &[f32]| vec![0.0f32; 9]
//! })?;
//! println!("mean return {}", mosaud_env::eval::mean_return(&results));
//! # Ok(())
//! # }
//! ```

pub mod assets;
pub mod config;
pub mod control;
pub mod eval;
pub mod kitchen;
pub mod layout;
pub mod model;
pub mod skill;
pub mod tasks;
pub mod view;

pub use assets::{AssetDir, KITCHEN_ASSET_MANIFEST};
pub use config::{KitchenConfig, RewardMode, TaskSelection};
pub use eval::{EpisodePolicy, EpisodeResult, EvalOptions, evaluate, run_episode_observed};
pub use kitchen::{KitchenEnv, KitchenInfo};
pub use model::{KITCHEN_MODEL_XML, load_kitchen_model, load_shared_model, mujoco_version};
pub use skill::{SkillOutcome, execute_skill};
pub use tasks::{BONUS_THRESH, KitchenTask, TaskMask, TaskSetName};
pub use view::{TASKS_CAMERA, ViewOptions, load_view_model};
