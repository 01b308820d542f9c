//! The PNG of `mosaud data stats --plot`: a histogram of episode lengths and a bar per task
//! with the number of episodes completing it.
//!
//! A fresh machine has no system fonts, so labels are rendered from the TrueType font that
//! `mosaud-plot` embeds and registers with plotters ([`mosaud_plot::font`]); the charts are
//! plotters' rectangles and lines.

use crate::stats::DatasetStats;
use mosaud_env::KitchenTask;
use mosaud_plot::font;
use plotters::prelude::*;
use std::path::Path;

const W: u32 = 1000;
const H: u32 = 720;
/// The size in pixels of every label.
const TEXT: f64 = 18.0;

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

#[derive(Debug, thiserror::Error)]
#[error("cannot draw the plot {path}: {detail}")]
pub struct PlotError {
    path: String,
    detail: String,
}

/// Writes `s` with the top-left corner of its line box at (x, y), [`TEXT`] pixels high.
fn text(area: &Area, x: i32, y: i32, s: &str, color: RGBColor) -> Result<(), String> {
    font::draw_text(area, x, y, s, color, TEXT).map_err(|e| e.to_string())
}

/// Draws the report's plot into `path` (PNG).
pub fn draw(stats: &DatasetStats, path: &Path) -> Result<(), PlotError> {
    let err = |detail: String| PlotError { path: path.display().to_string(), detail };
    font::register().map_err(|e| err(e.to_string()))?;
    let root = BitMapBackend::new(path, (W, H)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (top, bottom) = root.split_vertically(H as i32 / 2);
    text(
        &root,
        20,
        10,
        &format!("{}: {} rows, {} episodes", short(&stats.name), stats.rows, stats.lengths.len()),
        BLACK,
    )
    .map_err(err)?;

    // Episode lengths, bins of 20 steps.
    let bin = 20;
    let max_len = stats.lengths.iter().copied().max().unwrap_or(0);
    let bins = max_len / bin + 1;
    let mut counts = vec![0usize; bins];
    for &l in &stats.lengths {
        counts[l / bin] += 1;
    }
    let peak = counts.iter().copied().max().unwrap_or(1).max(1);
    let (x0, y0, w, h) = (80, 60, W as i32 - 120, H as i32 / 2 - 110);
    text(&top, x0, 36, "episode length (steps)", BLUE).map_err(err)?;
    let bw = (w / bins as i32).max(1);
    for (i, &c) in counts.iter().enumerate() {
        let bh = (c * h as usize / peak) as i32;
        let x = x0 + i as i32 * bw;
        top.draw(&Rectangle::new([(x, y0 + h - bh), (x + bw - 2, y0 + h)], BLUE.mix(0.7).filled()))
            .map_err(|e| err(e.to_string()))?;
    }
    top.draw(&PathElement::new(vec![(x0, y0), (x0, y0 + h), (x0 + w, y0 + h)], BLACK))
        .map_err(|e| err(e.to_string()))?;
    // Right-aligned left of the axis (the font is proportional: no padding with spaces).
    let peak = peak.to_string();
    text(&top, x0 - 10 - font::text_width(&peak, TEXT), y0 - 9, &peak, BLACK).map_err(err)?;
    text(&top, x0 - 10 - font::text_width("0", TEXT), y0 + h - 9, "0", BLACK).map_err(err)?;
    for i in (0..=bins).step_by((bins / 8).max(1)) {
        let label = (i * bin).to_string();
        text(&top, x0 + i as i32 * bw - font::text_width(&label, TEXT) / 2, y0 + h + 8, &label, BLACK).map_err(err)?;
    }

    // Per-task completions.
    let n = stats.lengths.len().max(1);
    let (x0, y0, w) = (260, 40, W as i32 - 340);
    text(&bottom, 20, 10, "episodes completing each task", RED).map_err(err)?;
    for (i, t) in KitchenTask::ALL.iter().enumerate() {
        let c = stats.task_episodes[t.index()];
        let y = y0 + i as i32 * 44;
        text(&bottom, 20, y + 10, t.name(), BLACK).map_err(err)?;
        let bw = (c * w as usize / n) as i32;
        bottom
            .draw(&Rectangle::new([(x0, y), (x0 + bw.max(1), y + 32)], RED.mix(0.6).filled()))
            .map_err(|e| err(e.to_string()))?;
        text(&bottom, x0 + bw + 10, y + 10, &format!("{c}"), BLACK).map_err(err)?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

/// The file name of a path-like dataset name.
fn short(name: &str) -> &str {
    name.rsplit('/').next().unwrap_or(name)
}
