//! The legend under the figure's panels: a swatch (band and line) per method, then what the
//! marks mean (the dashed planner switch-on, the thin line, the shaded band), flowed into
//! rows that fit the picture's width.

use crate::figure::{PALETTE, method_colour};
use crate::font::{draw_text, text_width};
use plotters::coord::Shift;
use plotters::prelude::*;

const GREY: RGBColor = RGBColor(90, 90, 90);
/// The height of one legend row in pixels.
pub(crate) const ROW_H: i32 = 30;
const SWATCH: i32 = 40;
const GAP: i32 = 36;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Swatch {
    Method(RGBColor),
    Planner,
    Thin,
    Band,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Entry {
    swatch: Swatch,
    text: String,
    size: f64,
}

impl Entry {
    fn width(&self) -> i32 {
        SWATCH + 10 + text_width(&self.text, self.size)
    }
}

/// The legend's rows for `methods` in a picture `width` pixels wide: the methods first, the
/// explanations from a new row.
pub(crate) fn rows(methods: &[String], width: i32) -> Vec<Vec<Entry>> {
    let methods: Vec<Entry> = methods
        .iter()
        .map(|m| {
            let c = PALETTE[method_colour(m, methods) % PALETTE.len()];
            Entry { swatch: Swatch::Method(c), text: m.clone(), size: 18.0 }
        })
        .collect();
    let note = |swatch, text: &str| Entry { swatch, text: text.into(), size: 16.0 };
    let notes = vec![
        note(Swatch::Planner, "planner switches on (online.planner_start)"),
        note(Swatch::Thin, "thin: not every seed has got there yet"),
        note(Swatch::Band, "shaded: 95% percentile bootstrap over seeds"),
    ];
    let mut out = Vec::new();
    for group in [methods, notes] {
        let mut row: Vec<Entry> = Vec::new();
        let mut used = 0;
        for e in group {
            if !row.is_empty() && used + e.width() > width {
                out.push(std::mem::take(&mut row));
                used = 0;
            }
            used += e.width() + GAP;
            row.push(e);
        }
        if !row.is_empty() {
            out.push(row);
        }
    }
    out
}

/// Draws `rows` from `left`, the first row's top at `top`.
pub(crate) fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[Vec<Entry>],
    left: i32,
    top: i32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    for (r, row) in rows.iter().enumerate() {
        let (mut x, y) = (left, top + r as i32 * ROW_H);
        for e in row {
            match e.swatch {
                Swatch::Method(c) => {
                    root.draw(&Rectangle::new([(x, y), (x + SWATCH, y + 20)], c.mix(0.2).filled()))?;
                    root.draw(&PathElement::new(vec![(x, y + 10), (x + SWATCH, y + 10)], c.stroke_width(3)))?;
                }
                Swatch::Planner => {
                    for k in 0..3 {
                        let (cx, y0) = (x + SWATCH / 2, y + k * 8);
                        root.draw(&PathElement::new(vec![(cx, y0), (cx, y0 + 5)], GREY.stroke_width(2)))?;
                    }
                }
                Swatch::Thin => {
                    root.draw(&PathElement::new(vec![(x, y + 10), (x + SWATCH, y + 10)], GREY.stroke_width(1)))?;
                }
                Swatch::Band => {
                    root.draw(&Rectangle::new([(x, y), (x + SWATCH, y + 20)], GREY.mix(0.2).filled()))?;
                }
            }
            let colour = if matches!(e.swatch, Swatch::Method(_)) { BLACK } else { GREY };
            draw_text(root, x + SWATCH + 10, y + 1, &e.text, colour, e.size)?;
            x += e.width() + GAP;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_flow_into_rows_that_fit() {
        let methods: Vec<String> = ["supe", "mosaud", "mosaud-tdmpc", "mosaud-mppi"].map(String::from).into();
        let wide = rows(&methods, 1720);
        assert_eq!(wide.iter().map(Vec::len).collect::<Vec<_>>(), [4, 3]);
        let narrow = rows(&methods, 560);
        assert!(narrow.len() > 2 && narrow.iter().map(Vec::len).sum::<usize>() == 7);
        for row in &narrow {
            let w: i32 = row.iter().map(|e| e.width() + GAP).sum::<i32>() - GAP;
            assert!(row.len() == 1 || w <= 560, "{row:?}");
        }
    }
}
