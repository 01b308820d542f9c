//! Loading the kitchen MJCF, once per process, and routing MuJoCo's messages to `tracing`.

use crate::assets::AssetDir;
use crate::layout::{N_ROBOT, NQ, NV};
use mosaud_base::EnvError;
use mujoco_rs::prelude::{MjLogMessage, MjModel, MjtLogLevel};
use std::sync::{Arc, Once};

/// Top-level MJCF inside the asset folder.
pub const KITCHEN_MODEL_XML: &str = "kitchen_assets/kitchen_env_model.xml";

/// Loads the kitchen model from a verified asset folder.
///
/// Also installs (once per process) a MuJoCo log handler that turns MuJoCo warnings into
/// `tracing` warnings (target `mujoco`) instead of MuJoCo's default of printing to stdout and
/// appending to `MUJOCO_LOG.TXT` in the working directory.
pub fn load_kitchen_model(assets: &AssetDir) -> Result<MjModel, EnvError> {
    route_mujoco_messages_to_tracing();
    let xml = assets.file(KITCHEN_MODEL_XML);
    MjModel::from_xml(&xml).map_err(|e| EnvError::Simulator(format!("loading {}: {e}", xml.display())))
}

/// Loads the model from the located asset folder ([`AssetDir::locate`]) for sharing between
/// environments and threads (`MjModel` is `Sync`; each env owns its `MjData`).
pub fn load_shared_model() -> Result<Arc<MjModel>, EnvError> {
    let model = load_kitchen_model(&AssetDir::locate()?)?;
    check_kitchen_sizes(&model)?;
    Ok(Arc::new(model))
}

/// Refuses a model that is not the kitchen (the env indexes qpos by the D4RL layout).
pub fn check_kitchen_sizes(model: &MjModel) -> Result<(), EnvError> {
    let m = model.ffi();
    if (m.nq as usize, m.nv as usize, m.nu as usize) != (NQ, NV, N_ROBOT) {
        return Err(EnvError::Simulator(format!(
            "model has nq {}, nv {}, nu {}; the kitchen needs nq {NQ}, nv {NV}, nu {N_ROBOT}",
            m.nq, m.nv, m.nu
        )));
    }
    Ok(())
}

/// The version string reported by the linked MuJoCo library (e.g. `3.17.0`).
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}

fn mujoco_log_handler(message: &MjLogMessage) {
    let body = message.body().unwrap_or("");
    match message.level() {
        MjtLogLevel::mjLOG_ERROR => tracing::error!(target: "mujoco", "{} {}", message.subject(), body),
        MjtLogLevel::mjLOG_WARNING => tracing::warn!(target: "mujoco", "{} {}", message.subject(), body),
        // MuJoCo's info messages are compiler timings and the like: debug detail, not news.
        MjtLogLevel::mjLOG_INFO => tracing::debug!(target: "mujoco", "{} {}", message.subject(), body),
        _ => tracing::debug!(target: "mujoco", "{} {}", message.subject(), body),
    }
}

pub(crate) fn route_mujoco_messages_to_tracing() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: mujoco-rs asks that no other thread use MuJoCo during this call. Every MuJoCo
        // user in this crate gets its model from `load_kitchen_model`, which runs this first,
        // and `Once` blocks concurrent callers until it has finished.
        unsafe { mujoco_rs::prelude::set_log_handler(mujoco_log_handler) };
    });
}
