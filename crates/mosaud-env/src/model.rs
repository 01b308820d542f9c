//! Loading the kitchen MJCF.

use crate::assets::AssetDir;
use mosaud_core::EnvError;
use mujoco_rs::prelude::MjModel;

/// Top-level MJCF inside the asset folder.
pub const KITCHEN_MODEL_XML: &str = "kitchen_assets/kitchen_env_model.xml";

/// Loads the kitchen model from a verified asset folder.
pub fn load_kitchen_model(assets: &AssetDir) -> Result<MjModel, EnvError> {
    let xml = assets.file(KITCHEN_MODEL_XML);
    MjModel::from_xml(&xml).map_err(|e| EnvError::Simulator(format!("loading {}: {e}", xml.display())))
}

/// The version string reported by the linked MuJoCo library (e.g. `3.17.0`).
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}
