//! [`Frame`]: one RGB image, rows top to bottom, and the few pixel statistics the tests and
//! the encoders need.

/// A rectangle of pixels: columns `x..x + w`, rows `y..y + h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl Rect {
    /// The square of side `2·half + 1` centred on (`cx`, `cy`), cut to a `width`×`height` image.
    pub fn around(cx: f64, cy: f64, half: u32, width: u32, height: u32) -> Self {
        let clamp = |v: f64, max: u32| v.round().clamp(0.0, f64::from(max)) as u32;
        let (x0, y0) = (clamp(cx - f64::from(half), width), clamp(cy - f64::from(half), height));
        let (x1, y1) = (clamp(cx + f64::from(half) + 1.0, width), clamp(cy + f64::from(half) + 1.0, height));
        Self { x: x0, y: y0, w: x1 - x0, h: y1 - y0 }
    }
}

/// An RGB image, 3 bytes per pixel, `width · height · 3` bytes, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Frame {
    /// A frame of one colour.
    pub fn filled(width: u32, height: u32, color: [u8; 3]) -> Self {
        Self { width, height, rgb: color.repeat((width * height) as usize) }
    }

    /// The whole image as a [`Rect`].
    pub fn full(&self) -> Rect {
        Rect { x: 0, y: 0, w: self.width, h: self.height }
    }

    /// The byte offset of pixel (`x`, `y`).
    pub fn offset(&self, x: u32, y: u32) -> usize {
        ((y * self.width + x) * 3) as usize
    }

    fn values(&self, r: Rect) -> impl Iterator<Item = (usize, u8)> + '_ {
        (r.y..r.y + r.h).flat_map(move |y| {
            let start = self.offset(r.x, y);
            (start..start + (r.w * 3) as usize).map(|i| (i, self.rgb[i]))
        })
    }

    /// Variance of all channel values in `r` (0 for a one-colour region).
    pub fn variance(&self, r: Rect) -> f64 {
        let n = f64::from(r.w * r.h * 3).max(1.0);
        let mean = self.values(r).map(|(_, v)| f64::from(v)).sum::<f64>() / n;
        self.values(r).map(|(_, v)| (f64::from(v) - mean).powi(2)).sum::<f64>() / n
    }

    /// Mean absolute difference of the channel values in `r` between `self` and `other`
    /// (frames of the same size).
    pub fn mean_abs_diff(&self, other: &Frame, r: Rect) -> f64 {
        assert_eq!((self.width, self.height), (other.width, other.height), "frames of different sizes");
        let n = f64::from(r.w * r.h * 3).max(1.0);
        self.values(r).map(|(i, v)| f64::from(v.abs_diff(other.rgb[i]))).sum::<f64>() / n
    }

    /// The frames side by side, left to right, on a common height (shorter ones padded black
    /// at the bottom).
    pub fn side_by_side(frames: &[&Frame]) -> Frame {
        let width = frames.iter().map(|f| f.width).sum();
        let height = frames.iter().map(|f| f.height).max().unwrap_or(0);
        let mut out = Frame::filled(width, height, [0, 0, 0]);
        let mut x0 = 0;
        for f in frames {
            for y in 0..f.height {
                let src = f.offset(0, y);
                let dst = out.offset(x0, y);
                out.rgb[dst..dst + (f.width * 3) as usize].copy_from_slice(&f.rgb[src..src + (f.width * 3) as usize]);
            }
            x0 += f.width;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_and_side_by_side() {
        let a = Frame::filled(4, 2, [10, 20, 30]);
        assert_eq!(a.variance(a.full()), (100.0 + 0.0 + 100.0) / 3.0);
        let mut b = a.clone();
        let o = b.offset(3, 1);
        b.rgb[o] = 110;
        assert_eq!(a.mean_abs_diff(&b, a.full()), 100.0 / 24.0);
        assert_eq!(a.mean_abs_diff(&b, Rect { x: 0, y: 0, w: 3, h: 2 }), 0.0);
        let tall = Frame::filled(1, 3, [255, 255, 255]);
        let s = Frame::side_by_side(&[&a, &tall]);
        assert_eq!((s.width, s.height), (5, 3));
        assert_eq!(&s.rgb[s.offset(4, 2)..s.offset(4, 2) + 3], &[255, 255, 255]);
        assert_eq!(&s.rgb[s.offset(0, 2)..s.offset(0, 2) + 3], &[0, 0, 0]);
        assert_eq!(Rect::around(1.0, 1.0, 2, 4, 2), Rect { x: 0, y: 0, w: 4, h: 2 });
    }
}
