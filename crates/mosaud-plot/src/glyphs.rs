//! Text as pixels: font8x8's public-domain 8×8 bitmap glyphs, each pixel drawn as a
//! `scale`×`scale` square.
//!
//! plotters' text needs a TrueType font from the system (or one embedded through its `ttf` /
//! `ab_glyph` features); a fresh machine has none, and this workspace builds plotters
//! without those features, so every label of every mosaud plot is drawn from these glyphs.
//! Only the basic (ASCII) set is used; other characters are left blank, one glyph wide.

use font8x8::UnicodeFonts;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The side of one glyph in font pixels; on the picture it is `GLYPH * scale` pixels.
pub const GLYPH: i32 = 8;

/// The bitmap of `c`: one byte per row, top first, bit `k` the `k`-th column from the left.
fn bitmap(c: char) -> [u8; 8] {
    font8x8::BASIC_FONTS.get(c).unwrap_or([0; 8])
}

/// The width in pixels of `s` written at `scale` (every glyph is `8 * scale` wide).
pub fn text_width(s: &str, scale: i32) -> i32 {
    s.chars().count() as i32 * GLYPH * scale
}

/// The height in pixels of one line written at `scale`.
pub fn text_height(scale: i32) -> i32 {
    GLYPH * scale
}

/// Writes `s` with its top-left corner at (`x`, `y`) of `area`, glyphs scaled by `scale`.
///
/// Pixels outside the area are clipped by plotters; backend errors are ignored (a bitmap
/// backend only fails when it writes the file, at `present`).
pub fn draw_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: i32,
    y: i32,
    s: &str,
    color: RGBColor,
    scale: i32,
) {
    for (k, c) in s.chars().enumerate() {
        for (row, bits) in bitmap(c).iter().enumerate() {
            for col in 0..GLYPH {
                if bits & (1 << col) != 0 {
                    let (px, py) = (x + (k as i32 * GLYPH + col) * scale, y + row as i32 * scale);
                    square(area, px, py, color, scale);
                }
            }
        }
    }
}

/// Writes `s` turned 90° counter-clockwise (reading bottom to top, as a y-axis label), with
/// the bottom-left corner of its first glyph at (`x`, `y`): it occupies
/// `x .. x + text_height(scale)` horizontally and `y - text_width(s, scale) .. y` vertically.
pub fn draw_text_vertical<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: i32,
    y: i32,
    s: &str,
    color: RGBColor,
    scale: i32,
) {
    for (k, c) in s.chars().enumerate() {
        for (row, bits) in bitmap(c).iter().enumerate() {
            for col in 0..GLYPH {
                if bits & (1 << col) != 0 {
                    // Row r of the glyph becomes column r; column c becomes the row c up from y.
                    let (px, py) = (x + row as i32 * scale, y - (k as i32 * GLYPH + col + 1) * scale);
                    square(area, px, py, color, scale);
                }
            }
        }
    }
}

/// One font pixel: a filled `scale`×`scale` square at (`px`, `py`). plotters fills a
/// rectangle up to, not including, its second corner, so that corner is one past the square.
fn square<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, px: i32, py: i32, color: RGBColor, scale: i32) {
    let _ = area.draw(&Rectangle::new([(px, py), (px + scale, py + scale)], color.filled()));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widths_count_characters_not_bytes() {
        assert_eq!(text_width("abc", 2), 48);
        assert_eq!(text_width("", 3), 0);
        assert_eq!(text_width("±1", 1), 16);
        assert_eq!(text_height(2), 16);
    }

    #[test]
    fn glyphs_set_pixels_inside_their_box_only() {
        let (w, h) = (40u32, 20u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw_text(&area, 2, 2, "A", BLACK, 2);
            area.present().unwrap();
        }
        let dark = |x: u32, y: u32| buf[((y * w + x) * 3) as usize] < 128;
        let inked: Vec<(u32, u32)> =
            (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).filter(|&(x, y)| dark(x, y)).collect();
        assert!(!inked.is_empty(), "'A' drew nothing");
        assert!(inked.iter().all(|&(x, y)| (2..18).contains(&x) && (2..18).contains(&y)), "{inked:?}");
        // Every font pixel is a solid 2×2 square (no gaps between them).
        let bits: u32 = bitmap('A').iter().map(|b| b.count_ones()).sum();
        assert_eq!(inked.len() as u32, 4 * bits);
    }

    #[test]
    fn vertical_text_reads_bottom_to_top() {
        let (w, h) = (20u32, 40u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw_text_vertical(&area, 2, 30, "I", BLACK, 1);
            area.present().unwrap();
        }
        let dark = |x: u32, y: u32| buf[((y * w + x) * 3) as usize] < 128;
        let inked: Vec<(u32, u32)> =
            (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).filter(|&(x, y)| dark(x, y)).collect();
        let bits: u32 = bitmap('I').iter().map(|b| b.count_ones()).sum();
        assert_eq!(inked.len() as u32, bits);
        assert!(inked.iter().all(|&(x, y)| (2..10).contains(&x) && (22..30).contains(&y)), "{inked:?}");
    }
}
