//! The learning-curve PNG of `mosaud curves`: eval return against env steps, one colour per
//! group of runs (e.g. the seeds of one method). With two or more runs, each run is a thin
//! light line and the group's mean over its runs a thick one; a single run is drawn as the
//! group's line. Numeric ticks on both axes, a legend with each label and its run count,
//! all text in the embedded TrueType font of [`crate::font`] (no system fonts needed).
//!
//! The picture is drawn to a temporary file in the destination folder and renamed over the
//! destination ([`mosaud_base::atomic`]), so an interrupted run never leaves half a PNG.

use crate::PlotError;
use crate::font::{draw_text, draw_text_vertical, text_height, text_width};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const W: u32 = 1000;
const H: u32 = 640;
/// The plot area in pixels: right of the y tick labels, left of the legend column.
const LEFT: i32 = 110;
const TOP: i32 = 64;
const RIGHT: i32 = W as i32 - 280;
const BOTTOM: i32 = H as i32 - 84;
/// The size in pixels of labels and of the title.
const TEXT: f64 = 18.0;
const TITLE: f64 = 26.0;
const GRID: RGBColor = RGBColor(225, 225, 225);
const GREY: RGBColor = RGBColor(100, 100, 100);
/// Tableau 10: distinct, print- and colour-blind-friendlier than pure RGB; every plot of
/// the crate draws its series in this order.
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// What to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveSpec {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The top of the y axis at least (4.0 for the kitchen: four tasks); higher data raise it.
    pub y_max: f64,
    pub groups: Vec<Group>,
}

impl CurveSpec {
    /// Kitchen curves: x in env steps, y the eval return (tasks completed, 0 to 4).
    pub fn kitchen(title: impl Into<String>, groups: Vec<Group>) -> Self {
        let (x_label, y_label) = ("env steps".into(), "eval return (tasks completed)".into());
        Self { title: title.into(), x_label, y_label, y_max: 4.0, groups }
    }
}

/// The runs under one label, each a list of (x, y) points sorted by x.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    pub label: String,
    pub runs: Vec<Vec<(f64, f64)>>,
}

/// The mean over `runs` at the x values that all of them have (in the first run's order);
/// empty without runs or without a shared x. Non-finite points are ignored.
pub fn mean_curve(runs: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
    let Some((first, rest)) = runs.split_first() else { return Vec::new() };
    let at = |run: &Vec<(f64, f64)>, x: f64| run.iter().find(|p| p.0 == x && p.1.is_finite()).map(|p| p.1);
    first
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .filter_map(|&(x, y)| {
            let ys: Option<Vec<f64>> = rest.iter().map(|r| at(r, x)).collect();
            ys.map(|ys| (x, (y + ys.iter().sum::<f64>()) / (1 + ys.len()) as f64))
        })
        .collect()
}

/// Draws `spec` into the PNG `path` (its folder is created), atomically.
pub fn draw_curves(path: &Path, spec: &CurveSpec) -> Result<(), PlotError> {
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        return Err(PlotError::Invalid(format!("the plot {} must be a .png file", path.display())));
    }
    if !spec.y_max.is_finite() {
        return Err(PlotError::Invalid(format!("y_max must be a finite number, not {}", spec.y_max)));
    }
    let mut draw_error = None;
    mosaud_base::atomic::atomic_write_via(path, |tmp| {
        // plotters picks the image format from the extension: draw `<tmp>.png`, then rename.
        let mut png = tmp.as_os_str().to_os_string();
        png.push(".png");
        let png = PathBuf::from(png);
        match render(&png, path, spec) {
            Ok(()) => std::fs::rename(&png, tmp),
            Err(e) => {
                let _ = std::fs::remove_file(&png);
                draw_error = Some(e);
                Err(std::io::Error::other("drawing failed"))
            }
        }
    })
    .map_err(|e| draw_error.take().unwrap_or(PlotError::Write(e)))
}

/// A "nice" tick step (1, 2 or 5 × 10^k) near `raw`.
pub(crate) fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    }
}

/// Decimals that show multiples of `step` exactly.
fn decimals(step: f64) -> usize {
    if step >= 1.0 { 0 } else { (-step.log10() - 1e-9).ceil() as usize }
}

/// Tick values from `lo` to `hi` in steps of `step`.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let n = ((hi - lo) / step + 1e-9).floor() as i64;
    (0..=n).map(|i| lo + i as f64 * step).collect()
}

fn render(png: &Path, path: &Path, spec: &CurveSpec) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError::Draw { path: path.to_path_buf(), detail: e.to_string() };
    crate::font::register()?;
    let root = BitMapBackend::new(png, (W, H)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;

    // Ranges: x from 0 to a tick past the last step, y from 0 (or below) to y_max (or above).
    let points =
        || spec.groups.iter().flat_map(|g| g.runs.iter().flatten()).filter(|p| p.0.is_finite() && p.1.is_finite());
    let x_data = points().map(|p| p.0).fold(0.0, f64::max);
    let x_step = nice_step(if x_data > 0.0 { x_data / 7.0 } else { 1.0 });
    let x_max = (x_data / x_step).ceil().max(1.0) * x_step;
    let y_lo = points().map(|p| p.1).fold(0.0, f64::min).floor();
    let y_hi = points().map(|p| p.1).fold(spec.y_max, f64::max).max(y_lo + 1.0);
    let y_step = nice_step((y_hi - y_lo) / 8.0);
    let y_hi = (y_hi / y_step).ceil() * y_step;
    let px = |(x, y): (f64, f64)| {
        let fx = LEFT as f64 + x / x_max * (RIGHT - LEFT) as f64;
        let fy = BOTTOM as f64 - (y - y_lo) / (y_hi - y_lo) * (BOTTOM - TOP) as f64;
        (fx.round() as i32, fy.round() as i32)
    };
    let line = |pts: Vec<(i32, i32)>, style: ShapeStyle| root.draw(&PathElement::new(pts, style)).map_err(|e| err(&e));

    // Grid, axes and tick labels.
    let y_ticks = ticks(y_lo, y_hi, y_step);
    for &y in &y_ticks {
        let (_, py) = px((0.0, y));
        line(vec![(LEFT, py), (RIGHT, py)], GRID.stroke_width(1))?;
        let label = format!("{:.*}", decimals(y_step), y);
        draw_text(&root, LEFT - 10 - text_width(&label, TEXT), py - text_height(TEXT) / 2, &label, BLACK, TEXT)
            .map_err(|e| err(&e))?;
    }
    let x_ticks = ticks(0.0, x_max, x_step);
    let (div, suffix) = if x_max >= 1e6 {
        (1e6, "M")
    } else if x_max >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let x_label =
        |x: f64| if x == 0.0 { "0".into() } else { format!("{:.*}{suffix}", decimals(x_step / div), x / div) };
    let widest = x_ticks.iter().map(|&x| text_width(&x_label(x), TEXT)).max().unwrap_or(0);
    let spacing = (px((x_step, 0.0)).0 - LEFT).max(1);
    let stride = ((widest + 16) as f64 / spacing as f64).ceil().max(1.0) as usize;
    for (i, &x) in x_ticks.iter().enumerate() {
        let (qx, _) = px((x, 0.0));
        line(vec![(qx, TOP), (qx, BOTTOM)], GRID.stroke_width(1))?;
        line(vec![(qx, BOTTOM), (qx, BOTTOM + 6)], BLACK.stroke_width(1))?;
        if i % stride == 0 {
            let label = x_label(x);
            draw_text(&root, qx - text_width(&label, TEXT) / 2, BOTTOM + 12, &label, BLACK, TEXT)
                .map_err(|e| err(&e))?;
        }
    }
    line(vec![(LEFT, TOP), (LEFT, BOTTOM), (RIGHT, BOTTOM)], BLACK.stroke_width(2))?;

    // Titles.
    let fit = |s: &str, width: i32, size: f64| -> String {
        let max = (width / text_width("m", size).max(1)).max(1) as usize;
        if s.chars().count() <= max {
            s.into()
        } else {
            s.chars().take(max.saturating_sub(2)).chain("..".chars()).collect()
        }
    };
    // Large when it fits, smaller (and shortened if need be) when it does not.
    let ts = if text_width(&spec.title, TITLE) <= W as i32 - 40 { TITLE } else { TEXT };
    let title = fit(&spec.title, W as i32 - 40, ts);
    draw_text(&root, (W as i32 - text_width(&title, ts)) / 2, 30 - text_height(ts) / 2, &title, BLACK, ts)
        .map_err(|e| err(&e))?;
    let xl = fit(&spec.x_label, RIGHT - LEFT, TEXT);
    draw_text(&root, (LEFT + RIGHT - text_width(&xl, TEXT)) / 2, BOTTOM + 46, &xl, BLACK, TEXT).map_err(|e| err(&e))?;
    let yl = fit(&spec.y_label, BOTTOM - TOP, TEXT);
    draw_text_vertical(&root, 20, (TOP + BOTTOM + text_width(&yl, TEXT)) / 2, &yl, BLACK, TEXT).map_err(|e| err(&e))?;

    // Runs (light, under everything), then the groups' lines (full colour, on top).
    let colour = |i: usize| PALETTE[i % PALETTE.len()];
    let pixels = |run: &[(f64, f64)]| -> Vec<(i32, i32)> {
        run.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(|&p| px(p)).collect()
    };
    let mut main_lines = Vec::new();
    for (i, g) in spec.groups.iter().enumerate() {
        let c = colour(i);
        if g.runs.len() == 1 {
            main_lines.push((c, 3, pixels(&g.runs[0])));
            continue;
        }
        let light = RGBColor(lighten(c.0), lighten(c.1), lighten(c.2));
        for run in &g.runs {
            let pts = pixels(run);
            for &p in &pts {
                root.draw(&Circle::new(p, 2, light.filled())).map_err(|e| err(&e))?;
            }
            line(pts, light.stroke_width(2))?;
        }
        main_lines.push((c, 4, pixels(&mean_curve(&g.runs))));
    }
    for (c, width, pts) in main_lines {
        for &p in &pts {
            root.draw(&Circle::new(p, width + 1, c.filled())).map_err(|e| err(&e))?;
        }
        line(pts, c.stroke_width(width))?;
    }

    // Legend column: swatch and label (wrapped over two lines at most), then the run count.
    let (lx, mut ly) = (RIGHT + 24, TOP);
    let per_line = ((W as i32 - 10 - (lx + 44)) / text_width("m", TEXT).max(1)).max(1) as usize;
    for (i, g) in spec.groups.iter().enumerate() {
        let chars: Vec<char> = g.label.chars().collect();
        let mut lines: Vec<String> = chars.chunks(per_line).map(|c| c.iter().collect()).collect();
        if lines.len() > 2 {
            lines.truncate(2);
            lines[1] = fit(&format!("{}...", lines[1]), per_line as i32 * text_width("m", TEXT), TEXT);
        }
        let needed = (lines.len().max(1) as i32 + 1) * 20 + 16;
        if ly + needed > H as i32 - 10 {
            let rest = format!("+ {} more", spec.groups.len() - i);
            draw_text(&root, lx, ly, &rest, GREY, TEXT).map_err(|e| err(&e))?;
            break;
        }
        line(vec![(lx, ly + 8), (lx + 32, ly + 8)], colour(i).stroke_width(4))?;
        for (k, l) in lines.iter().enumerate() {
            draw_text(&root, lx + 44, ly + k as i32 * 20, l, BLACK, TEXT).map_err(|e| err(&e))?;
        }
        let n = g.runs.len();
        let count = format!("n = {n} run{}", if n == 1 { "" } else { "s" });
        draw_text(&root, lx + 44, ly + lines.len().max(1) as i32 * 20, &count, GREY, TEXT).map_err(|e| err(&e))?;
        ly += needed;
    }
    root.present().map_err(|e| err(&e))
}

/// A channel 60 % of the way to white: the colour of single runs under their group's mean.
fn lighten(c: u8) -> u8 {
    (c as f64 * 0.4 + 255.0 * 0.6).round() as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_is_taken_at_shared_steps_only() {
        let runs = vec![vec![(0.0, 1.0), (10.0, 2.0), (20.0, 3.0)], vec![(0.0, 3.0), (10.0, 4.0)]];
        assert_eq!(mean_curve(&runs), vec![(0.0, 2.0), (10.0, 3.0)]);
        assert_eq!(mean_curve(&[vec![(0.0, 1.0)], vec![(5.0, 1.0)]]), Vec::new());
        assert!(mean_curve(&[]).is_empty());
    }

    #[test]
    fn ticks_are_round_numbers() {
        assert_eq!(nice_step(0.5), 0.5);
        assert_eq!(nice_step(0.8), 1.0);
        assert_eq!(nice_step(1400.0), 2000.0);
        assert_eq!(ticks(0.0, 4.0, 0.5).len(), 9);
        assert_eq!((decimals(0.5), decimals(0.1), decimals(0.05), decimals(2.0)), (1, 1, 2, 0));
    }
}
