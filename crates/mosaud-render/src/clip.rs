//! Shots to frames: each shot drawn and captioned, panels side by side (a demo beside its
//! replay), into any [`FrameSink`] (a video file, an in-memory GIF).

use crate::error::RenderError;
use crate::frame::Frame;
use crate::gif_out::GifWriter;
use crate::overlay::draw_caption;
use crate::renderer::{KitchenRenderer, RenderOptions};
use crate::shots::Shot;
use crate::video::{VideoOut, VideoSummary};
use std::io::Write;
use std::path::Path;

/// Where frames go.
pub trait FrameSink {
    fn push_frame(&mut self, frame: &Frame) -> Result<(), RenderError>;
}

impl FrameSink for VideoOut {
    fn push_frame(&mut self, frame: &Frame) -> Result<(), RenderError> {
        self.push(frame)
    }
}

impl<W: Write> FrameSink for GifWriter<W> {
    fn push_frame(&mut self, frame: &Frame) -> Result<(), RenderError> {
        self.push(frame)
    }
}

/// Frames collected in memory (tests, benchmarks).
impl FrameSink for Vec<Frame> {
    fn push_frame(&mut self, frame: &Frame) -> Result<(), RenderError> {
        self.push(frame.clone());
        Ok(())
    }
}

/// Draws `shot` with its caption.
pub fn draw_shot(renderer: &mut KitchenRenderer, shot: &Shot, index: usize) -> Result<Frame, RenderError> {
    let mut frame = renderer.render(&shot.qpos, index)?;
    draw_caption(&mut frame, &shot.caption)?;
    Ok(frame)
}

/// Draws the panels side by side, frame `i` showing shot `i` of each panel (a panel that has
/// ended shows its last shot); returns the number of frames.
pub fn render_panels(
    renderer: &mut KitchenRenderer,
    panels: &[Vec<Shot>],
    sink: &mut dyn FrameSink,
) -> Result<usize, RenderError> {
    let n = panels.iter().map(Vec::len).max().unwrap_or(0);
    for i in 0..n {
        let frames = panels
            .iter()
            .filter(|p| !p.is_empty())
            .map(|p| draw_shot(renderer, &p[i.min(p.len() - 1)], i))
            .collect::<Result<Vec<_>, _>>()?;
        let frame = match frames.as_slice() {
            [one] => one.clone(),
            many => Frame::side_by_side(&many.iter().collect::<Vec<_>>()),
        };
        sink.push_frame(&frame)?;
    }
    Ok(n)
}

/// Opens a renderer with `options`, draws the panels into the video file `path` (`.gif` or
/// `.mp4`), each frame shown for `stride` env steps.
pub fn write_video(
    path: &Path,
    options: &RenderOptions,
    panels: &[Vec<Shot>],
    stride: usize,
) -> Result<VideoSummary, RenderError> {
    if panels.iter().all(Vec::is_empty) {
        return Err(RenderError::NoFrames);
    }
    let mut renderer = KitchenRenderer::new(options)?;
    let columns = panels.iter().filter(|p| !p.is_empty()).count() as u32;
    let mut out = VideoOut::create(path, options.width * columns, options.height, stride)?;
    render_panels(&mut renderer, panels, &mut out)?;
    out.finish()
}

/// The panels as an in-memory GIF (e.g. for a TensorBoard image event), with `renderer`.
pub fn gif_bytes(renderer: &mut KitchenRenderer, panels: &[Vec<Shot>], stride: usize) -> Result<Vec<u8>, RenderError> {
    let o = renderer.options();
    let columns = panels.iter().filter(|p| !p.is_empty()).count().max(1) as u32;
    let delay = (crate::video::STEP_SECONDS * 100.0 * stride.max(1) as f64).round() as u16;
    let mut gif = GifWriter::new(Vec::new(), o.width * columns, o.height, delay)?;
    render_panels(renderer, panels, &mut gif)?;
    gif.finish()
}
