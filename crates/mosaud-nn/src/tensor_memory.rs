//! Raw views of a tensor's memory, for the CPU fast paths that loop over it in Rust (the fused
//! Adam update, the fused GRU cells). One place for the checks and the `unsafe`.

use tch::{Device, Kind, Tensor};

/// Whether `t` is f32 on the CPU (what the fast paths handle).
pub fn is_cpu_f32(t: &Tensor) -> bool {
    t.device() == Device::Cpu && t.kind() == Kind::Float
}

fn check(t: &Tensor) {
    assert!(t.is_contiguous() && is_cpu_f32(t), "tensor memory: expected a contiguous f32 CPU tensor, got {:?} {:?} (contiguous: {})", t.kind(), t.device(), t.is_contiguous());
}

/// The memory of a contiguous f32 CPU tensor (panics otherwise). The caller must not write
/// to it through another handle while the slice lives.
pub fn f32_slice(t: &Tensor) -> &[f32] {
    check(t);
    // SAFETY: checked contiguous f32 CPU memory of `numel` elements, kept alive by the borrow
    // of `t`; no writes through other handles meanwhile (the caller's contract above).
    unsafe { std::slice::from_raw_parts(t.data_ptr() as *const f32, t.numel()) }
}

/// Mutable memory of a contiguous f32 CPU tensor (panics otherwise).
///
/// # Safety
/// While the slice lives, nothing else may read or write that memory: no other slice of it,
/// no tensor op on `t` or on any view sharing its storage.
#[allow(clippy::mut_from_ref)]
pub unsafe fn f32_slice_mut(t: &Tensor) -> &mut [f32] {
    check(t);
    // SAFETY: checked as in `f32_slice`; exclusivity is the caller's contract.
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut f32, t.numel()) }
}
