//! The paper's Figure 1 from a results grid (`mosaud figure`): one panel per dataset, side by
//! side (kitchen-mixed, kitchen-partial, kitchen-complete), eval return (tasks completed, 0
//! to 4) against env steps; per method the mean over its seeds as a line and the 95%
//! percentile-bootstrap interval of that mean, shaded ([`crate::bootstrap::curve_band`]); a
//! dashed vertical line where a planning method's planner switches on
//! (`online.planner_start`). Where a seed is still running and the others are ahead, fewer
//! seeds make the mean: that part of the line is drawn thin.
//!
//! One drawing function renders to plotters' bitmap backend (PNG) and its SVG backend, both
//! written atomically ([`mosaud_base::atomic`]).

use crate::PlotError;
use crate::bootstrap::{BandPoint, curve_band};
use crate::curves::nice_step;
use crate::figure_legend::{self, Entry, ROW_H};
use crate::font::{self, draw_text_centered};
use crate::grid_runs::{GridRuns, METHOD_ORDER};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub(crate) use crate::curves::PALETTE;
const PANEL_W: u32 = 560;
/// The title and the panels, in pixels; the legend's rows come below.
const TITLE_H: u32 = 52;
const PANELS_H: u32 = 476;
/// The top of the y axis: the kitchen's four tasks.
const Y_MAX: f64 = 4.0;

/// One method in one panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub method: String,
    /// Index into the palette ([`method_colour`]).
    pub colour: usize,
    pub seeds: usize,
    pub band: Vec<BandPoint>,
    /// Planner switch-on env steps (empty for methods without a planner).
    pub planner_starts: Vec<u64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    pub series: Vec<Series>,
}

/// What to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    /// Every method of every panel, in legend order.
    pub methods: Vec<String>,
}

/// The palette index of `method` among a figure's `methods`: a built-in method keeps its place
/// in [`METHOD_ORDER`] whichever others have runs, so a method has the same colour in every
/// version of a grid's figure; any other method follows them, in `methods`' order.
pub(crate) fn method_colour(method: &str, methods: &[String]) -> usize {
    METHOD_ORDER.iter().position(|m| *m == method).unwrap_or_else(|| {
        let others = methods.iter().filter(|m| !METHOD_ORDER.contains(&m.as_str()));
        METHOD_ORDER.len() + others.take_while(|m| *m != method).count()
    })
}

impl Figure {
    /// The figure of `grid`: a panel per dataset with runs, a series per method there.
    pub fn of(grid: &GridRuns) -> Self {
        let mut methods: Vec<String> = Vec::new();
        for m in grid.datasets.iter().flat_map(|d| &d.methods) {
            if !methods.contains(&m.method) {
                methods.push(m.method.clone());
            }
        }
        let panels = grid
            .datasets
            .iter()
            .map(|d| Panel {
                title: d.dataset.clone(),
                series: d
                    .methods
                    .iter()
                    .map(|m| Series {
                        method: m.method.clone(),
                        colour: method_colour(&m.method, &methods),
                        seeds: m.runs.len(),
                        band: curve_band(&m.curves()),
                        planner_starts: m.planner_starts(),
                    })
                    .collect(),
            })
            .collect();
        let title = "FrankaKitchen: eval return (mean over seeds, shaded: 95% bootstrap CI of the mean)".into();
        Self { title, panels, methods }
    }

    /// The picture's size in pixels.
    pub fn size(&self) -> (u32, u32) {
        let w = 40 + PANEL_W * self.panels.len().max(1) as u32;
        let legend = figure_legend::rows(&self.methods, w as i32 - 80);
        (w, TITLE_H + PANELS_H + legend_height(&legend) as u32)
    }
}

/// The legend's height below the panels, with a margin.
fn legend_height(rows: &[Vec<Entry>]) -> i32 {
    rows.len() as i32 * ROW_H + 16
}

/// `0`, `500`, `20k`, `1.5M`.
fn step_label(x: f64) -> String {
    let trim = |v: f64| format!("{v:.1}").trim_end_matches(".0").to_string();
    match x.abs() {
        a if a >= 1e6 => format!("{}M", trim(x / 1e6)),
        a if a >= 1e3 => format!("{}k", trim(x / 1e3)),
        _ => trim(x),
    }
}

/// The pieces of the vertical line at `x` from 0 to [`Y_MAX`] drawn for planner `j` of `m`
/// sharing that step: each period's `j`-th `m`-th, so coinciding marks alternate colours.
fn dashes(x: f64, j: usize, m: usize) -> Vec<Vec<(f64, f64)>> {
    const PERIOD: f64 = 0.24;
    let (slot, on) = (PERIOD / m as f64, PERIOD / m as f64 * 0.7);
    let mut out = Vec::new();
    let mut y = j as f64 * slot;
    while y < Y_MAX {
        out.push(vec![(x, y), (x, (y + on).min(Y_MAX))]);
        y += PERIOD;
    }
    out
}

fn render<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (w, h) = root.dim_in_pixel();
    // 24 px, smaller when that is wider than the picture (a single panel).
    let title_size = (24.0 * f64::from(w as i32 - 40) / f64::from(font::text_width(&fig.title, 24.0).max(1))).min(24.0);
    draw_text_centered(root, w as i32 / 2, 12, &fig.title, BLACK, title_size).map_err(e)?;
    let legend = figure_legend::rows(&fig.methods, w as i32 - 80);
    let body = root.margin(TITLE_H, legend_height(&legend) as u32, 12, 20);
    let areas = body.split_evenly((1, fig.panels.len().max(1)));

    let x_data = fig.panels.iter().flat_map(|p| &p.series).filter_map(|s| s.band.last()).map(|b| b.env_step);
    let x_data = x_data.max().unwrap_or(0).max(1) as f64;
    let x_step = nice_step(x_data / 5.0);
    let x_max = (x_data / x_step).ceil() * x_step;
    let formatter = |x: &f64| step_label(*x);
    let y_formatter = |y: &f64| format!("{y:.0}");
    for (i, (area, panel)) in areas.iter().zip(&fig.panels).enumerate() {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, font::bold(22.0, BLACK))
            .margin(10)
            .x_label_area_size(52)
            .y_label_area_size(if i == 0 { 66 } else { 36 })
            .build_cartesian_2d(0f64..x_max, 0f64..Y_MAX)
            .map_err(e)?;
        let mut mesh = chart.configure_mesh();
        mesh.x_labels(6)
            .y_labels(5)
            .x_label_formatter(&formatter)
            .y_label_formatter(&y_formatter)
            .label_style(font::style(16.0, BLACK))
            .axis_desc_style(font::style(18.0, BLACK))
            .bold_line_style(RGBColor(215, 215, 215))
            .light_line_style(RGBColor(242, 242, 242))
            .max_light_lines(4)
            .x_desc("env steps");
        if i == 0 {
            mesh.y_desc("eval return (tasks completed)");
        }
        mesh.draw().map_err(e)?;

        let xy = |b: &BandPoint, y: f64| (b.env_step as f64, y);
        for s in &panel.series {
            let c = PALETTE[s.colour % PALETTE.len()];
            if s.band.len() >= 2 {
                let mut pts: Vec<(f64, f64)> = s.band.iter().map(|b| xy(b, b.interval.hi)).collect();
                pts.extend(s.band.iter().rev().map(|b| xy(b, b.interval.lo)));
                chart.draw_series(std::iter::once(Polygon::new(pts, c.mix(0.2).filled()))).map_err(e)?;
            }
        }
        for s in &panel.series {
            let c = PALETTE[s.colour % PALETTE.len()];
            // Thick where every seed is in the mean, thin where some have not got there yet.
            for pair in s.band.windows(2) {
                let full = pair.iter().all(|b| b.interval.n == s.seeds);
                let style = if full { c.stroke_width(3) } else { c.mix(0.8).stroke_width(1) };
                let line = vec![xy(&pair[0], pair[0].interval.mean), xy(&pair[1], pair[1].interval.mean)];
                chart.draw_series(std::iter::once(PathElement::new(line, style))).map_err(e)?;
            }
            if let [only] = s.band.as_slice() {
                let dot = Circle::new(xy(only, only.interval.mean), 4, c.filled());
                chart.draw_series(std::iter::once(dot)).map_err(e)?;
            }
        }
        // Marks past the x axis (a planner no run has reached yet) are left out.
        let starts: Vec<(u64, usize)> = panel
            .series
            .iter()
            .flat_map(|s| s.planner_starts.iter().map(move |&x| (x, s.colour)))
            .filter(|&(x, _)| x as f64 <= x_max)
            .collect();
        for &(x, colour) in &starts {
            let same: Vec<usize> = starts.iter().filter(|s| s.0 == x).map(|s| s.1).collect();
            let j = same.iter().position(|&c| c == colour).unwrap_or(0);
            let style = PALETTE[colour % PALETTE.len()].stroke_width(2);
            let pieces = dashes(x as f64, j, same.len()).into_iter().map(|p| PathElement::new(p, style));
            chart.draw_series(pieces).map_err(e)?;
        }
    }

    // The legend, under the panels.
    figure_legend::draw_legend(root, &legend, 60, h as i32 - legend_height(&legend) + 8).map_err(e)
}

/// The picture as RGB pixels (row-major, 3 bytes per pixel) and its size: what the PNG holds.
pub fn render_rgb(fig: &Figure) -> Result<(Vec<u8>, (u32, u32)), PlotError> {
    font::register()?;
    let (w, h) = fig.size();
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let draw = |detail| PlotError::Draw { path: PathBuf::from("<memory>"), detail };
        render(&root, fig).map_err(draw)?;
        root.present().map_err(|e| draw(e.to_string()))?;
    }
    Ok((buf, (w, h)))
}

/// Writes `fig` to the PNG `png` and the SVG `svg` (their folders are created), atomically.
pub fn draw_figure(png: &Path, svg: &Path, fig: &Figure) -> Result<(), PlotError> {
    for (path, ext) in [(png, "png"), (svg, "svg")] {
        if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext)) {
            return Err(PlotError::Invalid(format!("the figure {} must be a .{ext} file", path.display())));
        }
    }
    if fig.panels.is_empty() {
        return Err(PlotError::Invalid("the figure has no panel: no dataset with evaluated runs".into()));
    }
    font::register()?;
    let size = fig.size();
    let mut draw_error = None;
    mosaud_base::atomic::atomic_write_via(png, |tmp| {
        // plotters picks the image format from the extension: draw `<tmp>.png`, then rename.
        let mut tmp_png = tmp.as_os_str().to_os_string();
        tmp_png.push(".png");
        let tmp_png = PathBuf::from(tmp_png);
        let root = BitMapBackend::new(&tmp_png, size).into_drawing_area();
        let drawn = render(&root, fig).and_then(|()| root.present().map_err(|e| e.to_string()));
        drop(root);
        match drawn {
            Ok(()) => std::fs::rename(&tmp_png, tmp),
            Err(detail) => {
                let _ = std::fs::remove_file(&tmp_png);
                draw_error = Some(PlotError::Draw { path: png.to_path_buf(), detail });
                Err(std::io::Error::other("drawing failed"))
            }
        }
    })
    .map_err(|e| draw_error.take().unwrap_or(PlotError::Write(e)))?;

    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        let draw = |detail| PlotError::Draw { path: svg.to_path_buf(), detail };
        render(&root, fig).map_err(draw)?;
        root.present().map_err(|e| draw(e.to_string()))?;
    }
    mosaud_base::atomic::atomic_write(svg, text.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_labels_are_short() {
        let l: Vec<String> = [0.0, 500.0, 20_000.0, 1_500_000.0, 1e6, 2_500.0].map(step_label).into();
        assert_eq!(l, ["0", "500", "20k", "1.5M", "1M", "2.5k"]);
    }

    #[test]
    fn a_builtin_method_keeps_its_colour_whichever_others_have_runs() {
        let list = |m: &[&str]| m.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let few = list(&["supe", "mosaud", "mosaud-tdmpc"]);
        let all = list(&["supe", "mosaud", "mosaud-noise-free", "mosaud-tdmpc", "mosaud-mppi"]);
        assert_eq!(method_colour("mosaud-tdmpc", &few), method_colour("mosaud-tdmpc", &all));
        let mixed = list(&["mine", "supe", "yours"]);
        assert_eq!([0, 5, 6], ["supe", "mine", "yours"].map(|m| method_colour(m, &mixed)));
    }

    #[test]
    fn coinciding_planner_marks_take_turns() {
        let (a, b) = (dashes(10.0, 0, 2), dashes(10.0, 1, 2));
        assert!(a.len() >= 16 && a.len() == b.len());
        assert!(a[0][0].1 < b[0][0].1 && b[0][1].1 < a[1][0].1, "{:?} {:?}", a[0], b[0]);
        assert!(a.iter().chain(&b).flatten().all(|p| p.0 == 10.0 && (0.0..=Y_MAX).contains(&p.1)));
    }
}
