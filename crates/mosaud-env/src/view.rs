//! The kitchen as a camera sees it: a copy of the MJCF for rendering only, with an offscreen
//! buffer of the requested size and the [`TASKS_CAMERA`] framing the arm and the four
//! kitchen-complete/-partial targets (microwave, kettle, light switch, slide cabinet).
//!
//! The copy is compiled from the same verified asset folder as the simulation model, through
//! `MjSpec` so that the asset files stay untouched (their SHA-256 manifest is checked). A
//! camera is a frame in the world body and nothing else, so the compiled model has the
//! simulation model's sizes (`nq`, `nv`, `nu`) and dynamics; rendering uses its own `MjData`
//! of this model and never the simulation's.

use crate::assets::AssetDir;
use crate::model::{KITCHEN_MODEL_XML, check_kitchen_sizes, route_mujoco_messages_to_tracing};
use mosaud_base::EnvError;
use mujoco_rs::prelude::{MjModel, MjSpec, SpecItem};

/// Name of the camera added to the render model; the default view of `mosaud render`.
pub const TASKS_CAMERA: &str = "tasks";

/// A camera pose as MuJoCo's free camera describes it: the point looked at, the distance to
/// it, the azimuth and elevation of the view direction (degrees) and the vertical field of
/// view (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    pub lookat: [f64; 3],
    pub distance: f64,
    pub azimuth: f64,
    pub elevation: f64,
    pub fovy: f64,
}

/// [`TASKS_CAMERA`]: behind the robot's left shoulder and above it, looking down at the
/// counter: the microwave on the left, the kettle on the stove in the middle above the arm,
/// the light switch on the hood, the slide cabinet at the top right.
pub const TASKS_POSE: CameraPose =
    CameraPose { lookat: [-0.3, 0.6, 2.05], distance: 2.1, azimuth: 80.0, elevation: -40.0, fovy: 55.0 };

impl CameraPose {
    /// The camera's position and orientation (MuJoCo quaternion w, x, y, z): it looks along
    /// its −z axis with +y up, like MuJoCo's free camera with these angles.
    pub fn pos_quat(&self) -> ([f64; 3], [f64; 4]) {
        let (az, el) = (self.azimuth.to_radians(), self.elevation.to_radians());
        let forward = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
        let pos = std::array::from_fn(|i| self.lookat[i] - self.distance * forward[i]);
        let x = [az.sin(), -az.cos(), 0.0];
        let z = forward.map(|f| -f);
        // y = z × x.
        let y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]];
        (pos, quat_from_axes(x, y, z))
    }
}

/// The unit quaternion of the rotation whose matrix has columns `x`, `y`, `z`.
fn quat_from_axes(x: [f64; 3], y: [f64; 3], z: [f64; 3]) -> [f64; 4] {
    // Shepperd's method on the matrix m[row][col].
    let m = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
    let trace = m[0][0] + m[1][1] + m[2][2];
    let q = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [(m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [(m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [(m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// Offscreen buffer and quality of the render model. The defaults draw fast in software
/// (about 40 ms of CPU a frame at 480×360, 25 frames/s on 2 cores): no multisampling, no
/// shadows, no reflections. [`ViewOptions::full_quality`] keeps what the MJCF asks for (8
/// samples, four shadow-casting lights, reflective cabinets) at about 1 s of CPU a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ViewOptions {
    /// Offscreen buffer size in pixels: the largest image the renderer can produce.
    pub width: u32,
    pub height: u32,
    /// Multisamples per pixel of the offscreen buffer (antialiasing).
    pub samples: u32,
    /// Whether the lights cast shadows (one extra pass over the scene per light).
    pub shadows: bool,
    /// Whether reflective materials reflect (an extra pass per reflecting surface).
    pub reflections: bool,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self { width: 480, height: 360, samples: 0, shadows: false, reflections: false }
    }
}

impl ViewOptions {
    /// The MJCF's own quality at the given size.
    pub fn full_quality(width: u32, height: u32) -> Self {
        Self { width, height, samples: 8, shadows: true, reflections: true }
    }
}

/// Loads the render model: the kitchen MJCF with `options`' offscreen buffer and quality and
/// the [`TASKS_CAMERA`] (the MJCF's own `left_cap` and `right_cap` stay available).
pub fn load_view_model(assets: &AssetDir, options: ViewOptions) -> Result<MjModel, EnvError> {
    route_mujoco_messages_to_tracing();
    let xml = assets.file(KITCHEN_MODEL_XML);
    let fail = |what: &str, e: &dyn std::fmt::Display| EnvError::Simulator(format!("{what} {}: {e}", xml.display()));
    let mut spec = MjSpec::from_xml(&xml).map_err(|e| fail("parsing", &e))?;
    if options.width == 0 || options.height == 0 {
        return Err(EnvError::Config(format!(
            "render size {}x{}: both sides must be at least 1 pixel",
            options.width, options.height
        )));
    }
    let to_i32 = |v: u32| i32::try_from(v).unwrap_or(i32::MAX);
    // SAFETY: only plain visual settings are written, which MuJoCo reads when a rendering
    // context is made; no size or address of the spec changes.
    let visual = unsafe { &mut spec.ffi_mut().visual };
    visual.global.offwidth = to_i32(options.width);
    visual.global.offheight = to_i32(options.height);
    visual.quality.offsamples = to_i32(options.samples);
    let (pos, quat) = TASKS_POSE.pos_quat();
    let camera = spec.world_body_mut().add_camera();
    camera.with_name(TASKS_CAMERA).with_pos(pos).with_quat(quat).set_fovy(TASKS_POSE.fovy);
    let mut model = spec.compile().map_err(|e| fail("compiling", &e))?;
    check_kitchen_sizes(&model)?;
    // SAFETY: the loops stay inside the `nlight` and `nmat` entries of the two arrays, and
    // both hold plain rendering settings that no size or address depends on.
    unsafe {
        let m = model.ffi_mut();
        for i in 0..usize::try_from(m.nlight).unwrap_or(0) {
            *m.light_castshadow.add(i) &= options.shadows;
        }
        if !options.reflections {
            for i in 0..usize::try_from(m.nmat).unwrap_or(0) {
                *m.mat_reflectance.add(i) = 0.0;
            }
        }
    }
    Ok(model)
}

/// [`load_view_model`] from the located asset folder ([`AssetDir::locate`]).
pub fn load_located_view_model(options: ViewOptions) -> Result<MjModel, EnvError> {
    load_view_model(&AssetDir::locate()?, options)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pose_looks_at_its_point_with_y_up() {
        let pose = CameraPose { lookat: [1.0, 2.0, 3.0], distance: 2.0, azimuth: 90.0, elevation: 0.0, fovy: 45.0 };
        let (pos, q) = pose.pos_quat();
        for (a, b) in pos.iter().zip([1.0, 0.0, 3.0]) {
            assert!((a - b).abs() < 1e-12, "{pos:?}");
        }
        // Azimuth 90°, level: the camera looks along +y, so its −z axis is +y and its y axis is
        // world z: a rotation of +90° about x.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (a, b) in q.iter().zip([h, h, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-12, "{q:?}");
        }
        let (_, q) = TASKS_POSE.pos_quat();
        assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
