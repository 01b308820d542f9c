//! Raw views of a tensor's memory, for the CPU fast paths that loop over it in Rust (the fused
//! Adam update, the fused GRU cells). One place for the checks and the `unsafe`.
//!
//! Every view borrows its [`Tensor`], so it cannot outlive that handle. What the borrow
//! checker cannot see is the *storage*: [`Tensor::shallow_clone`], views (`select`,
//! `narrow`, `view`, …) and in-place ops (`copy_`, `resize_`, …) on any of them reach the
//! same memory through other handles. Hence the views are `unsafe` to create, and each
//! function's `# Safety` section says what the caller must rule out while the view lives.
//!
//! Checked here, with a panic: the tensor is contiguous f32 on the CPU, its data pointer is
//! aligned, and an empty tensor (whose data pointer may be null) gives an empty view without
//! touching the pointer. [`RawRows::row`] checks bounds, `off + len` overflow included.

use tch::{Device, Kind, Tensor};

pub use mosaud_kernels::bf16::Bf16;
pub use mosaud_kernels::raw_rows::RawRows;

/// Whether `t` is f32 on the CPU (what the fast paths handle).
pub fn is_cpu_f32(t: &Tensor) -> bool {
    t.device() == Device::Cpu && t.kind() == Kind::Float
}

/// Pointer and length of a contiguous f32 CPU tensor's elements; `None` when it has none (the
/// pointer may then be null and must not be used). Panics unless contiguous, f32, CPU, aligned.
fn memory(t: &Tensor) -> Option<(*mut f32, usize)> {
    memory_of::<f32>(t, Kind::Float, "f32")
}

/// [`memory`] for elements of `kind` (called `name` in messages), stored as `T` (of `kind`'s size).
fn memory_of<T>(t: &Tensor, kind: Kind, name: &str) -> Option<(*mut T, usize)> {
    assert!(
        t.is_contiguous() && t.device() == Device::Cpu && t.kind() == kind,
        "tensor memory: expected a contiguous {name} CPU tensor, got {:?} {:?} (contiguous: {})",
        t.kind(),
        t.device(),
        t.is_contiguous()
    );
    assert_eq!(size_of::<T>(), kind.elt_size_in_bytes(), "tensor memory: {kind:?} is not stored as this type");
    let len = t.numel();
    if len == 0 {
        return None;
    }
    let ptr = t.data_ptr() as *mut T;
    assert!(
        !ptr.is_null() && ptr.is_aligned(),
        "tensor memory: data pointer {ptr:p} of {len} {name} values is null or misaligned"
    );
    Some((ptr, len))
}

/// The elements of a contiguous f32 CPU tensor (panics otherwise); empty for an empty tensor.
///
/// # Safety
/// While the returned slice lives, nothing may write to `t`'s storage, nor resize, replace or
/// free it, through any handle: not through another [`Tensor`] sharing it (a
/// [`Tensor::shallow_clone`], a view; e.g. `t.shallow_clone().copy_(…)` or `resize_`), not
/// through a mutable view of this module ([`f32_slice_mut`], [`raw_rows`]), not from libtorch
/// (an autograd or optimiser step that updates `t` in place). Reading it meanwhile is fine.
pub unsafe fn f32_slice(t: &Tensor) -> &[f32] {
    match memory(t) {
        // SAFETY: `ptr` is non-null and aligned, and points to the `len` initialised f32 of
        // `t`'s contiguous CPU storage (checked in `memory`), which the borrow of `t` keeps
        // allocated; the caller rules out writes and reallocation while the slice lives (this
        // function's contract).
        Some((ptr, len)) => unsafe { std::slice::from_raw_parts(ptr, len) },
        None => &[],
    }
}

/// Mutable elements of a contiguous f32 CPU tensor (panics otherwise); empty for an empty
/// tensor.
///
/// # Safety
/// While the slice lives, nothing else may read or write that memory: no other slice or row
/// of it (this module's views included), no tensor op on `t` or on any handle sharing its
/// storage, and no resize, replacement or release of that storage.
#[allow(clippy::mut_from_ref)] // tensors are handles: the exclusivity is the contract above
pub unsafe fn f32_slice_mut(t: &Tensor) -> &mut [f32] {
    match memory(t) {
        // SAFETY: valid, aligned memory of `len` f32 as in `f32_slice`; exclusive access for
        // the slice's lifetime is the caller's contract.
        Some((ptr, len)) => unsafe { std::slice::from_raw_parts_mut(ptr, len) },
        None => &mut [],
    }
}

/// Rows of a contiguous f32 CPU tensor's memory (panics otherwise), for loops that write rows
/// of several tensors at once, possibly from several threads ([`crate::omp::parallel_chunks`]).
/// The result borrows `t`, so neither it nor a row can outlive that handle; every access goes
/// through [`RawRows::row`], bounds-checked, whose own contract keeps live rows disjoint. An
/// empty tensor gives empty rows.
///
/// # Safety
/// Until the last use of the result and of every row taken from it, `t`'s storage is read or
/// written only through those rows, except where no live row overlaps the access (e.g. a
/// tensor op between two parallel parts, when no row is live); and it is not resized,
/// replaced or freed through any handle ([`Tensor::shallow_clone`]s and views included).
pub unsafe fn raw_rows(t: &Tensor) -> RawRows<'_> {
    match memory(t) {
        // SAFETY: `ptr` points to `len` aligned, initialised f32 (checked in `memory`) of a
        // CPU allocation the borrow of `t` keeps alive, and one that holds `len` f32 fits in
        // `isize`; that no other access overlaps the rows and the storage is not reallocated
        // is this function's contract, passed on.
        Some((ptr, len)) => unsafe { RawRows::from_raw_parts(ptr, len) },
        // SAFETY: a zero length; the pointer is not used.
        None => unsafe { RawRows::from_raw_parts(std::ptr::null_mut(), 0) },
    }
}

/// [`raw_rows`] of a contiguous bf16 CPU tensor (panics otherwise), as [`Bf16`] bits.
///
/// # Safety
/// As for [`raw_rows`]: until the last use of the result and of every row taken from it,
/// `t`'s storage is read or written only through those rows, except where no live row overlaps
/// the access; and it is not resized, replaced or freed through any handle.
pub unsafe fn raw_rows_bf16(t: &Tensor) -> RawRows<'_, Bf16> {
    match memory_of::<Bf16>(t, Kind::BFloat16, "bf16") {
        // SAFETY: `ptr` points to `len` aligned, initialised 2-byte values (checked in
        // `memory_of`, `Bf16` is `repr(transparent)` over `u16`, the storage of torch's
        // BFloat16) of a CPU allocation the borrow of `t` keeps alive; exclusivity and no
        // reallocation are this function's contract, passed on.
        Some((ptr, len)) => unsafe { RawRows::from_raw_parts(ptr, len) },
        // SAFETY: a zero length; the pointer is not used.
        None => unsafe { RawRows::from_raw_parts(std::ptr::null_mut::<Bf16>(), 0) },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_see_the_tensor_memory() {
        let t = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]).view([2, 2]);
        // SAFETY: nothing writes to `t` while the slice lives.
        assert_eq!(unsafe { f32_slice(&t) }, &[1.0, 2.0, 3.0, 4.0]);
        // SAFETY: the only access to `t` while it lives.
        let s = unsafe { f32_slice_mut(&t) };
        s[3] = 9.0;
        assert_eq!(t.double_value(&[1, 1]), 9.0);
        // A contiguous view with a storage offset starts at its own first element.
        let row1 = t.select(0, 1);
        // SAFETY: nothing writes to the storage while the slice lives.
        assert_eq!(unsafe { f32_slice(&row1) }, &[3.0, 9.0]);
    }

    #[test]
    fn bf16_rows_see_torch_bfloat16_memory_and_other_kinds_are_refused() {
        let t = Tensor::from_slice(&[1.0f32, -2.5, 0.1]).to_kind(Kind::BFloat16);
        // SAFETY: the rows are the only access to `t` while they live.
        unsafe {
            let rows = raw_rows_bf16(&t);
            let r = rows.row(0, 3);
            assert_eq!((r[0].to_f32(), r[1].to_f32()), (1.0, -2.5));
            assert_eq!(r[2], Bf16::from_f32(0.1), "torch rounds to nearest even, as Bf16::from_f32");
            r[1] = Bf16::from_f32(4.0);
        }
        assert_eq!(t.double_value(&[1]), 4.0);
        // SAFETY: not reached: a kind check fails first.
        let f32_tensor = Tensor::ones([2], (Kind::Float, Device::Cpu));
        let e = std::panic::catch_unwind(|| unsafe { raw_rows_bf16(&f32_tensor).len() });
        assert!(e.is_err(), "an f32 tensor is not bf16 memory");
        // SAFETY: as above.
        let transposed = Tensor::ones([2, 3], (Kind::BFloat16, Device::Cpu)).tr();
        let e = std::panic::catch_unwind(|| unsafe { raw_rows_bf16(&transposed).len() });
        assert!(e.is_err(), "a transposed view is not contiguous");
    }

    #[test]
    fn empty_tensors_give_empty_views() {
        for shape in [&[0i64][..], &[3, 0], &[0, 5]] {
            let t = Tensor::empty(shape, (Kind::Float, Device::Cpu));
            // SAFETY: nothing else touches `t` here.
            unsafe {
                assert!(f32_slice(&t).is_empty());
                assert!(f32_slice_mut(&t).is_empty());
                let rows = raw_rows(&t);
                assert!(rows.is_empty());
                assert!(rows.row(0, 0).is_empty());
            }
        }
        // An empty view of a non-empty tensor, too.
        let t = Tensor::ones([4], (Kind::Float, Device::Cpu)).narrow(0, 4, 0);
        // SAFETY: nothing writes to `t` here.
        assert!(unsafe { f32_slice(&t) }.is_empty());
    }

    #[test]
    fn rows_write_disjoint_parts() {
        let t = Tensor::zeros([2, 3], (Kind::Float, Device::Cpu));
        // SAFETY: `t` is touched only through these rows while they live.
        unsafe {
            let rows = raw_rows(&t);
            assert_eq!(rows.len(), 6);
            let (a, b) = (rows.row(0, 3), rows.row(3, 3));
            a.fill(1.0);
            b.fill(2.0);
        }
        assert_eq!(Vec::<f32>::try_from(t.view([-1])).unwrap(), [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
    }

    #[test]
    #[should_panic(expected = "out of bounds")]
    fn a_row_past_the_end_panics() {
        let t = Tensor::zeros([4], (Kind::Float, Device::Cpu));
        // SAFETY: panics before a row exists.
        let _ = unsafe { raw_rows(&t).row(3, 2) };
    }

    #[test]
    #[should_panic(expected = "overflows")]
    fn an_overflowing_row_panics() {
        let t = Tensor::zeros([4], (Kind::Float, Device::Cpu));
        // SAFETY: panics before a row exists.
        let _ = unsafe { raw_rows(&t).row(2, usize::MAX) };
    }

    #[test]
    #[should_panic(expected = "out of bounds")]
    fn a_row_of_an_empty_tensor_panics() {
        let t = Tensor::empty([0], (Kind::Float, Device::Cpu));
        // SAFETY: panics before a row exists.
        let _ = unsafe { raw_rows(&t).row(0, 1) };
    }

    #[test]
    #[should_panic(expected = "contiguous f32 CPU tensor")]
    fn a_non_contiguous_tensor_is_refused() {
        let t = Tensor::zeros([2, 3], (Kind::Float, Device::Cpu)).tr();
        // SAFETY: panics before a slice exists.
        let _ = unsafe { f32_slice(&t) };
    }

    #[test]
    #[should_panic(expected = "contiguous f32 CPU tensor")]
    fn another_kind_is_refused() {
        let t = Tensor::zeros([3], (Kind::Double, Device::Cpu));
        // SAFETY: panics before rows exist.
        let _ = unsafe { raw_rows(&t) };
    }
}
