//! The critic ensemble's hidden-layer tail in inference, in place and in one pass:
//! LayerNorm (no affine), each member's scale and offset, ReLU (`mosaud_kernels::norm_relu`),
//! over `[K, B, W]` activations in f32 or bf16, rows split over torch's OpenMP threads.
//!
//! Why: without autograd, eager torch runs three passes (LayerNorm, `addcmul`, ReLU) and,
//! in bf16, converts to f32 and back in each; at the planner's `[10, 537, 256]` they took
//! about two thirds of a bf16 ten-critic forward (docs/precision.md).

use crate::tensor_memory::{f32_slice, raw_rows, raw_rows_bf16};
use mosaud_kernels::bf16::Lane;
use mosaud_kernels::norm_relu::norm_scale_shift_relu;
use mosaud_kernels::raw_rows::RawRows;
use tch::{Device, Kind, Tensor};

/// Whether [`norm_scale_shift_relu_`] can take `h`: a CPU tensor of f32 or bf16 that needs no
/// gradient (inside `no_grad`, or built from tensors without one).
pub fn applies(h: &Tensor) -> bool {
    h.device() == Device::Cpu && matches!(h.kind(), Kind::Float | Kind::BFloat16) && !h.requires_grad()
}

/// `h [K, B, W]` ← max(0, LayerNorm(h)·scale[k] + offset[k]) in place, with `scale` and
/// `offset` `[K, 1, W]` f32 and LayerNorm's `eps`. Statistics and arithmetic in f32; bf16
/// rows are rounded once, at the store (eager bf16 rounds after each of its three passes).
/// Panics unless `applies(h)`, `h` is contiguous and the shapes agree.
pub fn norm_scale_shift_relu_(h: &Tensor, scale: &Tensor, offset: &Tensor, eps: f64) {
    assert!(applies(h), "norm_scale_shift_relu_: needs a CPU f32/bf16 tensor without autograd, got {:?}", h.kind());
    let size = h.size();
    let [k, b, w] = size[..] else { panic!("norm_scale_shift_relu_: h must be [K, B, W], got {size:?}") };
    for (name, t) in [("scale", scale), ("offset", offset)] {
        assert_eq!(t.size(), [k, 1, w], "norm_scale_shift_relu_: {name} must be [K, 1, W]");
    }
    let (scale, offset) = (scale.contiguous(), offset.contiguous());
    let (b, w) = (b as usize, w as usize);
    // SAFETY: `scale` and `offset` are this function's own contiguous handles (or the callers'
    // tensors, only read); nothing writes them while the slices live (no tensor op runs here).
    let (scale, offset) = unsafe { (f32_slice(&scale), f32_slice(&offset)) };
    let eps = eps as f32;
    match h.kind() {
        // SAFETY: `h` is only accessed through these rows until the call returns (no tensor op
        // runs meanwhile), and each row index below is taken by exactly one thread.
        Kind::Float => rows_in_parallel(unsafe { raw_rows(h) }, b, w, scale, offset, eps),
        // SAFETY: as above.
        _ => rows_in_parallel(unsafe { raw_rows_bf16(h) }, b, w, scale, offset, eps),
    }
}

fn rows_in_parallel<T: Lane>(rows: RawRows<'_, T>, b: usize, w: usize, scale: &[f32], offset: &[f32], eps: f32) {
    let n = rows.len().checked_div(w).unwrap_or(0);
    crate::omp::parallel_chunks(n, &|range| {
        for r in range {
            let member = (r / b) * w;
            // SAFETY: `parallel_chunks` hands each row index to one thread exactly once, so
            // row `r`'s `[r·w, (r+1)·w)` overlaps no other live row.
            let row = unsafe { rows.row(r * w, w) };
            norm_scale_shift_relu(row, &scale[member..member + w], &offset[member..member + w], eps);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The eager chain the pass replaces, in f64.
    fn eager(h: &Tensor, scale: &Tensor, offset: &Tensor) -> Tensor {
        let h = h.to_kind(Kind::Double);
        let w = h.size()[2];
        let normed = h.layer_norm([w], None::<Tensor>, None::<Tensor>, 1e-6, false);
        offset.to_kind(Kind::Double).addcmul(&normed, &scale.to_kind(Kind::Double)).relu()
    }

    #[test]
    fn matches_the_eager_chain_in_f32_and_bf16_on_several_threads() {
        tch::manual_seed(0);
        tch::set_num_threads(2);
        let h = Tensor::randn([3, 5, 64], (Kind::Float, Device::Cpu)) * 2.0 + 0.5;
        let scale = Tensor::randn([3, 1, 64], (Kind::Float, Device::Cpu)) * 0.3 + 1.0;
        let offset = Tensor::randn([3, 1, 64], (Kind::Float, Device::Cpu)) * 0.2;
        for kind in [Kind::Float, Kind::BFloat16] {
            let x = h.to_kind(kind).copy();
            let want = eager(&x, &scale, &offset);
            norm_scale_shift_relu_(&x, &scale, &offset, 1e-6);
            let err = (x.to_kind(Kind::Double) - &want).abs().max().double_value(&[]);
            // f32: rounding of the statistics; bf16: the one rounding of the output (≤ 2⁻⁹
            // of values up to ~4).
            let tol = if kind == Kind::Float { 1e-5 } else { 4.0 / 256.0 };
            assert!(err <= tol, "{kind:?}: max error {err} against the eager chain");
        }
    }

    #[test]
    fn a_tensor_with_autograd_is_refused() {
        let h = Tensor::zeros([1, 2, 4], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        assert!(!applies(&h));
        tch::no_grad(|| assert!(applies(&(&h * 1.0)), "inside no_grad the result has no graph"));
    }
}
