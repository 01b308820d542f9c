//! Running a loop on libtorch's own OpenMP threads.
//!
//! Why not rayon or scoped threads: between BLAS calls libtorch's OpenMP worker keeps
//! spinning on the other core, so a second pool competes with it for that core (the fused GRU's
//! cell rows on two std threads made a VAE step measurably slower; docs/log/). Handing the
//! rows to the same OpenMP runtime puts them on the spinning worker itself.
//!
//! The runtime is found at run time (`GOMP_parallel` and `omp_get_thread_num` of the libgomp
//! that libtorch loaded); where there is none, or torch runs one thread, the loop runs inline
//! on the calling thread. Either way every index is processed exactly once, so code whose
//! items are independent gives the same bits on any thread count.

use std::ffi::c_void;
use std::ops::Range;
use std::sync::OnceLock;

type GompParallel = unsafe extern "C" fn(extern "C" fn(*mut c_void), *mut c_void, u32, u32);
type OmpThreadNum = unsafe extern "C" fn() -> i32;

struct Runtime {
    parallel: GompParallel,
    thread_num: OmpThreadNum,
    num_threads: OmpThreadNum,
}

fn runtime() -> Option<&'static Runtime> {
    static RT: OnceLock<Option<Runtime>> = OnceLock::new();
    RT.get_or_init(|| {
        // SAFETY: dlsym on the already-loaded objects; the symbols, when present, are libgomp's
        // documented entry points with these C signatures.
        unsafe {
            let p = libc::dlsym(libc::RTLD_DEFAULT, c"GOMP_parallel".as_ptr());
            let t = libc::dlsym(libc::RTLD_DEFAULT, c"omp_get_thread_num".as_ptr());
            let k = libc::dlsym(libc::RTLD_DEFAULT, c"omp_get_num_threads".as_ptr());
            (!p.is_null() && !t.is_null() && !k.is_null()).then(|| Runtime {
                parallel: std::mem::transmute::<*mut c_void, GompParallel>(p),
                thread_num: std::mem::transmute::<*mut c_void, OmpThreadNum>(t),
                num_threads: std::mem::transmute::<*mut c_void, OmpThreadNum>(k),
            })
        }
    })
    .as_ref()
}

/// Whether [`parallel_chunks`] can use libtorch's OpenMP threads in this process.
pub fn available() -> bool {
    runtime().is_some()
}

struct Job<'a> {
    f: &'a (dyn Fn(Range<usize>) + Sync),
    n: usize,
    parts: usize,
    rt: &'a Runtime,
}

extern "C" fn trampoline(data: *mut c_void) {
    // SAFETY: `data` is the `Job` that `parallel_chunks` keeps alive until GOMP_parallel
    // returns (it joins every thread of the team first).
    let job = unsafe { &*(data as *const Job<'_>) };
    // SAFETY: called inside the parallel region started by GOMP_parallel.
    let (id, team) = unsafe { ((job.rt.thread_num)() as usize, ((job.rt.num_threads)() as usize).max(1)) };
    // Part p goes to thread p mod team: every part runs once even if the runtime gave a
    // smaller team than asked for (OMP_THREAD_LIMIT, OMP_DYNAMIC).
    let (n, k) = (job.n, job.parts);
    for p in (id..k).step_by(team) {
        let range = (p * n / k)..((p + 1) * n / k);
        if !range.is_empty() {
            (job.f)(range);
        }
    }
}

/// Calls `f` on contiguous parts of `0..n` that together cover it exactly once, one part per
/// thread of torch's intra-op team (`tch::get_num_threads()`), or `f(0..n)` inline when that
/// is one thread, `n < 2`, or no OpenMP runtime is loaded. `f` must not panic (a panic cannot
/// cross the OpenMP runtime; it aborts the process).
pub fn parallel_chunks(n: usize, f: &(dyn Fn(Range<usize>) + Sync)) {
    let threads = usize::try_from(tch::get_num_threads()).unwrap_or(1).clamp(1, n.max(1));
    match runtime() {
        Some(rt) if threads > 1 => {
            let job = Job { f, n, parts: threads, rt };
            // SAFETY: `trampoline` only reads `job`, which outlives the call (GOMP_parallel
            // returns after the whole team has finished).
            unsafe { (rt.parallel)(trampoline, &job as *const Job<'_> as *mut c_void, threads as u32, 0) };
        }
        _ => f(0..n),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU32, Ordering};

    #[test]
    fn every_index_runs_exactly_once_on_any_thread_count() {
        // Make sure libtorch (and with it libgomp) is loaded and has a team of two.
        tch::set_num_threads(2);
        let _ = tch::Tensor::ones([64, 64], (tch::Kind::Float, tch::Device::Cpu))
            .matmul(&tch::Tensor::ones([64, 64], (tch::Kind::Float, tch::Device::Cpu)));
        assert!(available(), "libtorch's OpenMP runtime was not found in this process");
        for n in [0usize, 1, 2, 3, 257] {
            let hits: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(0)).collect();
            let threads_seen = AtomicU32::new(0);
            parallel_chunks(n, &|r: Range<usize>| {
                threads_seen.fetch_add(1, Ordering::Relaxed);
                for i in r {
                    hits[i].fetch_add(1, Ordering::Relaxed);
                }
            });
            assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1), "n = {n}");
            if n >= 2 {
                assert_eq!(threads_seen.load(Ordering::Relaxed), 2, "n = {n}: both threads of the team take a part");
            }
        }
    }
}
