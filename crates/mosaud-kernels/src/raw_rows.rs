//! Disjoint mutable rows of one buffer (of `f32` by default, or `bf16` bits), handed out to
//! several threads at once.
//!
//! Why: the fused loops (the CPU Adam update, the GRU cells) write rows of several buffers from
//! the threads of one parallel region, each thread its own rows. Plain `&mut [f32]` borrows
//! cannot express "these threads take disjoint parts, chosen at run time, of one buffer"
//! through a shared `Fn` closure, so [`RawRows`] keeps a pointer and a length and hands out
//! bounds-checked rows whose disjointness is the caller's promise ([`RawRows::row`]).
//!
//! A `RawRows<'a>` borrows its buffer for `'a` (the slice, or the tensor in
//! `mosaud_nn::tensor_memory::raw_rows`): it cannot outlive the memory, and neither can a row.

use std::marker::PhantomData;
use std::ptr::NonNull;

/// Mutable rows of a buffer of `T` (plain data: `f32`, [`crate::bf16::Bf16`]), valid for
/// `'a`. `Copy`, `Send` and `Sync`: copies and threads all see the same memory, and
/// [`RawRows::row`]'s contract keeps the rows they take disjoint.
#[derive(Debug)]
pub struct RawRows<'a, T = f32> {
    base: NonNull<T>,
    len: usize,
    _memory: PhantomData<&'a mut [T]>,
}

impl<T> Clone for RawRows<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for RawRows<'_, T> {}

// SAFETY: a RawRows is a pointer and a length into memory it borrows mutably for 'a (like a
// `&'a mut [T]`, which is Send and Sync for Send + Sync T). Every access goes through the
// unsafe `row`, whose contract forbids overlapping live rows, so sharing it between threads
// adds no data race that `row`'s caller has not excluded.
unsafe impl<T: Send + Sync> Send for RawRows<'_, T> {}
// SAFETY: as for Send.
unsafe impl<T: Send + Sync> Sync for RawRows<'_, T> {}

impl<'a, T> RawRows<'a, T> {
    /// Rows of `s`, which stays mutably borrowed (untouchable except through the rows) for `'a`.
    pub fn from_mut_slice(s: &'a mut [T]) -> Self {
        let len = s.len();
        Self { base: NonNull::from(s).cast(), len, _memory: PhantomData }
    }

    /// Rows of the `len` elements at `ptr`.
    ///
    /// # Safety
    /// - When `len > 0`: `ptr` is non-null, aligned for `T`, and points to `len` initialised
    ///   elements of one allocation that stays allocated (neither freed nor moved) for `'a`.
    ///   When `len == 0`, `ptr` is ignored (it may be null).
    /// - `len * size_of::<T>() <= isize::MAX`.
    /// - For `'a`, that memory is read or written only through rows of this value, except
    ///   where no row overlapping the access is live.
    pub unsafe fn from_raw_parts(ptr: *mut T, len: usize) -> Self {
        if len == 0 {
            return Self { base: NonNull::dangling(), len: 0, _memory: PhantomData };
        }
        let base = NonNull::new(ptr).expect("RawRows::from_raw_parts: null pointer with a non-zero length");
        assert!(base.as_ptr().is_aligned(), "RawRows::from_raw_parts: pointer not aligned");
        assert!(len <= isize::MAX as usize / size_of::<T>().max(1), "RawRows::from_raw_parts: length {len} too large");
        Self { base, len, _memory: PhantomData }
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Entries `[off, off + len)`. Panics when that range is out of bounds (including when
    /// `off + len` overflows); `len == 0` gives an empty slice for any `off <= self.len()`.
    ///
    /// # Safety
    /// While the returned slice lives, no other live reference (another row, a slice of the
    /// same memory) may overlap `[off, off + len)`, on this thread or any other.
    #[allow(clippy::mut_from_ref)] // the point of the type; exclusivity is the contract above
    pub unsafe fn row(&self, off: usize, len: usize) -> &'a mut [T] {
        let end =
            off.checked_add(len).unwrap_or_else(|| panic!("RawRows::row: offset {off} + length {len} overflows usize"));
        assert!(end <= self.len, "RawRows::row: rows {off}..{end} out of bounds for length {}", self.len);
        // SAFETY: `off..end` lies inside the `self.len` elements at `base` (checked above), which
        // are valid for 'a (`from_mut_slice`'s borrow or `from_raw_parts`' contract); for an
        // empty row at a dangling `base`, `add(0)` and a zero length are allowed. No other live
        // reference overlaps the range (this function's contract).
        unsafe { std::slice::from_raw_parts_mut(self.base.as_ptr().add(off), len) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_and_write_the_buffer() {
        let mut buf: Vec<f32> = (0..10).map(|i| i as f32).collect();
        let rows = RawRows::from_mut_slice(&mut buf);
        assert_eq!((rows.len(), rows.is_empty()), (10, false));
        // SAFETY: the two rows are disjoint.
        let (a, b) = unsafe { (rows.row(0, 3), rows.row(3, 7)) };
        a[0] = -1.0;
        b[6] += 100.0;
        assert_eq!(a, &[-1.0, 1.0, 2.0]);
        // SAFETY: no other row is live.
        assert_eq!(unsafe { rows.row(10, 0) }, &[] as &[f32]);
        assert_eq!(buf[0], -1.0);
        assert_eq!(buf[9], 109.0);
    }

    #[test]
    fn threads_write_disjoint_rows() {
        let (n_rows, width) = (4, 5);
        let mut buf = vec![0.0f32; n_rows * width];
        let rows = RawRows::from_mut_slice(&mut buf);
        std::thread::scope(|s| {
            for r in 0..n_rows {
                s.spawn(move || {
                    // SAFETY: row `r` is taken by this thread alone.
                    let row = unsafe { rows.row(r * width, width) };
                    for (j, x) in row.iter_mut().enumerate() {
                        *x = (r * 10 + j) as f32;
                    }
                });
            }
        });
        for r in 0..n_rows {
            for j in 0..width {
                assert_eq!(buf[r * width + j], (r * 10 + j) as f32);
            }
        }
    }

    #[test]
    fn empty_buffers_give_empty_rows() {
        let mut empty: [f32; 0] = [];
        let rows = RawRows::from_mut_slice(&mut empty);
        assert!(rows.is_empty());
        // SAFETY: empty rows overlap nothing.
        assert!(unsafe { rows.row(0, 0) }.is_empty());
        // SAFETY: a null pointer is allowed with a zero length.
        let rows = unsafe { RawRows::from_raw_parts(std::ptr::null_mut::<f32>(), 0) };
        assert_eq!(rows.len(), 0);
        // SAFETY: as above.
        assert!(unsafe { rows.row(0, 0) }.is_empty());
    }

    #[test]
    fn raw_parts_view_a_buffer() {
        let mut buf = vec![1.0f32; 6];
        // SAFETY: `buf` outlives `rows` and is touched only through them meanwhile.
        let rows = unsafe { RawRows::from_raw_parts(buf.as_mut_ptr(), buf.len()) };
        // SAFETY: the only live row.
        unsafe { rows.row(2, 2) }.fill(3.0);
        assert_eq!(buf, [1.0, 1.0, 3.0, 3.0, 1.0, 1.0]);
    }

    #[test]
    #[should_panic(expected = "out of bounds")]
    fn a_row_past_the_end_panics() {
        let mut buf = [0.0f32; 4];
        let rows = RawRows::from_mut_slice(&mut buf);
        // SAFETY: panics before any slice exists.
        let _ = unsafe { rows.row(2, 3) };
    }

    #[test]
    #[should_panic(expected = "out of bounds")]
    fn an_empty_row_past_the_end_panics() {
        let mut buf = [0.0f32; 4];
        let rows = RawRows::from_mut_slice(&mut buf);
        // SAFETY: panics before any slice exists.
        let _ = unsafe { rows.row(5, 0) };
    }

    #[test]
    #[should_panic(expected = "overflows")]
    fn an_overflowing_row_panics() {
        let mut buf = [0.0f32; 4];
        let rows = RawRows::from_mut_slice(&mut buf);
        // SAFETY: panics before any slice exists.
        let _ = unsafe { rows.row(usize::MAX, 2) };
    }

    #[test]
    #[should_panic(expected = "null pointer")]
    fn a_null_pointer_with_a_length_panics() {
        // SAFETY: panics before anything is read.
        let _ = unsafe { RawRows::from_raw_parts(std::ptr::null_mut::<f32>(), 3) };
    }
}
