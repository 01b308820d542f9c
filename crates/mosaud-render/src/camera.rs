//! Choosing a camera of the render model by name, and where a world point lands in its image.

use crate::error::RenderError;
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use std::sync::Arc;

/// The camera `mosaud render` uses unless told otherwise: the one the render model adds
/// ([`mosaud_env::view::TASKS_CAMERA`]).
pub const DEFAULT_CAMERA: &str = mosaud_env::view::TASKS_CAMERA;

/// The names of the model's cameras, in id order.
pub fn camera_names(model: &MjModel) -> Vec<String> {
    (0..model.ffi().ncam as usize)
        .map(|i| model.id_to_name(MjtObjBase::mjOBJ_CAMERA, i).unwrap_or("").to_string())
        .collect()
}

/// The id of camera `name`; an unknown name lists the cameras there are.
pub fn camera_id(model: &MjModel, name: &str) -> Result<usize, RenderError> {
    model
        .name_to_id(MjtObjBase::mjOBJ_CAMERA, name)
        .ok_or_else(|| RenderError::UnknownCamera { name: name.into(), available: camera_names(model).join(", ") })
}

/// Pixel coordinates (x right, y down; may lie outside the image) of the world point `p` in
/// the `width`×`height` image of fixed camera `cam` in `data` (after kinematics); `None`
/// when the point is behind the camera.
pub fn project(data: &MjData<Arc<MjModel>>, cam: usize, p: [f64; 3], width: u32, height: u32) -> Option<(f64, f64)> {
    let pos = data.cam_xpos()[cam];
    let m = data.cam_xmat()[cam];
    let d = [p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]];
    // Camera-frame coordinates: the columns of xmat (row major) are the camera axes.
    let axis = |k: usize| m[k] * d[0] + m[3 + k] * d[1] + m[6 + k] * d[2];
    let (xc, yc, zc) = (axis(0), axis(1), axis(2));
    if zc >= 0.0 {
        return None;
    }
    let fovy = data.model().cam_fovy()[cam].to_radians();
    let f = f64::from(height) / 2.0 / (fovy / 2.0).tan();
    Some((f64::from(width) / 2.0 + f * xc / -zc, f64::from(height) / 2.0 - f * yc / -zc))
}

/// The world position of body `name` in `data`, if the model has it.
pub fn body_position(data: &MjData<Arc<MjModel>>, name: &str) -> Option<[f64; 3]> {
    let id = data.model().name_to_id(MjtObjBase::mjOBJ_BODY, name)?;
    Some(data.xpos()[id])
}

/// The world position of site `name` in `data`, if the model has it.
pub fn site_position(data: &MjData<Arc<MjModel>>, name: &str) -> Option<[f64; 3]> {
    let id = data.model().name_to_id(MjtObjBase::mjOBJ_SITE, name)?;
    Some(data.site_xpos()[id])
}
