//! The PNG and the markdown tables of `mosaud dynamics report`: prediction error against the
//! number k of skill steps predicted open loop, one panel per state group (e.g. all dims, the
//! robot, each kitchen object), one line per series (each dynamics model, the copy-the-state
//! baseline, …), on a **log y axis** with one scale per panel (the groups differ by orders of
//! magnitude). Values that are not positive and finite are left out of the picture (a log
//! axis has no 0) but stay in the tables, where NaN prints as `–`.
//!
//! The picture is drawn to a temporary file beside the destination and renamed over it
//! ([`mosaud_base::atomic`]), so an interruption never leaves half a PNG.

use crate::PlotError;
use crate::font::{draw_text, draw_text_vertical, text_height, text_width};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// How a series' line is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    Solid,
    Dashed,
    Dotted,
}

/// One line in every panel.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSeries {
    pub label: String,
    /// Index into a Tableau-10 palette; `None`: dark grey (for baselines).
    pub colour: Option<usize>,
    pub dash: Dash,
}

/// One panel: `values[s][k − 1]` is series s at k.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorPanel {
    pub title: String,
    pub values: Vec<Vec<f64>>,
}

/// What to draw and tabulate: every panel has one value row per series, all of the same
/// length K (k = 1..=K); `counts` are extra table columns (e.g. rows per k), K values each.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSpec {
    pub title: String,
    pub y_label: String,
    pub series: Vec<ErrorSeries>,
    pub panels: Vec<ErrorPanel>,
    pub counts: Vec<(String, Vec<usize>)>,
}

use crate::curves::PALETTE;
const GREY: RGBColor = RGBColor(90, 90, 90);
const GRID: RGBColor = RGBColor(225, 225, 225);
const MINOR: RGBColor = RGBColor(243, 243, 243);
const PW: i32 = 340;
const PH: i32 = 300;
const MARGIN: i32 = 60;
const TOP: i32 = 60;
/// The size in pixels of labels and of the title.
const TEXT: f64 = 18.0;
const TITLE: f64 = 26.0;
const LEGEND_ROW: i32 = 26;

impl ErrorSpec {
    /// K, after checking the shapes; an error says what does not fit.
    pub fn k_max(&self) -> Result<usize, PlotError> {
        let bad = |m: String| Err(PlotError::Invalid(m));
        let k = self.panels.first().and_then(|p| p.values.first()).map_or(0, Vec::len);
        if self.panels.is_empty() || self.series.is_empty() || k == 0 {
            return bad("nothing to draw: the error plot needs a panel, a series and k = 1 at least".into());
        }
        for p in &self.panels {
            if p.values.len() != self.series.len() || p.values.iter().any(|v| v.len() != k) {
                return bad(format!("panel `{}`: expected {} series of {k} values", p.title, self.series.len()));
            }
        }
        if let Some((name, _)) = self.counts.iter().find(|c| c.1.len() != k) {
            return bad(format!("count column `{name}`: expected {k} values"));
        }
        Ok(k)
    }
}

/// The markdown tables: one section per panel (`### title`), rows k = 1..=K, columns `k`,
/// the counts, then the series; values as `1.234e-3`.
pub fn error_tables(spec: &ErrorSpec) -> Result<String, PlotError> {
    let k = spec.k_max()?;
    let cell = |s: &str| s.replace('|', "\\|");
    let mut heads: Vec<String> = vec!["k".into()];
    heads.extend(spec.counts.iter().map(|c| cell(&c.0)));
    heads.extend(spec.series.iter().map(|s| cell(&s.label)));
    let mut out = String::new();
    for p in &spec.panels {
        out.push_str(&format!("### {}\n\n| {} |\n|{}\n", p.title, heads.join(" | "), "---:|".repeat(heads.len())));
        for i in 0..k {
            let mut row = vec![(i + 1).to_string()];
            row.extend(spec.counts.iter().map(|c| c.1[i].to_string()));
            row.extend(p.values.iter().map(|v| if v[i].is_nan() { "–".into() } else { format!("{:.3e}", v[i]) }));
            out.push_str(&format!("| {} |\n", row.join(" | ")));
        }
        out.push('\n');
    }
    Ok(out)
}

/// Draws `spec` into the PNG `path` (its folder is created), atomically.
pub fn draw_errors(path: &Path, spec: &ErrorSpec) -> Result<(), PlotError> {
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        return Err(PlotError::Invalid(format!("the plot {} must be a .png file", path.display())));
    }
    let k = spec.k_max()?;
    let mut draw_error = None;
    mosaud_base::atomic::atomic_write_via(path, |tmp| {
        let mut png = tmp.as_os_str().to_os_string();
        png.push(".png");
        let png = PathBuf::from(png);
        match render(&png, path, spec, k) {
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

fn colour(s: &ErrorSeries) -> RGBColor {
    s.colour.map_or(GREY, |i| PALETTE[i % PALETTE.len()])
}

/// The pieces of the polyline `pts` that are drawn for `dash` (`on`/`off` pixel lengths).
fn dash_pieces(pts: &[(i32, i32)], dash: Dash) -> Vec<Vec<(i32, i32)>> {
    let (on, off) = match dash {
        Dash::Solid => return vec![pts.to_vec()],
        Dash::Dashed => (12.0, 7.0),
        Dash::Dotted => (3.0, 5.0),
    };
    let (mut out, mut cur, mut pos, mut drawing) = (Vec::new(), vec![], 0.0f64, true);
    for w in pts.windows(2) {
        let ((x0, y0), (x1, y1)) = ((f64::from(w[0].0), f64::from(w[0].1)), (f64::from(w[1].0), f64::from(w[1].1)));
        let len = (x1 - x0).hypot(y1 - y0);
        let at = |t: f64| ((x0 + (x1 - x0) * t).round() as i32, (y0 + (y1 - y0) * t).round() as i32);
        let mut t = 0.0;
        while t < len {
            let left = if drawing { on } else { off } - pos;
            let step = left.min(len - t);
            if drawing {
                if cur.is_empty() {
                    cur.push(at(t / len));
                }
                cur.push(at((t + step) / len));
            }
            (t, pos) = (t + step, pos + step);
            if pos >= if drawing { on } else { off } {
                if drawing {
                    out.push(std::mem::take(&mut cur));
                }
                (drawing, pos) = (!drawing, 0.0);
            }
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// `s`, cut at the last character that keeps it within `width` pixels at `size`.
fn fit_width(s: &str, width: i32, size: f64) -> String {
    let mut out = String::new();
    for c in s.chars() {
        out.push(c);
        if text_width(&out, size) > width {
            out.pop();
            break;
        }
    }
    out
}

fn render(png: &Path, path: &Path, spec: &ErrorSpec, k: usize) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError::Draw { path: path.to_path_buf(), detail: e.to_string() };
    let cols = spec.panels.len().min(5) as i32;
    let rows = spec.panels.len().div_ceil(5) as i32;
    let width = 2 * MARGIN + cols * PW;
    let per_row = ((width - 2 * MARGIN) / 560).max(1) as usize;
    let legend_rows = spec.series.len().div_ceil(per_row) as i32;
    let legend_top = TOP + rows * PH + 40;
    let height = legend_top + legend_rows * LEGEND_ROW + 16;
    crate::font::register()?;
    let root = BitMapBackend::new(png, (width as u32, height as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let line = |pts: Vec<(i32, i32)>, style: ShapeStyle| root.draw(&PathElement::new(pts, style)).map_err(|e| err(&e));

    let ts = if text_width(&spec.title, TITLE) <= width - 40 { TITLE } else { TEXT };
    draw_text(&root, (width - text_width(&spec.title, ts)) / 2, 18, &spec.title, BLACK, ts).map_err(|e| err(&e))?;
    let yl = &spec.y_label;
    draw_text_vertical(&root, 16, TOP + (rows * PH + text_width(yl, TEXT)) / 2, yl, BLACK, TEXT)
        .map_err(|e| err(&e))?;
    let xl = "k: skill steps predicted open loop";
    draw_text(&root, (width - text_width(xl, TEXT)) / 2, TOP + rows * PH + 8, xl, BLACK, TEXT).map_err(|e| err(&e))?;

    for (n, panel) in spec.panels.iter().enumerate() {
        let (x0, y0) = (MARGIN + (n as i32 % cols) * PW, TOP + (n as i32 / cols) * PH);
        let (left, right, top, bottom) = (x0 + 84, x0 + PW - 16, y0 + 30, y0 + PH - 44);
        let t = &panel.title;
        draw_text(&root, x0 + (PW - text_width(t, TEXT)) / 2, y0 + 4, t, BLACK, TEXT).map_err(|e| err(&e))?;
        let positive = || panel.values.iter().flatten().copied().filter(|v| v.is_finite() && *v > 0.0);
        let (lo, hi) = (positive().fold(f64::INFINITY, f64::min), positive().fold(0.0, f64::max));
        line(vec![(left, top), (left, bottom), (right, bottom)], BLACK.stroke_width(2))?;
        let px_x = |i: usize| left + ((i as f64 + 0.5) / k as f64 * f64::from(right - left)).round() as i32;
        for i in 0..k {
            let label = (i + 1).to_string();
            line(vec![(px_x(i), bottom), (px_x(i), bottom + 5)], BLACK.stroke_width(1))?;
            draw_text(&root, px_x(i) - text_width(&label, TEXT) / 2, bottom + 10, &label, BLACK, TEXT)
                .map_err(|e| err(&e))?;
        }
        if !lo.is_finite() {
            let msg = "no positive values";
            draw_text(&root, (left + right - text_width(msg, TEXT)) / 2, (top + bottom) / 2, msg, GREY, TEXT)
                .map_err(|e| err(&e))?;
            continue;
        }
        let (d_lo, mut d_hi) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        if d_hi <= d_lo {
            d_hi = d_lo + 1;
        }
        let span = f64::from(d_hi - d_lo);
        let px_y = |v: f64| bottom - ((v.log10() - f64::from(d_lo)) / span * f64::from(bottom - top)).round() as i32;
        if d_hi - d_lo <= 4 {
            for d in d_lo..d_hi {
                for m in 2..10 {
                    let y = px_y(f64::from(m) * 10f64.powi(d));
                    line(vec![(left + 1, y), (right, y)], MINOR.stroke_width(1))?;
                }
            }
        }
        let every = (d_hi - d_lo + 5) / 6;
        for d in (d_lo..=d_hi).filter(|d| (d - d_lo) % every == 0) {
            let y = px_y(10f64.powi(d));
            line(vec![(left + 1, y), (right, y)], GRID.stroke_width(1))?;
            let label = format!("1e{d}");
            draw_text(&root, left - 8 - text_width(&label, TEXT), y - text_height(TEXT) / 2, &label, BLACK, TEXT)
                .map_err(|e| err(&e))?;
        }
        for (s, values) in spec.series.iter().zip(&panel.values) {
            let c = colour(s);
            // Runs of consecutive drawable points, each a polyline.
            let mut runs: Vec<Vec<(i32, i32)>> = vec![vec![]];
            for (i, &v) in values.iter().enumerate() {
                if v.is_finite() && v > 0.0 {
                    runs.last_mut().expect("one run at least").push((px_x(i), px_y(v)));
                } else {
                    runs.push(vec![]);
                }
            }
            for run in runs.iter().filter(|r| !r.is_empty()) {
                for piece in dash_pieces(run, s.dash) {
                    line(piece, c.stroke_width(3))?;
                }
                for &p in run {
                    root.draw(&Circle::new(p, 4, c.filled())).map_err(|e| err(&e))?;
                }
            }
        }
    }

    let col_w = (width - 2 * MARGIN) / per_row as i32;
    for (i, s) in spec.series.iter().enumerate() {
        let (lx, ly) = (MARGIN + (i % per_row) as i32 * col_w, legend_top + (i / per_row) as i32 * LEGEND_ROW);
        for piece in dash_pieces(&[(lx, ly + 8), (lx + 44, ly + 8)], s.dash) {
            line(piece, colour(s).stroke_width(3))?;
        }
        let label = fit_width(&s.label, col_w - 64, TEXT);
        draw_text(&root, lx + 56, ly, &label, BLACK, TEXT).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dashes_cover_part_of_the_line() {
        let pieces = dash_pieces(&[(0, 0), (100, 0)], Dash::Dashed);
        assert_eq!(pieces.len(), 6, "{pieces:?}"); // 12 on, 7 off: 0, 19, 38, 57, 76, 95
        assert_eq!(pieces[0], vec![(0, 0), (12, 0)]);
        assert_eq!(pieces[1][0], (19, 0));
        assert_eq!(dash_pieces(&[(0, 0), (5, 5)], Dash::Solid), vec![vec![(0, 0), (5, 5)]]);
    }
}
