//! Text from an embedded TrueType font: DejaVu Sans (from the `dejavu` crate, compiled into
//! the binary), registered once with plotters' `ab_glyph` text renderer under the family
//! name [`FAMILY`] (`sans-serif`, the family plotters' chart labels use by default).
//!
//! A fresh machine (a CI runner, a cluster node) has no system fonts, and plotters' own
//! font lookup (its `ttf` feature) needs them; `ab_glyph` renders from bytes instead, so every
//! label of every mosaud plot works anywhere. The bitmap backend rasterises the glyphs; the
//! SVG backend writes `<text font-family="sans-serif">`, which the viewer renders with its
//! own sans-serif font (the embedded one only measures the text there).
//!
//! [`register`] is idempotent and cheap after the first call; every drawing function of the
//! crate calls it, and so must other crates drawing text with plotters (`mosaud-scripted`'s
//! dataset plot) before they do.

use crate::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, FontTransform, register_font};
use std::sync::OnceLock;

/// The family name the embedded font is registered under.
pub const FAMILY: &str = "sans-serif";

/// Registers DejaVu Sans (regular, bold, oblique) as [`FAMILY`] with plotters, once per
/// process. Fails only if the embedded bytes were not a font (a broken build).
pub fn register() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        [
            (FontStyle::Normal, dejavu::sans::regular()),
            (FontStyle::Bold, dejavu::sans::bold()),
            (FontStyle::Oblique, dejavu::sans::oblique()),
            (FontStyle::Italic, dejavu::sans::oblique()),
        ]
        .into_iter()
        .all(|(style, bytes)| register_font(FAMILY, style, bytes).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Invalid("the embedded DejaVu Sans font could not be parsed (a broken build?)".into()))
    }
}

/// The text style of [`FAMILY`] at `size` pixels (the height of a line) in `color`;
/// registers the font first.
pub fn style(size: f64, color: RGBColor) -> TextStyle<'static> {
    let _ = register();
    (FAMILY, size).into_font().color(&color)
}

/// The bold [`style`].
pub fn bold(size: f64, color: RGBColor) -> TextStyle<'static> {
    let _ = register();
    (FAMILY, size, FontStyle::Bold).into_font().color(&color)
}

/// The width in pixels of `s` written at `size` (0 if the font is missing).
pub fn text_width(s: &str, size: f64) -> i32 {
    style(size, BLACK).font.box_size(s).map_or(0, |(w, _)| w as i32)
}

/// The height in pixels of one line written at `size`: the box [`draw_text`] fills.
pub fn text_height(size: f64) -> i32 {
    size.round() as i32
}

/// How far below the top of the line box plotters' top anchor is put so that the
/// rasterised glyphs fill the box: plotters' `ab_glyph` renderer puts the baseline half a
/// size below its anchor, and capitals reach 0.63 size above the baseline.
const TOP_SHIFT: f64 = 0.3;

/// Writes `s` with the top-left corner of its line box ([`text_width`] × [`text_height`]) at
/// (`x`, `y`) of `area`.
pub fn draw_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: i32,
    y: i32,
    s: &str,
    color: RGBColor,
    size: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = style(size, color).pos(Pos::new(HPos::Left, VPos::Top));
    area.draw_text(s, &style, (x, y + (TOP_SHIFT * size).round() as i32))
}

/// Writes `s` centred on `cx`, the top of its line box at `y` (anchored in the middle, so an
/// SVG viewer, which measures with its own font, centres it too).
pub fn draw_text_centered<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    cx: i32,
    y: i32,
    s: &str,
    color: RGBColor,
    size: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = style(size, color).pos(Pos::new(HPos::Center, VPos::Top));
    area.draw_text(s, &style, (cx, y + (TOP_SHIFT * size).round() as i32))
}

/// Writes `s` turned 90° counter-clockwise (reading bottom to top, as a y-axis label), with
/// the bottom-left corner of its line box at (`x`, `y`): it occupies
/// `x .. x + text_height(size)` horizontally and `y - text_width(s, size) .. y` vertically.
pub fn draw_text_vertical<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: i32,
    y: i32,
    s: &str,
    color: RGBColor,
    size: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    // Rotated by 270°, the text's top edge faces left: its anchor is the top-left corner of
    // the unrotated box, which lands at the bottom-left of the rotated one.
    let style = style(size, color).pos(Pos::new(HPos::Left, VPos::Top)).transform(FontTransform::Rotate270);
    area.draw_text(s, &style, (x + (TOP_SHIFT * size).round() as i32, y))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pixels darker than mid-grey of a `w`×`h` picture drawn by `draw`.
    fn inked(w: u32, h: u32, draw: impl Fn(&DrawingArea<BitMapBackend, Shift>)) -> Vec<(i32, i32)> {
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw(&area);
            area.present().unwrap();
        }
        (0..h as i32)
            .flat_map(|y| (0..w as i32).map(move |x| (x, y)))
            .filter(|&(x, y)| buf[((y as u32 * w + x as u32) * 3) as usize] < 128)
            .collect()
    }

    #[test]
    fn the_embedded_font_registers_and_measures() {
        register().unwrap();
        register().unwrap(); // idempotent
        let (a, b) = (text_width("m", 20.0), text_width("mm", 20.0));
        assert!(a > 5 && (b - 2 * a).abs() <= 1, "{a} {b}");
        assert!(text_width("a wider label", 20.0) > text_width("label", 20.0));
        assert_eq!(text_width("", 20.0), 0);
        assert!(text_width("m", 40.0) > text_width("m", 20.0));
        assert_eq!(text_height(18.0), 18);
    }

    #[test]
    fn text_sets_pixels_inside_its_box_only() {
        let (x, y, size) = (10, 10, 24.0);
        let s = "Hgy ±4";
        let w = text_width(s, size);
        let ink = inked(160, 60, |area| draw_text(area, x, y, s, BLACK, size).unwrap());
        assert!(ink.len() > 50, "the text drew {} pixels", ink.len());
        let (x0, x1) = (ink.iter().map(|p| p.0).min().unwrap(), ink.iter().map(|p| p.0).max().unwrap());
        let (y0, y1) = (ink.iter().map(|p| p.1).min().unwrap(), ink.iter().map(|p| p.1).max().unwrap());
        // Glyphs start a pixel or two right of the pen (their side bearing).
        assert!(x0 >= x && x1 <= x + w + 1, "x {x0}..{x1}, box {x}..{}", x + w);
        assert!(y0 >= y && y1 <= y + text_height(size), "y {y0}..{y1}, box {y}..{}", y + text_height(size));
        // Capitals are most of the box high.
        assert!(y1 - y0 >= (0.6 * size) as i32, "y {y0}..{y1}");
    }

    #[test]
    fn vertical_text_reads_bottom_to_top() {
        let (x, y, size) = (10, 150, 20.0);
        let s = "tasks";
        let w = text_width(s, size);
        let ink = inked(60, 170, |area| draw_text_vertical(area, x, y, s, BLACK, size).unwrap());
        assert!(!ink.is_empty());
        let (x0, x1) = (ink.iter().map(|p| p.0).min().unwrap(), ink.iter().map(|p| p.0).max().unwrap());
        let (y0, y1) = (ink.iter().map(|p| p.1).min().unwrap(), ink.iter().map(|p| p.1).max().unwrap());
        assert!(x0 >= x && x1 <= x + text_height(size), "x {x0}..{x1}");
        assert!(y0 >= y - w - 1 && y1 <= y, "y {y0}..{y1}, box {}..{y}", y - w);
        // Taller than wide: it is turned.
        assert!(y1 - y0 > 2 * (x1 - x0), "x {x0}..{x1}, y {y0}..{y1}");
    }
}
