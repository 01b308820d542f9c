//! # mosaud-render
//!
//! Headless videos of kitchen episodes: dataset demos, skill replays and trained agents
//! (`mosaud render`, and `online.video_every` during training).
//!
//! - [`egl`]: the system libraries headless rendering needs (Mesa's software renderer
//!   through EGL: no display, no GPU), checked with the one install line.
//! - [`renderer`]: [`KitchenRenderer`], a state (30 qpos entries) in, an RGB [`Frame`] out,
//!   through its own `MjData` of the render model ([`mosaud_env::view`]), so rendering never
//!   touches a simulation.
//! - [`camera`]: cameras by name (`tasks` by default), projecting world points to pixels.
//! - [`shots`]: [`Shot`]s, a state and its [`Caption`] (step, skill, task completions), from a
//!   running env ([`Recorder`]) or recorded states ([`shots_from_states`], [`dataset_states`]).
//! - [`overlay`]: the caption drawn in a frame's corner (embedded DejaVu Sans).
//! - [`clip`]: shots to frames, panels side by side, into a [`clip::FrameSink`].
//! - [`gif_out`], [`video`]: GIF (global palette, delta frames) and MP4 (`ffmpeg` on PATH)
//!   at 12.5 frames per second, the kitchen's control rate.
//! - [`tensorboard`]: an animated GIF as a TensorBoard image event.
//!
//! ```ignore
//! use mosaud_render::{RenderOptions, shots_from_states, write_video};
//! let states: Vec<Vec<f64>> = mosaud_render::dataset_states(&dataset, 0)?;
//! let shots = shots_from_states("demo 0", &states, None);
//! write_video("demo.gif".as_ref(), &RenderOptions::default(), &[shots], 1)?;
//! ```

pub mod camera;
pub mod clip;
pub mod egl;
pub mod error;
pub mod frame;
pub mod gif_out;
pub mod overlay;
pub mod renderer;
pub mod shots;
pub mod tensorboard;
pub mod video;

pub use clip::{FrameSink, gif_bytes, render_panels, write_video};
pub use error::RenderError;
pub use frame::{Frame, Rect};
pub use renderer::{KitchenRenderer, RenderOptions};
pub use shots::{Caption, Recorder, Shot, shots_from_states, thin};
pub use video::{VideoOut, VideoSummary};

/// The states of episode `episode` of `dataset`: the first 30 entries (robot and object qpos,
/// noisy as recorded) of each of its observations.
pub fn dataset_states(dataset: &mosaud_data::Dataset, episode: usize) -> Result<Vec<Vec<f64>>, RenderError> {
    let episodes = dataset.episodes();
    let rows = episodes.get(episode).ok_or_else(|| RenderError::NoEpisode {
        episode,
        name: dataset.name.clone(),
        count: episodes.len(),
    })?;
    let nq = mosaud_env::layout::NQ;
    Ok(rows.clone().map(|i| dataset.observation(i)[..nq].iter().map(|&x| f64::from(x)).collect()).collect())
}
