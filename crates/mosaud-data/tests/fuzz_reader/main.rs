//! Fuzzing the dataset reader (`read_dataset`) in the default `cargo test`.
//!
//! Four generators, each ≥ 1,000 cases by default (`MOSAUD_FUZZ_CASES` scales them,
//! `MOSAUD_FUZZ_SEED` changes the fixed seed):
//!
//! - **bytes** ([`bytes`]): valid files (ours gzip and raw, D4RL's flat layout, Minari flat,
//!   and the dict-observation file written by `minari` itself) cut at random offsets, with
//!   flipped bits, overwritten bytes and 8-byte words (0, 1, 2^31, 2^40, u64::MAX, …), deleted
//!   and inserted runs; half the edits aim at HDF5 metadata (superblock, object headers,
//!   B-trees, heaps);
//! - **flat** ([`flat`]): D4RL-layout files built field by field with wrong dtypes (ints, f64,
//!   strings, bool enums), wrong shapes and row counts, missing and extra fields, NaN/±Inf/f64
//!   overflow and far-out values, `episode_ends` with zero-length episodes, ends out of range,
//!   negative, float or empty, mismatched `episode_plans` / `episode_noise_seeds`;
//! - **minari** ([`minari`]): Minari files with flat or dict observations, zero-step episodes,
//!   T instead of T + 1 observations, wrong widths, missing fields and goals, unknown tasks,
//!   mixed kinds.
//! - **huge** ([`huge`]): a size field patched to declare terabytes (and hundreds of megabytes).
//!
//! Every case runs on its own thread under `catch_unwind` (`mosaud_fuzz::isolated`), with a
//! time limit and the allocator watching the memory it takes. It must end in `Ok` only when
//! the input is valid (the flat and minari generators know the answer and compare the rows),
//! or in an `Err` that names the file exactly once and what is wrong; a panic, a hang or more
//! than [`CASE_MEMORY`] of allocations fails the test with the case. Files that once found a
//! bug are kept in `tests/corpus/` and replayed by [`corpus`].

mod bytes;
mod corpus;
mod flat;
mod huge;
mod minari;

use mosaud_data::plausibility::QPOS_RANGES;
use mosaud_data::{ACTION_DIM, Dataset, FULL_OBS_DIM, FileMeta, ReadOptions, read_dataset};
use mosaud_fuzz::memory::CountingAlloc;
use mosaud_fuzz::{CASE_TIME, Rule, Tally, isolated, runner};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

// ---------------------------------------------------------------------------------------------
// The harness: allocation accounting, one case on a thread, the outcome checks.

/// Allocations one case may hold at its peak (the largest seed file is 140 kB).
const CASE_MEMORY: usize = 64 << 20;

/// A single allocation larger than 2 GiB is refused outright (the process then aborts with
/// "memory allocation failed", which fails the test run instead of exhausting the machine).
#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new(2 << 30);

/// What one read came to.
struct Outcome {
    result: Result<Dataset, String>,
    meta: FileMeta,
    peak: usize,
}

static CASE_ID: AtomicUsize = AtomicUsize::new(0);

/// Writes `bytes` to a fresh file and reads it on a thread, under `catch_unwind`, with the
/// time limit; checks memory and, for an error, that it names the file exactly once.
fn run_case(dir: &Path, bytes: &[u8], what: &str) -> Result<Outcome, TestCaseError> {
    let path = dir.join(format!("case-{}.hdf5", CASE_ID.fetch_add(1, Ordering::Relaxed)));
    std::fs::write(&path, bytes).unwrap();
    let outcome = read_guarded(&path, what);
    let _ = std::fs::remove_file(&path);
    let outcome = outcome?;
    if outcome.peak > CASE_MEMORY {
        save_case(bytes, what);
        return Err(TestCaseError::fail(format!("{what}: the read allocated {} MiB at its peak", outcome.peak >> 20)));
    }
    if let Err(e) = &outcome.result {
        let name = path.display().to_string();
        if e.matches(&name).count() != 1 {
            save_case(bytes, what);
            return Err(TestCaseError::fail(format!("{what}: the error must name {name} once: {e}")));
        }
    }
    Ok(outcome)
}

fn read_guarded(path: &Path, what: &str) -> Result<Outcome, TestCaseError> {
    let p = path.to_path_buf();
    let base = ALLOC.reset_peak();
    let r = isolated(CASE_TIME, move || read_dataset(&p));
    let peak = ALLOC.peak().saturating_sub(base);
    match r {
        Err(failure) => {
            save_case(&std::fs::read(path).unwrap_or_default(), what);
            Err(failure.fail(what, "the reader"))
        }
        Ok(Ok(f)) => Ok(Outcome { result: Ok(f.dataset), meta: f.meta, peak }),
        Ok(Err(e)) => Ok(Outcome { result: Err(e.to_string()), meta: FileMeta::default(), peak }),
    }
}

/// With `MOSAUD_FUZZ_SAVE=<dir>`, a failing case's file is written there (for `tests/corpus/`).
fn save_case(bytes: &[u8], what: &str) {
    if let Some(dir) = std::env::var_os("MOSAUD_FUZZ_SAVE") {
        let dir = PathBuf::from(dir);
        let _ = std::fs::create_dir_all(&dir);
        let n = CASE_ID.fetch_add(1, Ordering::Relaxed);
        let _ = std::fs::write(dir.join(format!("failing-{n}.hdf5")), bytes);
        let _ = std::fs::write(dir.join(format!("failing-{n}.txt")), what);
    }
}

/// The kind of answer, from the error's wording (`DataFileError`'s variants); an error that
/// none of them names is "inconsistent fields (Layout)".
const RULES: &[Rule] = &[
    ("cannot be opened as HDF5", "not HDF5 / truncated (Open)"),
    ("declares", "declared size not stored (Storage)"),
    ("past the end", "declared size not stored (Storage)"),
    ("would decode", "declared size not stored (Storage)"),
    ("cannot be read", "field unreadable (Read)"),
    ("is missing", "field missing (Missing)"),
    ("has shape", "wrong shape (Shape)"),
    ("implausible", "implausible values (Implausible)"),
    ("non-finite", "NaN/inf (Invalid)"),
    ("episode boundaries", "bad episode ends / lengths (Invalid)"),
    ("values, expected", "bad episode ends / lengths (Invalid)"),
    ("stored as", "wrong dtype (Layout)"),
    ("enum of", "wrong dtype (Layout)"),
];

/// What each kind of case came to: `(generator, kind, outcome) → count`, printed at the end
/// of each generator (the table of `docs/reliability.md`).
static TALLY: Tally = Tally::with_fallback(RULES, "inconsistent fields (Layout)");

fn tally(generator: &str, kind: String, result: &Result<Dataset, String>) {
    TALLY.record(generator, kind, result.as_ref().err().map(String::as_str));
}

/// An `Ok` must be a valid dataset; the reader checked plausibility already.
fn check_ok(d: &Dataset, what: &str) -> Result<(), TestCaseError> {
    d.validate().map_err(|e| TestCaseError::fail(format!("{what}: Ok with an invalid dataset: {e}")))?;
    let report = mosaud_data::plausibility::check(d);
    let allowed = ReadOptions::default().allowed_rows(d.len());
    prop_assert!(report.implausible_rows.len() <= allowed, "{what}: Ok with {}", report.summary());
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The generators that know the answer (flat and Minari files).

/// The expected outcome: the dataset, or the needles of which one must be in the error.
type Expected = Result<(Dataset, FileMeta), Vec<String>>;

/// Runs `cases` cases of `strategy` (seeded with `salt`), each a file that knows what reading
/// it must give (`build`), read and compared with that; counts them under `generator` by
/// their `kind` and prints the counts and a summary line starting with `label`.
fn run_known<S: Strategy<Value: std::fmt::Debug>>(
    generator: &str,
    label: &str,
    cases: u32,
    salt: u64,
    strategy: S,
    build: fn(&S::Value) -> (Vec<u8>, Expected),
    kind: fn(&S::Value) -> String,
) {
    let _serial = mosaud_fuzz::serial();
    let dir = tempfile::tempdir().unwrap();
    let (ok, err) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let started = Instant::now();
    runner(cases, salt)
        .run(&strategy, |spec| {
            let (bytes, want) = build(&spec);
            let what = format!("{spec:?}");
            let got = run_case(dir.path(), &bytes, &what)?;
            if got.result.is_ok() {
                ok.set(ok.get() + 1)
            } else {
                err.set(err.get() + 1)
            }
            tally(generator, kind(&spec), &got.result);
            compare(&got, &want, &what)
        })
        .unwrap();
    TALLY.print(generator);
    let secs = started.elapsed().as_secs_f64();
    println!("{label}: {cases} cases ({} Ok, {} Err) in {secs:.1} s", ok.get(), err.get());
}

fn compare(got: &Outcome, want: &Expected, what: &str) -> Result<(), TestCaseError> {
    match (&got.result, want) {
        (Ok(d), Ok((w, meta))) => {
            prop_assert_eq!(&d.observations, &w.observations, "{}", what);
            prop_assert_eq!(&d.actions, &w.actions, "{}", what);
            prop_assert_eq!(&d.rewards, &w.rewards, "{}", what);
            prop_assert_eq!(&d.terminals, &w.terminals, "{}", what);
            prop_assert_eq!(&d.timeouts, &w.timeouts, "{}", what);
            prop_assert_eq!(&d.episode_ends, &w.episode_ends, "{}", what);
            prop_assert_eq!(&got.meta.episode_plans, &meta.episode_plans, "{}", what);
            prop_assert_eq!(&got.meta.episode_noise_seeds, &meta.episode_noise_seeds, "{}", what);
            check_ok(d, what)
        }
        (Err(e), Err(needles)) => {
            prop_assert!(
                needles.iter().any(|n| e.contains(n.as_str())),
                "{what}: the error names none of {needles:?}: {e}"
            );
            Ok(())
        }
        (Ok(_), Err(needles)) => Err(TestCaseError::fail(format!("{what}: Ok, but the file is invalid ({needles:?})"))),
        (Err(e), Ok(_)) => Err(TestCaseError::fail(format!("{what}: the valid file was refused: {e}"))),
    }
}

// ---------------------------------------------------------------------------------------------
// Plausible rows, and the files of `tests/data`.

/// A plausible qpos row: each joint inside its range, varying a little with the row.
fn qpos(row: usize) -> [f32; 30] {
    let mut q = [0.0f32; 30];
    for (d, &(lo, hi)) in QPOS_RANGES.iter().enumerate() {
        let mid = (lo + hi) / 2.0;
        q[d] = mid + 0.2 * (hi - lo).min(1.0) * ((row * 7 + d) as f32 * 0.37).sin() * 0.1;
    }
    q
}

fn obs_rows(rows: usize, goal: &[(usize, f32)]) -> Vec<f32> {
    let mut v = Vec::with_capacity(rows * FULL_OBS_DIM);
    for r in 0..rows {
        v.extend_from_slice(&qpos(r));
        let mut g = [0.0f32; 30];
        for &(i, x) in goal {
            g[i] = x;
        }
        v.extend_from_slice(&g);
    }
    v
}

fn act_rows(rows: usize) -> Vec<f32> {
    (0..rows * ACTION_DIM).map(|i| (i as f32 * 0.61).sin() * 0.9).collect()
}

const COMPLETE_GOAL: [(usize, f32); 11] = [
    (17, -0.69),
    (18, -0.05),
    (19, 0.37),
    (22, -0.75),
    (23, -0.23),
    (24, 0.75),
    (25, 1.62),
    (26, 0.99),
    (27, 0.0),
    (28, 0.0),
    (29, -0.06),
];

fn data_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}
