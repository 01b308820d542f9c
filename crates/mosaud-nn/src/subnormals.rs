//! Flushing subnormal floats to zero on the CPU (x86 FTZ + DAZ, Arm FPCR.FZ).
//!
//! Why: a trained skill VAE produces values below f32's smallest normal (≈ 1.2e-38, e.g. in
//! squared small gradients), and x86 cores handle those with microcode assists that cost
//! ~100 cycles each. Measured on the cpu preset (docs/benchmarks.md): from the 30,000-step
//! checkpoint, 53.6 ms per pretraining step with subnormals kept and 49.4 ms flushed (62.4 vs
//! 53.7 ms before the OpenMP changes), with the same logged losses; from fresh weights the two
//! are equal. `torch.set_flush_denormal(True)`
//! is PyTorch's switch for the same mode.
//!
//! The mode is a per-thread register. On Linux a thread starts with its creator's mode (the
//! kernel copies the floating-point control state on `clone`), so set it before the first
//! parallel torch work: libtorch's CPU worker threads are created then and inherit it.
//! Workers that already exist keep their mode.
//!
//! Keep it off where exact float results matter beyond 1e-38, e.g. around MuJoCo stepping
//! compared bit for bit with recorded data (flushing applies to f64 as well).

/// Sets (or clears) flush-to-zero and denormals-are-zero for the calling thread and the
/// threads it creates afterwards. Returns the previous setting, or `None` where this CPU
/// architecture has no such mode here (nothing is changed).
pub fn set_flush_to_zero(on: bool) -> Option<bool> {
    imp::set(on)
}

/// Whether the calling thread flushes subnormals (`None`: not supported here).
pub fn flush_to_zero() -> Option<bool> {
    imp::get()
}

#[cfg(target_arch = "x86_64")]
mod imp {
    // MXCSR bit 15 = FTZ (results), bit 6 = DAZ (inputs).
    const BITS: u32 = 0x8040;

    fn read() -> u32 {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr stores the 32-bit MXCSR register to the given address (SSE, always
        // present on x86_64).
        unsafe { std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack)) };
        csr
    }

    pub fn get() -> Option<bool> {
        Some(read() & BITS == BITS)
    }

    pub fn set(on: bool) -> Option<bool> {
        let old = read();
        let new = if on { old | BITS } else { old & !BITS };
        // SAFETY: ldmxcsr loads a valid MXCSR value: the current one with only FTZ/DAZ changed.
        unsafe { std::arch::asm!("ldmxcsr [{}]", in(reg) &new, options(nostack, readonly)) };
        Some(old & BITS == BITS)
    }
}

#[cfg(target_arch = "aarch64")]
mod imp {
    // FPCR bit 24 = FZ (flush inputs and results, single and double precision).
    const FZ: u64 = 1 << 24;

    fn read() -> u64 {
        let fpcr: u64;
        // SAFETY: reading FPCR has no side effects.
        unsafe { std::arch::asm!("mrs {}, fpcr", out(reg) fpcr, options(nomem, nostack)) };
        fpcr
    }

    pub fn get() -> Option<bool> {
        Some(read() & FZ != 0)
    }

    pub fn set(on: bool) -> Option<bool> {
        let old = read();
        let new = if on { old | FZ } else { old & !FZ };
        // SAFETY: writes FPCR with only the FZ bit changed.
        unsafe { std::arch::asm!("msr fpcr, {}", in(reg) new, options(nomem, nostack)) };
        Some(old & FZ != 0)
    }
}

#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
mod imp {
    pub fn get() -> Option<bool> {
        None
    }
    pub fn set(_on: bool) -> Option<bool> {
        None
    }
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
        let child = std::thread::spawn(|| (flush_to_zero(), subnormal_product()))
            .join()
            .unwrap();
        assert_eq!(child, (Some(true), 0.0));
        set_flush_to_zero(false);
        let child = std::thread::spawn(flush_to_zero).join().unwrap();
        assert_eq!(child, Some(false));
        set_flush_to_zero(before);
    }
}
