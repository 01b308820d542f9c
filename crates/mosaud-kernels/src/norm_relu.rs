//! One pass of LayerNorm (no affine of its own), a per-row scale and offset, and ReLU, in
//! place over a row: the hidden layer of the critic ensemble in inference (no autograd),
//! where eager torch takes three passes over `[E, B, W]` and, in bf16, converts at each.
//!
//! y = max(0, (x − μ)·r·scale + offset), μ the row's mean, r = 1/√(σ² + ε), σ² the biased
//! variance (as LayerNorm). Statistics and arithmetic are f32 whatever the storage; a bf16
//! row is rounded once, at the store.

use crate::bf16::Lane;
pub(crate) use crate::multiversion::multiversioned;
use crate::norm_relu_grad::{RowStats, row_stats};

/// Lanes of the partial sums: eight f32 accumulators let the reductions vectorise (a single
/// running sum is a serial dependency chain the compiler may not reorder).
pub(crate) const LANES: usize = 8;

/// Σ f(x) over `row`, in `LANES` partial sums added at the end.
#[inline(always)]
pub(crate) fn lane_sum<T: Lane>(row: &[T], f: impl Fn(f32) -> f32) -> f32 {
    let mut acc = [0.0f32; LANES];
    let chunks = row.chunks_exact(LANES);
    let tail: f32 = chunks.remainder().iter().map(|x| f(x.load())).sum();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += f(x.load());
        }
    }
    acc.iter().sum::<f32>() + tail
}

multiversioned! {
    /// Normalises `row` in place with `scale` and `offset` (each `row.len()` long) and `eps`.
    /// Two passes for the statistics (mean, then the squared deviations) so that the variance
    /// does not cancel; a third writes. An empty row is left as it is.
    pub fn norm_scale_shift_relu<T: Lane>(row: &mut [T], scale: &[f32], offset: &[f32], eps: f32) -> ()
        => norm_portable
}

#[inline(always)]
fn norm_portable<T: Lane>(row: &mut [T], scale: &[f32], offset: &[f32], eps: f32) {
    let w = row.len();
    assert!(
        scale.len() == w && offset.len() == w,
        "norm_scale_shift_relu: row {w}, scale {}, offset {}",
        scale.len(),
        offset.len()
    );
    if w == 0 {
        return;
    }
    let RowStats { mean, rstd: r } = row_stats(row, eps);
    // Plain `*` and `+`, not `mul_add`: without the FMA target feature `mul_add` is a libm call.
    for ((x, &s), &o) in row.iter_mut().zip(scale).zip(offset) {
        *x = T::store(((x.load() - mean) * r * s + o).max(0.0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bf16::Bf16;

    /// The same function in f64, from the stored values.
    fn reference(x: &[f64], scale: &[f32], offset: &[f32], eps: f64) -> Vec<f64> {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let r = 1.0 / (var + eps).sqrt();
        x.iter()
            .zip(scale)
            .zip(offset)
            .map(|((v, &s), &o)| ((v - mean) * r * f64::from(s) + f64::from(o)).max(0.0))
            .collect()
    }

    fn row(w: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        // A deterministic spread with a large common offset (what makes one-pass variance cancel).
        let x = (0..w).map(|i| 100.0 + ((i * 37 % 17) as f32 - 8.0) * 0.25).collect();
        let scale = (0..w).map(|i| 0.5 + (i % 5) as f32 * 0.2).collect();
        let offset = (0..w).map(|i| ((i % 7) as f32 - 3.0) * 0.1).collect();
        (x, scale, offset)
    }

    #[test]
    fn f32_rows_match_the_f64_formula() {
        for w in [1usize, 2, 7, 256] {
            let (mut x, scale, offset) = row(w);
            let want = reference(&x.iter().map(|&v| f64::from(v)).collect::<Vec<_>>(), &scale, &offset, 1e-6);
            norm_scale_shift_relu(&mut x, &scale, &offset, 1e-6);
            for (i, (&got, &want)) in x.iter().zip(&want).enumerate() {
                assert!((f64::from(got) - want).abs() <= 1e-4 * (1.0 + want.abs()), "w {w}, [{i}]: {got} vs {want}");
            }
            assert!(x.iter().all(|&v| v >= 0.0), "ReLU");
        }
    }

    #[test]
    fn bf16_rows_are_the_f32_result_rounded_once() {
        let (x, scale, offset) = row(256);
        let mut b: Vec<Bf16> = x.iter().map(|&v| Bf16::from_f32(v)).collect();
        // The f32 computation on the same (bf16-exact) inputs, rounded at the end.
        let mut f: Vec<f32> = b.iter().map(|v| v.to_f32()).collect();
        norm_scale_shift_relu(&mut f, &scale, &offset, 1e-6);
        norm_scale_shift_relu(&mut b, &scale, &offset, 1e-6);
        for (i, (bv, fv)) in b.iter().zip(&f).enumerate() {
            assert_eq!(*bv, Bf16::from_f32(*fv), "[{i}]");
        }
    }

    #[test]
    fn empty_and_constant_rows() {
        norm_scale_shift_relu::<f32>(&mut [], &[], &[], 1e-6);
        // A constant row normalises to 0: the output is relu(offset).
        let mut x = [3.0f32; 4];
        norm_scale_shift_relu(&mut x, &[2.0; 4], &[-1.0, 0.5, 0.0, 2.0], 1e-6);
        assert_eq!(x, [0.0, 0.5, 0.0, 2.0]);
    }
}
