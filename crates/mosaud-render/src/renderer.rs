//! [`KitchenRenderer`]: a kitchen state (its 30 qpos entries) in, an RGB [`Frame`] out.
//!
//! The renderer owns the render model ([`mosaud_env::view`]: the kitchen MJCF with an
//! offscreen buffer of the image size and the `tasks` camera) and its own `MjData`. A state is
//! copied into that `MjData`, which is brought up to date by forward kinematics
//! (`mj_fwdKinematics`: body, camera and light poses) and drawn. The simulation's `MjData` is
//! never touched, so rendering cannot change a trajectory.
//!
//! The OpenGL context belongs to the thread that made it: use a renderer on one thread.

use crate::camera::{DEFAULT_CAMERA, body_position, camera_id, project, site_position};
use crate::egl;
use crate::error::RenderError;
use crate::frame::Frame;
use mosaud_env::layout::NQ;
use mosaud_env::view::{ViewOptions, load_located_view_model};
use mujoco_rs::prelude::{MjData, MjModel, MjvCamera};
use mujoco_rs::renderer::{MjRenderer, RendererError};
use std::sync::Arc;

/// Image size and camera.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RenderOptions {
    pub width: u32,
    pub height: u32,
    /// A camera of the render model: `tasks` (the default), or the MJCF's `left_cap` or
    /// `right_cap`.
    pub camera: String,
    /// The MJCF's own quality (8× multisampling, shadows, reflections) instead of the fast
    /// default; about 25 times slower in software ([`ViewOptions::full_quality`]).
    pub full_quality: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { width: 480, height: 360, camera: DEFAULT_CAMERA.into(), full_quality: false }
    }
}

/// The largest side a frame may have (MuJoCo's offscreen buffers, and GIF's 16-bit sizes).
pub const MAX_SIDE: u32 = 4096;

/// Draws kitchen states from a fixed camera.
pub struct KitchenRenderer {
    renderer: MjRenderer,
    data: MjData<Arc<MjModel>>,
    camera: usize,
    options: RenderOptions,
}

impl std::fmt::Debug for KitchenRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KitchenRenderer").field("options", &self.options).finish_non_exhaustive()
    }
}

/// A renderer error with the chain of its causes (mujoco-rs' own messages are terse).
fn describe(e: &RendererError) -> String {
    let mut s = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(cause) = source {
        s += &format!(": {cause}");
        source = cause.source();
    }
    s
}

impl KitchenRenderer {
    /// Checks the system libraries ([`egl::check_libraries`]), loads the render model and opens
    /// the offscreen context.
    pub fn new(options: &RenderOptions) -> Result<Self, RenderError> {
        let (width, height) = (options.width, options.height);
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(RenderError::Size { width, height, why: format!("each side must be 1 to {MAX_SIDE} pixels") });
        }
        egl::check_libraries()?;
        let view = match options.full_quality {
            true => ViewOptions::full_quality(width, height),
            false => ViewOptions { width, height, ..ViewOptions::default() },
        };
        let model = Arc::new(load_located_view_model(view)?);
        let camera = camera_id(&model, &options.camera)?;
        let renderer = MjRenderer::builder()
            .width(width)
            .height(height)
            .camera(MjvCamera::new_fixed(camera))
            .build(&model)
            .map_err(|e| match e {
                RendererError::GlutinError(_) => RenderError::NoContext { detail: describe(&e), install: egl::INSTALL },
                other => RenderError::Renderer(describe(&other)),
            })?;
        let data = MjData::try_new(model).map_err(|e| RenderError::Renderer(format!("allocating MjData: {e}")))?;
        Ok(Self { renderer, data, camera, options: options.clone() })
    }

    pub fn options(&self) -> &RenderOptions {
        &self.options
    }

    /// Puts `qpos` (the kitchen's 30 entries) into the renderer's own state and updates the
    /// poses; `index` names the state in errors.
    pub fn set_state(&mut self, qpos: &[f64], index: usize) -> Result<(), RenderError> {
        if qpos.len() != NQ {
            return Err(RenderError::State {
                index,
                detail: format!("{} qpos entries, the kitchen has {NQ}", qpos.len()),
            });
        }
        if let Some(i) = qpos.iter().position(|v| !v.is_finite()) {
            return Err(RenderError::State { index, detail: format!("qpos[{i}] is {}", qpos[i]) });
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.forward_kinematics();
        Ok(())
    }

    /// Draws the state of the last [`KitchenRenderer::set_state`].
    pub fn draw(&mut self) -> Result<Frame, RenderError> {
        let fail = |e: RendererError| RenderError::Renderer(describe(&e));
        self.renderer.sync_data(&mut self.data).map_err(fail)?;
        self.renderer.render().map_err(fail)?;
        let rgb = self.renderer.rgb_flat().ok_or_else(|| RenderError::Renderer("RGB output is off".into()))?;
        Ok(Frame { width: self.options.width, height: self.options.height, rgb: rgb.to_vec() })
    }

    /// [`KitchenRenderer::set_state`] then [`KitchenRenderer::draw`].
    pub fn render(&mut self, qpos: &[f64], index: usize) -> Result<Frame, RenderError> {
        self.set_state(qpos, index)?;
        self.draw()
    }

    /// Where the origin of body `name` is drawn in the current state's image (pixels, x right,
    /// y down); `None` for an unknown body or one behind the camera.
    pub fn body_pixel(&self, name: &str) -> Option<(f64, f64)> {
        self.pixel_of(body_position(&self.data, name)?)
    }

    /// Where site `name` is drawn in the current state's image, as [`Self::body_pixel`].
    pub fn site_pixel(&self, name: &str) -> Option<(f64, f64)> {
        self.pixel_of(site_position(&self.data, name)?)
    }

    /// Where the world point `p` is drawn (pixels); `None` behind the camera.
    pub fn pixel_of(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        project(&self.data, self.camera, p, self.options.width, self.options.height)
    }
}
