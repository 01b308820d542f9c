//! Flushing subnormal floats to zero on the CPU (x86 FTZ + DAZ, Arm FPCR.FZ).
//!
//! Why: a trained skill VAE produces values below f32's smallest normal (≈ 1.2e-38, e.g. in
//! squared small gradients), and x86 cores handle those with microcode assists. With them
//! kept, a pretraining step from a trained checkpoint is measurably slower, with the same
//! logged losses; from fresh weights there is no difference (docs/benchmarks.md has the
//! numbers). `torch.set_flush_denormal(True)` is PyTorch's switch for the same mode.
//!
//! **Per thread.** The mode is a per-thread register ([`set_flush_to_zero`] changes the
//! calling thread only). On Linux a thread starts with its creator's mode (the kernel copies
//! the floating-point control state on `clone`), so set it before the first parallel torch
//! work: libtorch's CPU worker threads are created then and inherit it. Threads that already
//! exist keep their mode; other platforms may start threads in the default mode.
//!
//! **How it is switched, and what that does and does not guarantee.** The register is changed
//! by a tiny C function (`csrc/fp_mode.c`, built by `build.rs`: `_mm_getcsr`/`_mm_setcsr` on
//! x86_64, an FPCR read/write on aarch64, "unsupported" elsewhere), called through
//! `extern "C"`. Not in an `asm!` block: Rust's rules for inline assembly let a block change
//! the floating-point control state only if it restores it before the block ends (see the
//! documentation of `core::arch::x86_64::_mm_setcsr`), so a block that leaves the mode changed
//! breaks them, whereas an opaque foreign call is an ordinary call with unknown side effects.
//! That is the whole gain. Rust and LLVM still assume IEEE subnormals everywhere: compile-time
//! evaluation (constant folding) and optimisations that reason about float values use them,
//! and float operations may be moved across the call. So while the mode is on, a result that
//! involves a subnormal may or may not be flushed, and which one can change with inlining or
//! the optimisation level; running Rust code in a non-default mode is outside what the
//! language guarantees (those same docs call changing DAZ undefined behaviour). Hence: switch
//! once, at start-up, before the work; never let indices, bounds or other safety-relevant
//! decisions depend on float comparisons that a subnormal could decide while it is on (the
//! fused kernels here are straight-line arithmetic and do not); and keep it off where exact
//! float results matter below 1e-38, e.g. around MuJoCo stepping compared bit for bit with
//! recorded data (flushing applies to f64 as well).

mod ffi {
    // csrc/fp_mode.c: 1 = on, 0 = off, -1 = no such switch on this architecture here.
    unsafe extern "C" {
        /// The calling thread's mode.
        pub fn mosaud_nn_ftz_get() -> i32;
        /// Sets the calling thread's mode (`on` non-zero: flush); returns the mode before.
        pub fn mosaud_nn_ftz_set(on: i32) -> i32;
    }
}

fn decode(state: i32) -> Option<bool> {
    match state {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    }
}

/// Sets (or clears) flush-to-zero and denormals-are-zero for the calling thread and the
/// threads it creates afterwards (on Linux; see the module docs). Returns the previous
/// setting, or `None` where this CPU architecture has no such mode here (nothing is changed).
pub fn set_flush_to_zero(on: bool) -> Option<bool> {
    // SAFETY: a plain C function without arguments to check; it reads the thread's
    // floating-point control register and writes it back with only the flush bits changed.
    // What the changed mode means for the Rust code that runs afterwards is in the module
    // docs.
    decode(unsafe { ffi::mosaud_nn_ftz_set(i32::from(on)) })
}

/// Whether the calling thread flushes subnormals (`None`: not supported here).
pub fn flush_to_zero() -> Option<bool> {
    // SAFETY: a plain C function that only reads the thread's floating-point control register.
    decode(unsafe { ffi::mosaud_nn_ftz_get() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    /// 2⁻¹²⁶ · 2⁻¹⁰: a subnormal product of two normal floats.
    fn subnormal_product() -> f32 {
        black_box(f32::MIN_POSITIVE) * black_box(2f32.powi(-10))
    }

    #[test]
    fn flushing_zeroes_subnormal_results_and_threads_started_later_inherit_it() {
        // Each test runs on its own thread, so changing this thread's mode touches no other.
        let Some(before) = set_flush_to_zero(false) else {
            return;
        };
        assert_eq!(flush_to_zero(), Some(false));
        assert!(subnormal_product() > 0.0, "subnormals kept");
        assert_eq!(set_flush_to_zero(true), Some(false));
        assert_eq!(subnormal_product(), 0.0, "subnormal result flushed");
        // A thread created now starts flushing too (what libtorch's workers rely on).
        let child = std::thread::spawn(|| (flush_to_zero(), subnormal_product())).join().unwrap();
        assert_eq!(child, (Some(true), 0.0));
        set_flush_to_zero(false);
        let child = std::thread::spawn(flush_to_zero).join().unwrap();
        assert_eq!(child, Some(false));
        set_flush_to_zero(before);
    }

    #[test]
    fn the_shim_supports_x86_64_and_aarch64() {
        let supported = cfg!(any(target_arch = "x86_64", target_arch = "aarch64"));
        assert_eq!(flush_to_zero().is_some(), supported);
    }

    #[test]
    fn the_mode_is_per_thread_and_running_threads_keep_theirs() {
        let Some(before) = set_flush_to_zero(false) else {
            return;
        };
        let (to_child, child_rx) = std::sync::mpsc::channel::<()>();
        let (to_parent, parent_rx) = std::sync::mpsc::channel::<Option<bool>>();
        let child = std::thread::spawn(move || {
            to_parent.send(flush_to_zero()).unwrap();
            child_rx.recv().unwrap(); // the parent has switched its own mode meanwhile
            (flush_to_zero(), subnormal_product() > 0.0)
        });
        assert_eq!(parent_rx.recv().unwrap(), Some(false));
        set_flush_to_zero(true);
        to_child.send(()).unwrap();
        assert_eq!(child.join().unwrap(), (Some(false), true), "a running thread keeps its mode");
        assert_eq!(flush_to_zero(), Some(true));
        set_flush_to_zero(before);
    }
}
