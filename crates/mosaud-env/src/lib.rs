//! # mosaud-env
//!
//! The D4RL FrankaKitchen benchmark on the gymnasium-robotics 1.4.2 MJCF assets, which load in
//! MuJoCo 3.17 (the D4RL XML does not). Facts and numbers: `shared/docs/kitchen-env.md`.
//!
//! - [`assets`]: finds and verifies the asset folder that `cargo xtask setup` extracts.
//! - [`model`]: loads the kitchen model and reports the linked MuJoCo version.

pub mod assets;
pub mod model;

pub use assets::{AssetDir, KITCHEN_ASSET_MANIFEST};
pub use model::{load_kitchen_model, mujoco_version, KITCHEN_MODEL_XML};
