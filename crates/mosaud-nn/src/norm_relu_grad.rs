//! The critic ensemble's hidden-layer tail in training, over `[K, B, W]` tensors of f32 or
//! bf16: LayerNorm (no affine) + each member's scale and offset + ReLU, forward keeping its
//! row statistics, and the hand-written backward (`mosaud_kernels::norm_relu_grad`).
//!
//! Members are split over torch's OpenMP threads, all rows of a member on one thread, so its
//! parameter sums have one writer and come out the same on any thread count.
//!
//! Why: eager autograd runs about eight passes over the activations for this tail and, in
//! bf16, converts to f32 and back at each; in a bf16 critic step they took more time than
//! the AMX matmuls (docs/precision.md).

use crate::tensor_memory::{f32_slice, raw_rows, raw_rows_bf16};
use mosaud_kernels::bf16::Lane;
use mosaud_kernels::norm_relu_grad::{
    ParamGrads, RowStats, norm_scale_shift_relu_backward, norm_scale_shift_relu_saving,
};
use mosaud_kernels::raw_rows::RawRows;
use tch::{Device, Kind, Tensor};

/// What [`backward_`] needs of a forward: its input and the rows' statistics.
#[derive(Debug)]
pub struct Saved {
    z: Tensor,
    stats: Vec<RowStats>,
}

/// The parameter gradients of one layer's tail, each `[K, 1, W]` f32 (the parameters' shapes).
#[derive(Debug)]
pub struct TailGrads {
    pub scale: Tensor,
    pub offset: Tensor,
    /// Of the bias of the dense layer that produced `z`.
    pub bias: Tensor,
}

fn check(z: &Tensor, scale: &Tensor, offset: &Tensor) -> (usize, usize, usize) {
    assert!(
        z.device() == Device::Cpu && matches!(z.kind(), Kind::Float | Kind::BFloat16) && z.is_contiguous(),
        "norm_relu_grad: needs a contiguous CPU f32/bf16 tensor, got {:?} {:?}",
        z.kind(),
        z.device()
    );
    let size = z.size();
    let [k, b, w] = size[..] else { panic!("norm_relu_grad: z must be [K, B, W], got {size:?}") };
    for (name, t) in [("scale", scale), ("offset", offset)] {
        assert!(t.size() == [k, 1, w] && t.kind() == Kind::Float, "norm_relu_grad: {name} must be [K, 1, W] f32");
    }
    (k as usize, b as usize, w as usize)
}

/// max(0, LayerNorm(z)·scale[k] + offset[k]) for `z [K, B, W]` (f32 or bf16, contiguous, CPU,
/// no gradient needed) with `scale`, `offset` `[K, 1, W]` f32: the output in `z`'s dtype and
/// what [`backward_`] needs. The same values as `crate::norm_relu::norm_scale_shift_relu_`.
pub fn forward_saving(z: &Tensor, scale: &Tensor, offset: &Tensor, eps: f64) -> (Tensor, Saved) {
    let (k, b, w) = check(z, scale, offset);
    let (scale, offset) = (scale.contiguous(), offset.contiguous());
    let out = z.empty_like();
    let mut stats = vec![RowStats { mean: 0.0, rstd: 0.0 }; k * b];
    let eps = eps as f32;
    // SAFETY: `scale` and `offset` are this function's own handles (or the caller's tensors,
    // only read); no tensor op runs while the slices live.
    let (s, o) = unsafe { (f32_slice(&scale), f32_slice(&offset)) };
    let st = RawRows::from_mut_slice(&mut stats);
    let run = |rows: usize, f: &(dyn Fn(usize) + Sync)| crate::omp::parallel_chunks(rows, &|r| r.for_each(f));
    match z.kind() {
        Kind::Float => {
            // SAFETY: `out` is fresh (no other handle); `z` is only read; no tensor op runs
            // until the rows' last use, and each row index goes to one thread (`forward_row`).
            let (zr, outr) = unsafe { (raw_rows(z), raw_rows(&out)) };
            run(k * b, &|r| forward_row(zr, outr, st, r, b, w, s, o, eps));
        }
        _ => {
            // SAFETY: as for f32.
            let (zr, outr) = unsafe { (raw_rows_bf16(z), raw_rows_bf16(&out)) };
            run(k * b, &|r| forward_row(zr, outr, st, r, b, w, s, o, eps));
        }
    }
    (out, Saved { z: z.shallow_clone(), stats })
}

#[allow(clippy::too_many_arguments)]
fn forward_row<T: Lane>(
    z: RawRows<'_, T>,
    out: RawRows<'_, T>,
    stats: RawRows<'_, RowStats>,
    r: usize,
    b: usize,
    w: usize,
    scale: &[f32],
    offset: &[f32],
    eps: f32,
) {
    let m = (r / b) * w;
    // SAFETY: row `r` of each buffer is this call's alone (`parallel_chunks` hands each index
    // to one thread once); `z` is only read.
    let (zr, outr, st) = unsafe { (z.row(r * w, w), out.row(r * w, w), stats.row(r, 1)) };
    st[0] = norm_scale_shift_relu_saving(zr, outr, &scale[m..m + w], &offset[m..m + w], eps);
}

/// The backward of [`forward_saving`]: `grad [K, B, W]` (the cotangent of its output, in z's
/// dtype, contiguous) becomes the cotangent of `z` in place; returns the gradients of
/// `scale`, `offset` and the bias before the LayerNorm, summed over each member's rows.
/// `grad` must be its own memory (not `z`'s, `scale`'s or `offset`'s).
pub fn backward_(saved: &Saved, scale: &Tensor, offset: &Tensor, grad: &Tensor) -> TailGrads {
    let (k, b, w) = check(&saved.z, scale, offset);
    assert!(
        grad.size() == saved.z.size() && grad.kind() == saved.z.kind() && grad.is_contiguous(),
        "norm_relu_grad: grad must be like z"
    );
    let (start, end) =
        (grad.data_ptr() as usize, grad.data_ptr() as usize + grad.numel() * grad.kind().elt_size_in_bytes());
    for (name, t) in [("z", &saved.z), ("scale", scale), ("offset", offset)] {
        let p = t.data_ptr() as usize;
        assert!(p < start || p >= end, "norm_relu_grad: grad shares memory with {name}");
    }
    let (scale, offset) = (scale.contiguous(), offset.contiguous());
    let zeros = || Tensor::zeros([k as i64, 1, w as i64], (Kind::Float, Device::Cpu));
    let sums = TailGrads { scale: zeros(), offset: zeros(), bias: zeros() };
    // SAFETY: as in `forward_saving`: only read, no tensor op while the slices live.
    let (s, o) = unsafe { (f32_slice(&scale), f32_slice(&offset)) };
    // SAFETY: fresh tensors without other handles; member m's row of each is written only by
    // the one thread that takes m (`backward_member`), and no tensor op runs meanwhile.
    let acc = unsafe { [raw_rows(&sums.scale), raw_rows(&sums.offset), raw_rows(&sums.bias)] };
    let stats = &saved.stats[..];
    let run = |f: &(dyn Fn(usize) + Sync)| crate::omp::parallel_chunks(k, &|r| r.for_each(f));
    match grad.kind() {
        Kind::Float => {
            // SAFETY: `z` is only read and `grad` (its own memory, checked above) is written
            // only through member m's rows by the thread that takes m; no tensor op runs until
            // the rows' last use.
            let (zr, gr) = unsafe { (raw_rows(&saved.z), raw_rows(grad)) };
            run(&|m| backward_member(zr, gr, stats, acc, m, b, w, s, o));
        }
        _ => {
            // SAFETY: as for f32.
            let (zr, gr) = unsafe { (raw_rows_bf16(&saved.z), raw_rows_bf16(grad)) };
            run(&|m| backward_member(zr, gr, stats, acc, m, b, w, s, o));
        }
    }
    sums
}

#[allow(clippy::too_many_arguments)]
fn backward_member<T: Lane>(
    z: RawRows<'_, T>,
    grad: RawRows<'_, T>,
    stats: &[RowStats],
    acc: [RawRows<'_>; 3],
    m: usize,
    b: usize,
    w: usize,
    scale: &[f32],
    offset: &[f32],
) {
    let p = m * w;
    // SAFETY: member m's rows of `grad` and of the three sums are this call's alone (one
    // thread per member index); `z` is only read.
    let [ds, dof, db] = acc.map(|a| unsafe { a.row(p, w) });
    let mut sums = ParamGrads { scale: ds, offset: dof, bias: db };
    for (r, &st) in stats.iter().enumerate().skip(m * b).take(b) {
        // SAFETY: as above.
        let (zr, gr) = unsafe { (z.row(r * w, w), grad.row(r * w, w)) };
        norm_scale_shift_relu_backward(zr, st, &scale[p..p + w], &offset[p..p + w], gr, &mut sums);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Autograd through the eager chain, in f64: output, ∂z, ∂scale, ∂offset and Σ_B ∂z.
    fn eager(z: &Tensor, scale: &Tensor, offset: &Tensor, cot: &Tensor) -> [Tensor; 5] {
        let d = |t: &Tensor| t.to_kind(Kind::Double).detach().set_requires_grad(true);
        let (z, s, o) = (d(z), d(scale), d(offset));
        let w = z.size()[2];
        let normed = z.layer_norm([w], None::<Tensor>, None::<Tensor>, 1e-6, false);
        let y = o.addcmul(&normed, &s).relu();
        (&y * cot.to_kind(Kind::Double)).sum(Kind::Double).backward();
        let dz = z.grad();
        let dbias = dz.sum_dim_intlist([1i64].as_slice(), true, Kind::Double);
        [y.detach(), dz, s.grad(), o.grad(), dbias]
    }

    #[test]
    #[should_panic(expected = "grad shares memory with z")]
    fn a_gradient_over_its_own_input_is_refused() {
        let opts = (Kind::Float, Device::Cpu);
        let z = Tensor::randn([1, 2, 8], opts);
        let (scale, offset) = (Tensor::ones([1, 1, 8], opts), Tensor::zeros([1, 1, 8], opts));
        let (_, saved) = forward_saving(&z, &scale, &offset, 1e-6);
        backward_(&saved, &scale, &offset, &z);
    }

    #[test]
    fn matches_autograd_in_f32_on_several_threads_and_bf16_within_its_rounding() {
        tch::manual_seed(0);
        tch::set_num_threads(2);
        let opts = (Kind::Float, Device::Cpu);
        let z = Tensor::randn([3, 7, 64], opts) * 2.0 + 0.5;
        let scale = Tensor::randn([3, 1, 64], opts) * 0.3 + 1.0;
        let offset = Tensor::randn([3, 1, 64], opts) * 0.2;
        let cot = Tensor::randn([3, 7, 64], opts);
        for (kind, tol) in [(Kind::Float, 1e-5), (Kind::BFloat16, 2e-2)] {
            let (zk, ck) = (z.to_kind(kind), cot.to_kind(kind));
            let want = eager(&zk, &scale, &offset, &ck);
            let (y, saved) = forward_saving(&zk, &scale, &offset, 1e-6);
            let grad = ck.copy();
            let g = backward_(&saved, &scale, &offset, &grad);
            for (name, got, want) in [
                ("y", &y, &want[0]),
                ("dz", &grad, &want[1]),
                ("d scale", &g.scale, &want[2]),
                ("d offset", &g.offset, &want[3]),
                ("d bias", &g.bias, &want[4]),
            ] {
                let e = crate::precision_check::relative_error(got, want);
                assert!(e <= tol, "{kind:?} {name}: relative error {e} against autograd");
            }
        }
    }
}
