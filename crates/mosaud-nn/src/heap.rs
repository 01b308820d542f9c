//! Keeping freed tensor memory in the process (glibc's malloc) instead of handing it back to
//! the OS after every op.
//!
//! Why: by default glibc serves blocks above its mmap threshold (128 KiB, raised dynamically
//! up to 32 MiB only as such blocks are freed) with a fresh `mmap` and unmaps them on free,
//! and trims the heap's top above 128 KiB. An eager tensor pipeline allocates an output per
//! op, so a chain of ops on a few-MiB activation (the ten-critic ensemble on 537 planner
//! candidates: `[10, 537, 256]`, 5.5 MB) faults in fresh zeroed pages at every op. That
//! cost is the kernel's, not the arithmetic's: in torch eager the critic call took 16.6 ms
//! with the default settings and 9.5 ms with `MALLOC_MMAP_THRESHOLD_` / `MALLOC_TRIM_THRESHOLD_`
//! raised (docs/benchmarks.md, "Planner"). [`retain_freed_memory`] sets the same two knobs
//! from inside the process (the environment variables are read before `main`).
//!
//! What it changes: blocks up to 32 MiB come from the heap and freed memory stays mapped, so
//! the resident size stays at its high-water mark instead of shrinking between ops. Results
//! are unchanged (only where memory comes from). Elsewhere than Linux with glibc it does
//! nothing.

/// The largest mmap threshold glibc accepts on 64-bit targets (`DEFAULT_MMAP_THRESHOLD_MAX`).
pub const MMAP_THRESHOLD: usize = 32 << 20;
/// Free memory at the top of the heap kept before trimming (a larger value is allowed; this
/// is ample for the activations of one update or plan call).
pub const TRIM_THRESHOLD: usize = 1 << 30;

/// Sets glibc's mmap threshold to [`MMAP_THRESHOLD`] and its trim threshold to
/// [`TRIM_THRESHOLD`], process-wide; call it once at start-up. Returns whether both were
/// accepted (false elsewhere than Linux/glibc, where nothing is changed).
pub fn retain_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: `mallopt` takes two integers and only changes the allocator's tuning
        // parameters under its own lock; it has no pointer arguments and no precondition.
        // Both values are within the ranges glibc documents (mallopt(3)), and a rejected
        // value is reported by the return value 0, leaving the setting as it was.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as i32) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD as i32) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}
