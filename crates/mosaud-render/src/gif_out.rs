//! Animated GIF output: one global palette per video and delta frames.
//!
//! The palette is built from the first frame by NeuQuant (250 colours) plus the caption's
//! colours, and every frame is mapped onto it through a 15-bit lookup table. In a kitchen
//! video only the arm and the objects it moves change, so each frame after the first stores
//! just the rectangle that differs from the previous one, with the unchanged pixels in it
//! transparent: a fraction of a full frame's bytes.

use crate::error::RenderError;
use crate::frame::Frame;
use crate::overlay::{BACKDROP, DONE, PENDING, TEXT};
use plotters::style::RGBColor;
use std::borrow::Cow;
use std::io::Write;

/// The palette index kept for "unchanged" pixels.
const TRANSPARENT: u8 = 255;
/// Colours learnt from the first frame.
const LEARNT: usize = 250;

/// A palette and the lookup table from 15-bit colours to its nearest entry.
struct Palette {
    rgb: Vec<u8>,
    lut: Vec<u8>,
}

impl Palette {
    fn from_frame(frame: &Frame) -> Self {
        let rgba: Vec<u8> = frame.rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
        // Every 10th pixel of a large frame, each of a small one (NeuQuant learns from the
        // pixels it samples).
        let sample = (frame.rgb.len() / 3 / 50_000).clamp(1, 10) as i32;
        let mut rgb = color_quant::NeuQuant::new(sample, LEARNT, &rgba).color_map_rgb();
        for RGBColor(r, g, b) in [TEXT, DONE, PENDING, BACKDROP] {
            rgb.extend([r, g, b]);
        }
        let colors: Vec<[i32; 3]> = rgb.chunks_exact(3).map(|c| [c[0].into(), c[1].into(), c[2].into()]).collect();
        let lut = (0..1usize << 15)
            .map(|key| {
                let centre = [(key >> 10) & 31, (key >> 5) & 31, key & 31].map(|v| (v << 3 | 4) as i32);
                let dist = |c: &[i32; 3]| (0..3).map(|k| (c[k] - centre[k]).pow(2)).sum::<i32>();
                (0..colors.len()).min_by_key(|&i| dist(&colors[i])).unwrap_or(0) as u8
            })
            .collect();
        rgb.resize(256 * 3, 0);
        Self { rgb, lut }
    }

    fn indices(&self, frame: &Frame) -> Vec<u8> {
        let key = |p: &[u8]| (usize::from(p[0] >> 3) << 10) | (usize::from(p[1] >> 3) << 5) | usize::from(p[2] >> 3);
        frame.rgb.chunks_exact(3).map(|p| self.lut[key(p)]).collect()
    }
}

/// Writes an animated GIF frame by frame.
pub struct GifWriter<W: Write> {
    out: Option<W>,
    encoder: Option<(gif::Encoder<W>, Palette)>,
    previous: Vec<u8>,
    size: (u16, u16),
    delay: u16,
    frames: usize,
}

fn gif_err(e: impl std::fmt::Display) -> RenderError {
    RenderError::Renderer(format!("GIF encoding: {e}"))
}

impl<W: Write> GifWriter<W> {
    /// A GIF of `width`×`height` frames shown for `delay_cs` hundredths of a second each (8 =
    /// 12.5 frames per second, the kitchen's control rate), looping forever.
    pub fn new(out: W, width: u32, height: u32, delay_cs: u16) -> Result<Self, RenderError> {
        let side = |v: u32| u16::try_from(v).ok().filter(|&v| v > 0);
        let (Some(w), Some(h)) = (side(width), side(height)) else {
            return Err(RenderError::Size { width, height, why: "a GIF side is 1 to 65535 pixels".into() });
        };
        Ok(Self { out: Some(out), encoder: None, previous: Vec::new(), size: (w, h), delay: delay_cs, frames: 0 })
    }

    /// Appends `frame` (of the writer's size).
    pub fn push(&mut self, frame: &Frame) -> Result<(), RenderError> {
        let (w, h) = self.size;
        if (frame.width, frame.height) != (u32::from(w), u32::from(h)) {
            return Err(RenderError::Size {
                width: frame.width,
                height: frame.height,
                why: format!("this video's frames are {w}x{h}"),
            });
        }
        if self.encoder.is_none() {
            let palette = Palette::from_frame(frame);
            let out = self.out.take().expect("the output is kept until the encoder is made");
            let mut encoder = gif::Encoder::new(out, w, h, &palette.rgb).map_err(gif_err)?;
            encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
            self.encoder = Some((encoder, palette));
        }
        let (encoder, palette) = self.encoder.as_mut().expect("made above");
        let indices = palette.indices(frame);
        let mut out = gif::Frame { delay: self.delay, dispose: gif::DisposalMethod::Keep, ..Default::default() };
        if self.previous.is_empty() {
            (out.width, out.height, out.buffer) = (w, h, Cow::Borrowed(indices.as_slice()));
        } else {
            // The rectangle of changed pixels; unchanged ones inside it are transparent.
            let (wu, hu) = (usize::from(w), usize::from(h));
            let changed = |i: usize| indices[i] != self.previous[i];
            let rows: Vec<usize> = (0..hu).filter(|&y| (0..wu).any(|x| changed(y * wu + x))).collect();
            let cols: Vec<usize> = (0..wu).filter(|&x| rows.iter().any(|&y| changed(y * wu + x))).collect();
            let (y0, y1, x0, x1) = match (rows.first(), rows.last(), cols.first(), cols.last()) {
                (Some(&a), Some(&b), Some(&c), Some(&d)) => (a, b + 1, c, d + 1),
                _ => (0, 1, 0, 1),
            };
            let mut buffer = Vec::with_capacity((y1 - y0) * (x1 - x0));
            for y in y0..y1 {
                for x in x0..x1 {
                    let i = y * wu + x;
                    buffer.push(if changed(i) { indices[i] } else { TRANSPARENT });
                }
            }
            let side = |v: usize| u16::try_from(v).expect("inside the canvas");
            (out.left, out.top, out.width, out.height) = (side(x0), side(y0), side(x1 - x0), side(y1 - y0));
            out.transparent = Some(TRANSPARENT);
            out.buffer = Cow::Owned(buffer);
        }
        encoder.write_frame(&out).map_err(gif_err)?;
        self.previous = indices;
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Ends the GIF and returns the output.
    pub fn finish(self) -> Result<W, RenderError> {
        match self.encoder {
            Some((encoder, _)) => encoder.into_inner().map_err(gif_err),
            None => Err(RenderError::NoFrames),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_through_the_decoder() {
        let mut a = Frame::filled(40, 30, [200, 30, 30]);
        for x in 0..20 {
            let o = a.offset(x, 5);
            a.rgb[o..o + 3].copy_from_slice(&[20, 20, 220]);
        }
        let mut b = a.clone();
        let o = b.offset(30, 20);
        b.rgb[o..o + 3].copy_from_slice(&[255, 255, 255]);
        let mut w = GifWriter::new(Vec::new(), 40, 30, 8).unwrap();
        for f in [&a, &b, &b] {
            w.push(f).unwrap();
        }
        assert_eq!(w.frames(), 3);
        assert!(w.push(&Frame::filled(4, 3, [0, 0, 0])).is_err());
        let bytes = w.finish().unwrap();

        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut d = options.read_info(bytes.as_slice()).unwrap();
        let mut canvas = vec![0u8; 40 * 30 * 4];
        let mut decoded = Vec::new();
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!(f.delay, 8);
            for y in 0..f.height as usize {
                for x in 0..f.width as usize {
                    let src = (y * f.width as usize + x) * 4;
                    if f.buffer[src + 3] > 0 {
                        let dst = ((y + f.top as usize) * 40 + x + f.left as usize) * 4;
                        canvas[dst..dst + 4].copy_from_slice(&f.buffer[src..src + 4]);
                    }
                }
            }
            decoded.push(canvas.clone());
        }
        assert_eq!(decoded.len(), 3);
        // Colours come back within the 15-bit lookup's error; the second frame adds one pixel.
        let px = |c: &[u8], x: usize, y: usize| c[(y * 40 + x) * 4..(y * 40 + x) * 4 + 3].to_vec();
        let near = |p: Vec<u8>, q: [u8; 3]| p.iter().zip(q).all(|(&a, b)| a.abs_diff(b) <= 12);
        assert!(near(px(&decoded[0], 0, 0), [200, 30, 30]), "{:?}", px(&decoded[0], 0, 0));
        assert!(near(px(&decoded[0], 3, 5), [20, 20, 220]));
        assert!(near(px(&decoded[1], 30, 20), [255, 255, 255]));
        assert!(near(px(&decoded[0], 30, 20), [200, 30, 30]));
        assert_eq!(decoded[1], decoded[2]);
        assert!(matches!(GifWriter::new(Vec::new(), 4, 4, 8).unwrap().finish(), Err(RenderError::NoFrames)));
    }
}
