//! A case's memory: the Rust allocations it holds at its peak ([`CountingAlloc`]), or the
//! process's peak resident memory ([`reset_peak_rss`], [`peak_rss`]) where the reader allocates
//! outside Rust's allocator (libtorch).
//!
//! A `#[global_allocator]` can be declared once per binary, so the crate holds the type and
//! each test binary that wants it declares the static:
//!
//! ```
//! use mosaud_fuzz::memory::CountingAlloc;
//!
//! #[global_allocator]
//! static ALLOC: CountingAlloc = CountingAlloc::new(2 << 30);
//!
//! fn main() {
//!     let base = ALLOC.reset_peak();
//!     let buffer = vec![0u8; 1 << 20]; // the case
//!     drop(buffer);
//!     assert!(ALLOC.peak().saturating_sub(base) >= 1 << 20);
//! }
//! ```
//!
//! The counts are the whole process's: a test that measures cases runs them one at a time
//! ([`crate::serial`]).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting the bytes allocated now and their peak, and refusing (a null
/// pointer, so the process aborts with "memory allocation failed") any single allocation over
/// a hard cap: a runaway allocation fails the test run instead of exhausting the machine.
pub struct CountingAlloc {
    hard_cap: usize,
    current: AtomicUsize,
    peak: AtomicUsize,
}

impl CountingAlloc {
    /// Refuses single allocations of more than `hard_cap` bytes.
    pub const fn new(hard_cap: usize) -> Self {
        Self { hard_cap, current: AtomicUsize::new(0), peak: AtomicUsize::new(0) }
    }

    /// The bytes allocated now.
    pub fn current(&self) -> usize {
        self.current.load(Ordering::Relaxed)
    }

    /// Sets the peak to the bytes allocated now, and returns them: the base that a case's peak
    /// ([`CountingAlloc::peak`] afterwards) is measured from.
    pub fn reset_peak(&self) -> usize {
        let base = self.current();
        self.peak.store(base, Ordering::Relaxed);
        base
    }

    /// The most bytes allocated at once since the last [`CountingAlloc::reset_peak`].
    pub fn peak(&self) -> usize {
        self.peak.load(Ordering::Relaxed)
    }

    fn grew(&self, by: usize) {
        let now = self.current.fetch_add(by, Ordering::Relaxed) + by;
        self.peak.fetch_max(now, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded to `System` with the caller's arguments; the counting only
// reads the layouts and sizes, and a refused allocation is a null pointer, as the trait allows.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > self.hard_cap {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            self.grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        self.current.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > self.hard_cap {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                self.grew(new_size - layout.size());
            } else {
                self.current.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

fn status_kb(key: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Resets the process's peak resident memory (`VmHWM`) to its current resident memory (Linux
/// `/proc/self/clear_refs` 5) and returns that, in bytes (0 where `/proc` has no answer).
pub fn reset_peak_rss() -> u64 {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    status_kb("VmRSS:") << 10
}

/// The process's peak resident memory (`VmHWM`) in bytes, since its start or the last
/// [`reset_peak_rss`].
pub fn peak_rss() -> u64 {
    status_kb("VmHWM:") << 10
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_allocator_counts_the_peak_and_refuses_past_its_cap() {
        let a = CountingAlloc::new(1 << 20);
        let small = Layout::from_size_align(1000, 8).unwrap();
        unsafe {
            let p = a.alloc(small);
            assert!(!p.is_null());
            assert_eq!(a.current(), 1000);
            let q = a.realloc(p, small, 5000);
            assert!(!q.is_null());
            assert_eq!((a.current(), a.peak()), (5000, 5000));
            let q = a.realloc(q, Layout::from_size_align(5000, 8).unwrap(), 200);
            assert_eq!((a.current(), a.peak()), (200, 5000));
            assert_eq!(a.reset_peak(), 200);
            assert_eq!(a.peak(), 200);
            assert!(a.alloc(Layout::from_size_align(2 << 20, 8).unwrap()).is_null(), "past the cap");
            assert!(a.realloc(q, Layout::from_size_align(200, 8).unwrap(), 2 << 20).is_null());
            a.dealloc(q, Layout::from_size_align(200, 8).unwrap());
            assert_eq!((a.current(), a.peak()), (0, 200));
        }
    }

    #[test]
    fn the_resident_peak_covers_what_was_touched() {
        let base = reset_peak_rss();
        let v = vec![1u8; 64 << 20];
        assert!(peak_rss() >= base + (32 << 20), "peak {} base {base}", peak_rss());
        drop(v);
    }
}
