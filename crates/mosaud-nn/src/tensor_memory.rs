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

/// Row access to a contiguous f32 CPU tensor for loops that write rows of several tensors at
/// once, possibly from several threads ([`crate::omp::parallel_chunks`]), which plain
/// `&mut [f32]` borrows cannot express. Only a pointer and a length: every access goes
/// through [`RawRows::row`], bounds-checked, and its contract keeps the rows disjoint.
#[derive(Clone, Copy)]
pub struct RawRows {
    base: *mut f32,
    len: usize,
}

// SAFETY: a RawRows is a pointer and a length; threads that share it take disjoint rows
// through `row`, whose contract forbids overlap.
unsafe impl Send for RawRows {}
unsafe impl Sync for RawRows {}

impl RawRows {
    /// Rows of `t`'s memory (panics unless contiguous f32 on the CPU).
    ///
    /// # Safety
    /// While rows are handed out, nothing else may read or write that memory except through
    /// them, and `t`'s storage must outlive them.
    pub unsafe fn new(t: &Tensor) -> Self {
        // SAFETY: the slice is dropped at once; only its pointer and length are kept, and
        // `row`'s contract governs every later access.
        let s = unsafe { f32_slice_mut(t) };
        Self { base: s.as_mut_ptr(), len: s.len() }
    }

    /// Number of f32 entries.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `[off, off + len)` of the memory (panics when out of bounds).
    ///
    /// # Safety
    /// No other live reference may overlap that range while the slice lives, and the tensor
    /// must outlive it.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn row<'a>(&self, off: usize, len: usize) -> &'a mut [f32] {
        assert!(off + len <= self.len, "row out of bounds");
        // SAFETY: in bounds (checked); exclusivity is the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.base.add(off), len) }
    }
}
