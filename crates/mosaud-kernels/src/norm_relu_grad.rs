//! The critic ensemble's hidden-layer tail for training: LayerNorm (no affine), a per-row
//! scale and offset, ReLU, forward keeping what the backward needs (the input and two
//! numbers per row), and the backward of one row. Eager autograd runs about eight passes
//! over `[E, B, W]` for the pair and, in bf16, converts at each; this is three passes
//! forward (two for the statistics) and two backward, in f32 whatever the storage, rounding
//! once at each store.
//!
//! Forward, as [`crate::norm_relu`]: x̂ = (z − μ)·r, a = x̂·scale + offset, y = max(0, a),
//! with μ the row's mean and r = 1/√(σ² + ε). Backward, for the cotangent dy of y:
//! da = dy where a > 0 (else 0); d scale += da·x̂, d offset += da (summed over the rows of a
//! member); g = da·scale; dz = r·(g − mean(g) − x̂·mean(g·x̂)) (LayerNorm's backward);
//! d bias += dz (the bias of the dense layer that produced z). The mask is recomputed from z
//! with the forward's own expression, so it is the forward's bit for bit.

use crate::bf16::Lane;
use crate::norm_relu::{LANES, lane_sum, multiversioned};

/// What the backward of a row needs besides its input: LayerNorm's mean and 1/√(σ² + ε).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowStats {
    pub mean: f32,
    pub rstd: f32,
}

/// The statistics of `row` (two passes, so that the variance does not cancel). An empty row
/// gives mean 0 and 1/√ε.
#[inline(always)]
pub(crate) fn row_stats<T: Lane>(row: &[T], eps: f32) -> RowStats {
    let w = row.len().max(1) as f32;
    let mean = lane_sum(row, |x| x) / w;
    let var = lane_sum(row, |x| (x - mean) * (x - mean)) / w;
    RowStats { mean, rstd: 1.0 / (var + eps).sqrt() }
}

/// The per-member sums the backward adds into, each `W` long (one member's parameters).
pub struct ParamGrads<'a> {
    pub scale: &'a mut [f32],
    pub offset: &'a mut [f32],
    /// Of the bias of the dense layer before the LayerNorm.
    pub bias: &'a mut [f32],
}

multiversioned! {
    /// `out` ← max(0, LayerNorm(z)·scale + offset) for one row (all slices `W` long), the
    /// statistics returned for [`norm_scale_shift_relu_backward`]. The same arithmetic as
    /// [`crate::norm_relu::norm_scale_shift_relu`], so the same values.
    pub fn norm_scale_shift_relu_saving<T: Lane>(z: &[T], out: &mut [T], scale: &[f32], offset: &[f32], eps: f32) -> RowStats
        => saving_portable
}

multiversioned! {
    /// The backward of one row of [`norm_scale_shift_relu_saving`]: `grad` holds dy on entry
    /// and dz on return; the member's parameter gradients are added into `acc`. All slices
    /// are `W` long.
    pub fn norm_scale_shift_relu_backward<T: Lane>(z: &[T], stats: RowStats, scale: &[f32], offset: &[f32], grad: &mut [T], acc: &mut ParamGrads<'_>) -> ()
        => backward_portable
}

#[inline(always)]
fn saving_portable<T: Lane>(z: &[T], out: &mut [T], scale: &[f32], offset: &[f32], eps: f32) -> RowStats {
    let w = z.len();
    assert!(out.len() == w && scale.len() == w && offset.len() == w, "norm_scale_shift_relu_saving: lengths differ");
    let RowStats { mean, rstd: r } = row_stats(z, eps);
    for (((y, x), &s), &o) in out.iter_mut().zip(z).zip(scale).zip(offset) {
        *y = T::store(((x.load() - mean) * r * s + o).max(0.0));
    }
    RowStats { mean, rstd: r }
}

#[inline(always)]
fn backward_portable<T: Lane>(
    z: &[T],
    stats: RowStats,
    scale: &[f32],
    offset: &[f32],
    grad: &mut [T],
    acc: &mut ParamGrads<'_>,
) {
    let w = z.len();
    assert!(
        [grad.len(), scale.len(), offset.len(), acc.scale.len(), acc.offset.len(), acc.bias.len()] == [w; 6],
        "norm_scale_shift_relu_backward: lengths differ"
    );
    if w == 0 {
        return;
    }
    // Blocks of LANES with fixed-size arrays, so that the loops vectorise; the tail in
    // blocks of one.
    let (zb, zt) = z.as_chunks::<LANES>();
    let (sb, st) = scale.as_chunks::<LANES>();
    let (ob, ot) = offset.as_chunks::<LANES>();
    // Pass 1: da (over dy, in place), the affine's gradients and the two row sums.
    let mut sums = Sums::<LANES>::default();
    let mut tail = Sums::<1>::default();
    {
        let (gb, gt) = grad.as_chunks_mut::<LANES>();
        let (dsb, dst) = acc.scale.as_chunks_mut::<LANES>();
        let (dob, dot) = acc.offset.as_chunks_mut::<LANES>();
        for i in 0..zb.len() {
            affine_block(&zb[i], &mut gb[i], &sb[i], &ob[i], &mut dsb[i], &mut dob[i], stats, &mut sums);
        }
        let (gt, dst, dot) = (gt.as_chunks_mut::<1>().0, dst.as_chunks_mut::<1>().0, dot.as_chunks_mut::<1>().0);
        let (zt, st, ot) = (zt.as_chunks::<1>().0, st.as_chunks::<1>().0, ot.as_chunks::<1>().0);
        for i in 0..zt.len() {
            affine_block(&zt[i], &mut gt[i], &st[i], &ot[i], &mut dst[i], &mut dot[i], stats, &mut tail);
        }
    }
    let n = w as f32;
    let mean_g = (sums.g.iter().sum::<f32>() + tail.g[0]) / n;
    let mean_gx = (sums.gx.iter().sum::<f32>() + tail.gx[0]) / n;
    // Pass 2: dz. da was stored in `grad`; in bf16 it is exact, since dy was bf16 and da is
    // dy or 0.
    let (gb, gt) = grad.as_chunks_mut::<LANES>();
    let (bb, bt) = acc.bias.as_chunks_mut::<LANES>();
    for i in 0..zb.len() {
        norm_block(&zb[i], &mut gb[i], &sb[i], &mut bb[i], stats, mean_g, mean_gx);
    }
    let (gt, bt) = (gt.as_chunks_mut::<1>().0, bt.as_chunks_mut::<1>().0);
    let (zt, st) = (zt.as_chunks::<1>().0, st.as_chunks::<1>().0);
    for i in 0..zt.len() {
        norm_block(&zt[i], &mut gt[i], &st[i], &mut bt[i], stats, mean_g, mean_gx);
    }
}

/// Partial sums of g = da·scale and g·x̂, one per lane.
struct Sums<const N: usize> {
    g: [f32; N],
    gx: [f32; N],
}

impl<const N: usize> Default for Sums<N> {
    fn default() -> Self {
        Self { g: [0.0; N], gx: [0.0; N] }
    }
}

/// Pass 1 over N entries: da over dy, d scale += da·x̂, d offset += da, and the sums.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn affine_block<T: Lane, const N: usize>(
    z: &[T; N],
    grad: &mut [T; N],
    scale: &[f32; N],
    offset: &[f32; N],
    d_scale: &mut [f32; N],
    d_offset: &mut [f32; N],
    stats: RowStats,
    sums: &mut Sums<N>,
) {
    for j in 0..N {
        let xhat = (z[j].load() - stats.mean) * stats.rstd;
        // ReLU's mask as bits (dy where a > 0, else +0), which vectorises where a branch
        // or a float select on the loaded value did not.
        let keep = if xhat * scale[j] + offset[j] > 0.0 { u32::MAX } else { 0 };
        let da = f32::from_bits(grad[j].load().to_bits() & keep);
        d_scale[j] += da * xhat;
        d_offset[j] += da;
        let g = da * scale[j];
        sums.g[j] += g;
        sums.gx[j] += g * xhat;
        grad[j] = T::store(da);
    }
}

/// Pass 2 over N entries: dz = r·(g − mean(g) − x̂·mean(g·x̂)) over da, d bias += dz.
#[inline(always)]
fn norm_block<T: Lane, const N: usize>(
    z: &[T; N],
    grad: &mut [T; N],
    scale: &[f32; N],
    d_bias: &mut [f32; N],
    stats: RowStats,
    mean_g: f32,
    mean_gx: f32,
) {
    for j in 0..N {
        let xhat = (z[j].load() - stats.mean) * stats.rstd;
        let dz = stats.rstd * (grad[j].load() * scale[j] - mean_g - xhat * mean_gx);
        d_bias[j] += dz;
        grad[j] = T::store(dz);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bf16::Bf16;

    /// Forward and backward of one row in f64 by the formulas of the module's doc.
    fn reference(z: &[f64], s: &[f64], o: &[f64], dy: &[f64], eps: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let r = 1.0 / (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n + eps).sqrt();
        let xhat: Vec<f64> = z.iter().map(|v| (v - mean) * r).collect();
        let a: Vec<f64> = xhat.iter().zip(s).zip(o).map(|((x, s), o)| x * s + o).collect();
        let y = a.iter().map(|a| a.max(0.0)).collect();
        let da: Vec<f64> = a.iter().zip(dy).map(|(a, d)| if *a > 0.0 { *d } else { 0.0 }).collect();
        let g: Vec<f64> = da.iter().zip(s).map(|(d, s)| d * s).collect();
        let mg = g.iter().sum::<f64>() / n;
        let mgx = g.iter().zip(&xhat).map(|(g, x)| g * x).sum::<f64>() / n;
        let dz = g.iter().zip(&xhat).map(|(g, x)| r * (g - mg - x * mgx)).collect();
        let ds = da.iter().zip(&xhat).map(|(d, x)| d * x).collect();
        (y, dz, ds, da)
    }

    fn inputs(w: usize) -> [Vec<f32>; 4] {
        let f = |a: usize, b: usize, c: f32, d: f32| (0..w).map(|i| ((i * a % b) as f32 - c) * d).collect::<Vec<_>>();
        [f(37, 17, 8.0, 0.3), f(7, 5, -3.0, 0.2), f(11, 7, 3.0, 0.1), f(13, 9, 4.0, 0.05)]
    }

    #[test]
    fn f32_rows_match_the_f64_formulas() {
        for w in [1usize, 3, 8, 9, 256] {
            let [z, s, o, dy] = inputs(w);
            let d = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
            let (y_want, dz_want, ds_want, da_want) = reference(&d(&z), &d(&s), &d(&o), &d(&dy), 1e-6);
            let mut y = vec![0.0f32; w];
            let stats = norm_scale_shift_relu_saving(&z, &mut y, &s, &o, 1e-6);
            let mut grad = dy.clone();
            let (mut gs, mut go, mut gb) = (vec![1.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
            let mut acc = ParamGrads { scale: &mut gs, offset: &mut go, bias: &mut gb };
            norm_scale_shift_relu_backward(&z, stats, &s, &o, &mut grad, &mut acc);
            let close = |got: &[f32], want: &[f64], add: f64, what: &str| {
                for (i, (&g, &w_)) in got.iter().zip(want).enumerate() {
                    let want = w_ + add;
                    assert!(
                        (f64::from(g) - want).abs() <= 1e-4 * (1.0 + want.abs()),
                        "w {w} {what}[{i}]: {g} vs {want}"
                    );
                }
            };
            close(&y, &y_want, 0.0, "y");
            close(&grad, &dz_want, 0.0, "dz");
            close(&gb, &dz_want, 0.0, "d bias");
            close(&gs, &ds_want, 1.0, "d scale (added to 1)");
            close(&go, &da_want, 0.0, "d offset");
        }
    }

    #[test]
    fn the_saving_forward_equals_the_inference_pass_and_bf16_rounds_once() {
        let [z, s, o, _] = inputs(256);
        let zb: Vec<Bf16> = z.iter().map(|&v| Bf16::from_f32(v)).collect();
        let mut inplace = zb.clone();
        crate::norm_relu::norm_scale_shift_relu(&mut inplace, &s, &o, 1e-6);
        let mut out = vec![Bf16(0); 256];
        norm_scale_shift_relu_saving(&zb, &mut out, &s, &o, 1e-6);
        assert_eq!(out, inplace);
        // bf16 backward = the f32 backward on the same (bf16-exact) inputs, rounded at the store.
        let zf: Vec<f32> = zb.iter().map(|v| v.to_f32()).collect();
        let dyb: Vec<Bf16> = (0..256).map(|i| Bf16::from_f32(((i % 13) as f32 - 6.0) * 0.01)).collect();
        let mut gf: Vec<f32> = dyb.iter().map(|v| v.to_f32()).collect();
        let mut gb = dyb.clone();
        let st = row_stats(&zf, 1e-6);
        let acc = |g: &mut dyn FnMut(&mut ParamGrads<'_>)| {
            let (mut a, mut b, mut c) = (vec![0.0; 256], vec![0.0; 256], vec![0.0; 256]);
            g(&mut ParamGrads { scale: &mut a, offset: &mut b, bias: &mut c });
            (a, b, c)
        };
        let f = acc(&mut |p| norm_scale_shift_relu_backward(&zf, st, &s, &o, &mut gf, p));
        let b = acc(&mut |p| norm_scale_shift_relu_backward(&zb, st, &s, &o, &mut gb, p));
        assert_eq!(f, b, "the parameter sums are f32 either way");
        assert!(gb.iter().zip(&gf).all(|(b, f)| *b == Bf16::from_f32(*f)));
    }
}
