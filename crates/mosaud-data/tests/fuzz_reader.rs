//! Fuzzing the dataset reader (`read_dataset`) in the default `cargo test`.
//!
//! Four generators, each ≥ 1,000 cases by default (`MOSAUD_FUZZ_CASES` scales them,
//! `MOSAUD_FUZZ_SEED` changes the fixed seed):
//!
//! - **bytes**: valid files (ours gzip and raw, D4RL's flat layout, Minari flat, and the
//!   dict-observation file written by `minari` itself) cut at random offsets, with flipped
//!   bits, overwritten bytes and 8-byte words (0, 1, 2^31, 2^40, u64::MAX, …), deleted and
//!   inserted runs; half the edits aim at HDF5 metadata (superblock, object headers, B-trees,
//!   heaps);
//! - **flat**: D4RL-layout files built field by field with wrong dtypes (ints, f64, strings,
//!   bool enums), wrong shapes and row counts, missing and extra fields, NaN/±Inf/f64 overflow
//!   and far-out values, `episode_ends` with zero-length episodes, ends out of range, negative,
//!   float or empty, mismatched `episode_plans` / `episode_noise_seeds`;
//! - **minari**: Minari files with flat or dict observations, zero-step episodes, T instead of
//!   T + 1 observations, wrong widths, missing fields and goals, unknown tasks, mixed kinds.
//! - **huge**: a size field patched to declare terabytes (and hundreds of megabytes).
//!
//! Every case runs on its own thread under `catch_unwind`, with a time limit and the
//! allocator watching the memory it takes. It must end in `Ok` only when the input is valid
//! (the flat and minari generators know the answer and compare the rows), or in an `Err`
//! that names the file exactly once and what is wrong; a panic, a hang or more than
//! [`CASE_MEMORY`] of allocations fails the test with the case. Files that once found a bug
//! are kept in `tests/corpus/` and replayed by `corpus_cases_are_refused_with_their_error`.

use mosaud_data::plausibility::QPOS_RANGES;
use mosaud_data::{ACTION_DIM, Dataset, FULL_OBS_DIM, FileMeta, ReadOptions, WriteOptions, read_dataset, write_d4rl};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, mpsc};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// The harness: allocation accounting, one case on a thread, the outcome checks.

/// Allocations one case may hold at its peak (the largest seed file is 140 kB).
const CASE_MEMORY: usize = 64 << 20;
/// A single allocation larger than this is refused outright (the process then aborts with
/// "memory allocation failed", which fails the test run instead of exhausting the machine).
const HARD_CAP: usize = 2 << 30;
/// Time one case may take.
const CASE_TIME: Duration = Duration::from_secs(30);

struct Counting;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > HARD_CAP {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > HARD_CAP {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = CURRENT.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                CURRENT.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The generators run one at a time, so that the peak of the allocator is the case's.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn cases(default: u32) -> u32 {
    let scale: f64 = std::env::var("MOSAUD_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
    ((default as f64 * scale).round() as u32).max(1)
}

fn runner(cases: u32, salt: u64) -> TestRunner {
    let seed: u64 = std::env::var("MOSAUD_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(0x6d6f_7361_7564);
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed ^ salt),
        // Shrinking a case re-runs it many times; a few hundred are enough to make it small.
        max_shrink_iters: 300,
        ..Config::default()
    })
}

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
    let (tx, rx) = mpsc::channel();
    let p = path.to_path_buf();
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(|| read_dataset(&p));
        let _ = tx.send(r);
    });
    let started = Instant::now();
    let r = match rx.recv_timeout(CASE_TIME) {
        Ok(r) => r,
        Err(_) => {
            save_case(&std::fs::read(path).unwrap_or_default(), what);
            return Err(TestCaseError::fail(format!("{what}: no answer after {CASE_TIME:?} (hang)")));
        }
    };
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    match r {
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            save_case(&std::fs::read(path).unwrap_or_default(), what);
            Err(TestCaseError::fail(format!("{what}: the reader panicked after {:?}: {msg}", started.elapsed())))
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

/// What each kind of case came to: `(generator, kind, outcome) → count`, printed at the end
/// of each generator (the table of `docs/reliability.md`).
type Tally = std::collections::BTreeMap<(String, String, &'static str), usize>;
static TALLY: Mutex<Tally> = Mutex::new(std::collections::BTreeMap::new());

/// The kind of answer, from the error's wording (`DataFileError`'s variants).
fn outcome_class(result: &Result<Dataset, String>) -> &'static str {
    let Err(e) = result else { return "Ok" };
    if e.contains("cannot be opened as HDF5") {
        "not HDF5 / truncated (Open)"
    } else if e.contains("declares") || e.contains("past the end") || e.contains("would decode") {
        "declared size not stored (Storage)"
    } else if e.contains("cannot be read") {
        "field unreadable (Read)"
    } else if e.contains("is missing") {
        "field missing (Missing)"
    } else if e.contains("has shape") {
        "wrong shape (Shape)"
    } else if e.contains("implausible") {
        "implausible values (Implausible)"
    } else if e.contains("non-finite") {
        "NaN/inf (Invalid)"
    } else if e.contains("episode boundaries") || e.contains("values, expected") {
        "bad episode ends / lengths (Invalid)"
    } else if e.contains("stored as") || e.contains("enum of") {
        "wrong dtype (Layout)"
    } else {
        "inconsistent fields (Layout)"
    }
}

fn tally(generator: &str, kind: String, result: &Result<Dataset, String>) {
    *TALLY.lock().unwrap().entry((generator.to_string(), kind, outcome_class(result))).or_insert(0) += 1;
}

fn print_tally(generator: &str) {
    for ((g, kind, outcome), n) in TALLY.lock().unwrap().iter().filter(|((g, ..), _)| g == generator) {
        println!("TALLY {g} | {kind} | {outcome} | {n}");
    }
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
// Plausible rows and the seed files.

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

fn sample_dataset() -> (Dataset, FileMeta) {
    let n = 11;
    let ends = vec![4, 6, 11];
    let d = Dataset::new(
        "fuzz",
        obs_rows(n, &COMPLETE_GOAL),
        act_rows(n),
        (0..n).map(|i| (i % 5) as f32).collect(),
        (0..n).map(|i| ends.contains(&(i + 1))).collect(),
        (0..n).map(|i| i == 5).collect(),
        ends,
    )
    .unwrap();
    let meta = FileMeta {
        dataset_name: "kitchen-fuzz".into(),
        generator: "fuzz".into(),
        seed: Some(3),
        episode_plans: vec!["microwave".into(), "kettle,light switch".into(), "microwave".into()],
        episode_noise_seeds: vec![1, u64::MAX, 7],
    };
    (d, meta)
}

fn data_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn minari_dict_file() -> PathBuf {
    data_file("minari_kitchen_tiny.hdf5")
}

/// The valid files the byte mutations start from.
fn seed_files(dir: &Path) -> Vec<(&'static str, Vec<u8>)> {
    let (d, meta) = sample_dataset();
    let ours = |opts: WriteOptions, name: &str| {
        let p = dir.join(name);
        write_d4rl(&p, &d, &meta, &opts).unwrap();
        std::fs::read(p).unwrap()
    };
    let mut flat = FlatSpec::valid(9);
    flat.ends = EndsSpec::Absent;
    flat.gzip = true;
    let minari =
        MinariSpec { episodes: vec![EpisodeSpec::valid(3, false), EpisodeSpec::valid(2, false)], ids: vec![0, 1] };
    let seeds = vec![
        ("ours-gzip", ours(WriteOptions::default(), "seed-gzip.hdf5")),
        ("ours-raw-timeouts", ours(WriteOptions { write_timeouts: true, gzip_level: None }, "seed-raw.hdf5")),
        ("d4rl-flat", flat.build().0),
        ("minari-flat", minari.build().0),
        ("minari-dict (minari library)", std::fs::read(minari_dict_file()).unwrap()),
        ("d4rl-h5py-gzip", std::fs::read(data_file("d4rl_h5py_gzip.hdf5")).unwrap()),
        ("d4rl-h5py-raw", std::fs::read(data_file("d4rl_h5py_raw.hdf5")).unwrap()),
    ];
    for (name, bytes) in &seeds {
        let p = dir.join("seed-check.hdf5");
        std::fs::write(&p, bytes).unwrap();
        if let Err(e) = read_dataset(&p) {
            panic!("seed {name} must be valid: {e}");
        }
    }
    seeds
}

// ---------------------------------------------------------------------------------------------
// Byte mutations.

#[derive(Debug, Clone)]
enum Edit {
    Truncate(u32),
    Flip { at: Pos, bit: u8 },
    Byte { at: Pos, value: u8 },
    Word { at: Pos, value: u64 },
    Delete { at: Pos, len: u16 },
    Insert { at: Pos, bytes: Vec<u8> },
}

/// A position: anywhere (a fraction of the file), or near one of the metadata signatures.
#[derive(Debug, Clone, Copy)]
enum Pos {
    Anywhere(u32),
    Metadata { which: u16, offset: u8 },
}

fn pos() -> impl Strategy<Value = Pos> {
    prop_oneof![
        any::<u32>().prop_map(Pos::Anywhere),
        (any::<u16>(), 0u8..96).prop_map(|(which, offset)| Pos::Metadata { which, offset }),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    let word = prop_oneof![
        Just(0u64),
        Just(1),
        Just(0xff),
        Just(1 << 31),
        Just(1 << 32),
        Just(1 << 40),
        Just(u64::MAX),
        Just(u64::MAX >> 1),
        any::<u64>(),
    ];
    prop_oneof![
        any::<u32>().prop_map(Edit::Truncate),
        (pos(), 0u8..8).prop_map(|(at, bit)| Edit::Flip { at, bit }),
        (pos(), any::<u8>()).prop_map(|(at, value)| Edit::Byte { at, value }),
        (pos(), word).prop_map(|(at, value)| Edit::Word { at, value }),
        (pos(), 1u16..64).prop_map(|(at, len)| Edit::Delete { at, len }),
        (pos(), proptest::collection::vec(any::<u8>(), 1..16)).prop_map(|(at, bytes)| Edit::Insert { at, bytes }),
    ]
}

/// Offsets of HDF5 metadata in `bytes`: the superblock and every structure signature.
fn metadata_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut out = vec![0];
    for sig in [
        &b"OHDR"[..],
        b"OCHK",
        b"TREE",
        b"HEAP",
        b"SNOD",
        b"BTHD",
        b"BTIN",
        b"BTLF",
        b"FRHP",
        b"FHDB",
        b"FSHD",
        b"GCOL",
        b"FAHD",
        b"FADB",
        b"EAHD",
    ] {
        out.extend(bytes.windows(4).enumerate().filter(|(_, w)| *w == sig).map(|(i, _)| i));
    }
    out
}

fn resolve(p: Pos, len: usize, meta: &[usize]) -> usize {
    let len = len.max(1);
    match p {
        Pos::Anywhere(f) => ((f as u64 * len as u64) >> 32) as usize,
        Pos::Metadata { which, offset } => (meta[which as usize % meta.len()] + offset as usize).min(len - 1),
    }
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        let meta = metadata_offsets(&b);
        if b.is_empty() {
            break;
        }
        match e {
            Edit::Truncate(f) => {
                let keep = ((*f as u64 * b.len() as u64) >> 32) as usize;
                b.truncate(keep);
            }
            Edit::Flip { at, bit } => {
                let i = resolve(*at, b.len(), &meta);
                b[i] ^= 1 << bit;
            }
            Edit::Byte { at, value } => {
                let i = resolve(*at, b.len(), &meta);
                b[i] = *value;
            }
            Edit::Word { at, value } => {
                let i = resolve(*at, b.len(), &meta);
                for (k, v) in value.to_le_bytes().into_iter().enumerate() {
                    if let Some(x) = b.get_mut(i + k) {
                        *x = v;
                    }
                }
            }
            Edit::Delete { at, len } => {
                let i = resolve(*at, b.len(), &meta);
                let j = (i + *len as usize).min(b.len());
                b.drain(i..j);
            }
            Edit::Insert { at, bytes } => {
                let i = resolve(*at, b.len(), &meta);
                b.splice(i..i, bytes.iter().copied());
            }
        }
    }
    b
}

#[test]
fn byte_mutations_of_valid_files_end_in_ok_or_a_named_error() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let seeds = seed_files(dir.path());
    let n = cases(1200);
    let strategy = (0..seeds.len(), proptest::collection::vec(edit(), 1..5));
    let (ok, err) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let started = Instant::now();
    runner(n, 1)
        .run(&strategy, |(s, edits)| {
            let (name, seed) = &seeds[s];
            let bytes = apply(seed, &edits);
            let what = format!("seed {name}, edits {edits:?}");
            let out = run_case(dir.path(), &bytes, &what)?;
            let first = format!("{:?}", edits[0]);
            let first = first.split(['(', ' ', '{']).next().unwrap_or_default().to_string();
            tally("bytes", format!("{name}: {first}"), &out.result);
            match &out.result {
                Ok(d) => {
                    ok.set(ok.get() + 1);
                    check_ok(d, &what)?;
                }
                Err(_) => err.set(err.get() + 1),
            }
            Ok(())
        })
        .unwrap();
    print_tally("bytes");
    println!(
        "byte mutations: {n} cases ({} Ok, {} Err) in {:.1} s",
        ok.get(),
        err.get(),
        started.elapsed().as_secs_f64()
    );
}

// ---------------------------------------------------------------------------------------------
// Flat (D4RL-layout) files built field by field, with the expected answer.

#[derive(Debug, Clone, Copy, PartialEq)]
enum Dt {
    F32,
    F64,
    I32,
    I64,
    U8,
    BoolEnum,
    Str,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ShapeSpec {
    Right,
    /// This many rows more (or fewer) than the file's row count.
    Rows(i8),
    /// Another width (matrices) or a second column of 2 (vectors).
    Width(u8),
    /// One dimension more ([N, W, 1]).
    ExtraDim,
    /// A matrix stored flat ([N·W]).
    Flat,
}

#[derive(Debug, Clone, Copy)]
struct FieldSpec {
    present: bool,
    dt: Dt,
    shape: ShapeSpec,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Poison {
    Nan,
    Inf,
    NegInf,
    /// Stored as f64 past f32's range: reads as ±inf.
    F64Overflow,
    /// A finite value no kitchen row holds (a flipped exponent bit).
    Far,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum EndsSpec {
    /// D4RL: no `episode_ends`, boundaries from the flags.
    Absent,
    Valid,
    ZeroLength,
    PastTheEnd,
    ShortOfTheEnd,
    Negative,
    Decreasing,
    Empty,
    Float,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ListSpec {
    Absent,
    Match,
    /// One entry more than there are episodes.
    Longer,
    /// The wrong kind of values (floats for seeds, numbers for plans).
    WrongType,
    /// A negative seed.
    Negative,
}

#[derive(Debug, Clone)]
struct FlatSpec {
    rows: usize,
    obs: FieldSpec,
    act: FieldSpec,
    rew: FieldSpec,
    term: FieldSpec,
    timeouts: Option<FieldSpec>,
    ends: EndsSpec,
    /// Episode ends of the valid file (the flags follow them).
    split: Vec<usize>,
    plans: ListSpec,
    seeds: ListSpec,
    poison: Option<(u8, usize, usize, Poison)>,
    extras: Vec<u8>,
    gzip: bool,
}

impl FieldSpec {
    fn right(dt: Dt) -> Self {
        Self { present: true, dt, shape: ShapeSpec::Right }
    }
}

impl FlatSpec {
    fn valid(rows: usize) -> Self {
        Self {
            rows,
            obs: FieldSpec::right(Dt::F32),
            act: FieldSpec::right(Dt::F32),
            rew: FieldSpec::right(Dt::F32),
            term: FieldSpec::right(Dt::F32),
            timeouts: None,
            ends: EndsSpec::Valid,
            split: if rows == 0 { vec![] } else { vec![rows] },
            plans: ListSpec::Absent,
            seeds: ListSpec::Absent,
            poison: None,
            extras: vec![],
            gzip: false,
        }
    }
}

impl FlatSpec {
    /// The case's most telling departure from a valid file, for the tally.
    fn kind(&self) -> String {
        let mut fields = vec![
            ("observations", &self.obs),
            ("actions", &self.act),
            ("rewards", &self.rew),
            ("terminals", &self.term),
        ];
        for (name, f) in &fields {
            if !f.present {
                return format!("`{name}` missing");
            }
        }
        if let Some(t) = &self.timeouts {
            fields.push(("timeouts", t));
        }
        for (name, f) in &fields {
            if f.present && f.dt == Dt::Str {
                return format!("`{name}` stored as strings");
            }
            let vector = !matches!(*name, "observations" | "actions");
            if f.present && f.shape != ShapeSpec::Right && !(f.shape == ShapeSpec::Flat && vector) {
                let shape = match f.shape {
                    ShapeSpec::Rows(_) => "another row count",
                    ShapeSpec::Width(_) => "another width",
                    ShapeSpec::ExtraDim => "an extra dimension",
                    _ => "its values stored flat",
                };
                return format!("`{name}` with {shape}");
            }
        }
        if let Some((_, _, _, p)) = self.poison {
            return format!("poisoned value ({p:?})");
        }
        if !matches!(self.ends, EndsSpec::Valid | EndsSpec::Absent) {
            return format!("episode_ends {:?}", self.ends);
        }
        for (name, l) in [("episode_plans", self.plans), ("episode_noise_seeds", self.seeds)] {
            if !matches!(l, ListSpec::Absent | ListSpec::Match) {
                return format!("{name} {l:?}");
            }
        }
        if fields.iter().any(|(_, f)| f.dt != Dt::F32) {
            return "valid, other numeric dtypes".into();
        }
        let layout = if self.ends == EndsSpec::Absent { "valid D4RL layout" } else { "valid, ours" };
        if self.rows == 0 {
            format!("{layout}, 0 rows")
        } else if !self.extras.is_empty() {
            format!("{layout}, extra fields")
        } else {
            layout.to_string()
        }
    }
}

fn field_spec(numeric: &'static [Dt]) -> impl Strategy<Value = FieldSpec> {
    let dt = prop_oneof![8 => Just(numeric[0]), 4 => proptest::sample::select(numeric), 1 => Just(Dt::Str)];
    let shape = prop_oneof![
        12 => Just(ShapeSpec::Right),
        1 => prop_oneof![Just(-2i8), Just(-1), Just(1), Just(3)].prop_map(ShapeSpec::Rows),
        1 => (0u8..70).prop_map(ShapeSpec::Width),
        1 => Just(ShapeSpec::ExtraDim),
        1 => Just(ShapeSpec::Flat),
    ];
    (proptest::bool::weighted(0.95), dt, shape).prop_map(|(present, dt, shape)| FieldSpec { present, dt, shape })
}

fn split(rows: usize) -> impl Strategy<Value = Vec<usize>> {
    proptest::collection::vec(1..rows.max(2), 0..4).prop_map(move |mut cuts| {
        if rows == 0 {
            return vec![];
        }
        cuts.retain(|&c| c < rows);
        cuts.sort();
        cuts.dedup();
        cuts.push(rows);
        cuts
    })
}

fn flat_spec() -> impl Strategy<Value = FlatSpec> {
    const MATRIX: &[Dt] = &[Dt::F32, Dt::F64, Dt::I32];
    const FLAGS: &[Dt] = &[Dt::F32, Dt::F64, Dt::I64, Dt::U8, Dt::BoolEnum];
    let ends = prop_oneof![
        6 => Just(EndsSpec::Valid),
        4 => Just(EndsSpec::Absent),
        1 => proptest::sample::select(&[
            EndsSpec::ZeroLength,
            EndsSpec::PastTheEnd,
            EndsSpec::ShortOfTheEnd,
            EndsSpec::Negative,
            EndsSpec::Decreasing,
            EndsSpec::Empty,
            EndsSpec::Float,
        ][..]),
    ];
    let list = prop_oneof![
        4 => Just(ListSpec::Absent),
        4 => Just(ListSpec::Match),
        1 => proptest::sample::select(&[ListSpec::Longer, ListSpec::WrongType, ListSpec::Negative][..]),
    ];
    let poison = proptest::option::weighted(
        0.25,
        (
            0u8..3,
            any::<usize>(),
            any::<usize>(),
            proptest::sample::select(&[Poison::Nan, Poison::Inf, Poison::NegInf, Poison::F64Overflow, Poison::Far][..]),
        ),
    );
    (0usize..11).prop_flat_map(move |rows| {
        (
            (
                field_spec(MATRIX),
                field_spec(MATRIX),
                field_spec(MATRIX),
                field_spec(FLAGS),
                proptest::option::of(field_spec(FLAGS)),
            ),
            (ends.clone(), split(rows), list.clone(), list.clone(), poison.clone()),
            (proptest::collection::vec(0u8..4, 0..3), any::<bool>()),
        )
            .prop_map(
                move |((obs, act, rew, term, timeouts), (ends, split, plans, seeds, poison), (extras, gzip))| {
                    FlatSpec { rows, obs, act, rew, term, timeouts, ends, split, plans, seeds, poison, extras, gzip }
                },
            )
    })
}

/// Logical values of a field (f64, what an ideal reader returns as f32).
fn values_for(dt: Dt, plausible: Vec<f32>) -> Vec<f64> {
    match dt {
        // Integers hold the rounded values (still plausible: every range holds its midpoint's
        // rounding), u8 and bools only 0/1.
        Dt::I32 | Dt::I64 => plausible.iter().map(|&v| f64::from(v).round()).collect(),
        Dt::U8 | Dt::BoolEnum => plausible.iter().map(|&v| if v != 0.0 { 1.0 } else { 0.0 }).collect(),
        _ => plausible.iter().map(|&v| f64::from(v)).collect(),
    }
}

fn put(ds: &mut hdf5_pure::DatasetBuilder, dt: Dt, values: &[f64], shape: &[u64], gzip: bool) {
    match dt {
        Dt::F32 => ds.with_f32_data(&values.iter().map(|&v| v as f32).collect::<Vec<_>>()),
        Dt::F64 => ds.with_f64_data(values),
        Dt::I32 => ds.with_i32_data(&values.iter().map(|&v| v as i32).collect::<Vec<_>>()),
        Dt::I64 => ds.with_i64_data(&values.iter().map(|&v| v as i64).collect::<Vec<_>>()),
        Dt::U8 => ds.with_u8_data(&values.iter().map(|&v| v as u8).collect::<Vec<_>>()),
        Dt::BoolEnum => {
            let t = hdf5_pure::EnumTypeBuilder::u8_based().u8_value("FALSE", 0).u8_value("TRUE", 1).build().unwrap();
            ds.with_enum_u8_data(t, &values.iter().map(|&v| v as u8).collect::<Vec<_>>())
        }
        Dt::Str => {
            let s: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
            let r: Vec<&str> = s.iter().map(String::as_str).collect();
            ds.with_vlen_strings(&r)
        }
    };
    ds.with_shape(shape);
    let elements: u64 = shape.iter().product();
    if gzip && elements > 0 && dt != Dt::Str {
        let mut chunk = shape.to_vec();
        chunk[0] = chunk[0].clamp(1, 4);
        ds.with_chunks(&chunk).with_deflate(4);
    }
}

/// What a field's shape spec makes of it: the stored shape and values, and whether the
/// reader must refuse it.
struct Stored {
    shape: Vec<u64>,
    values: Vec<f64>,
    rows: usize,
    bad_shape: bool,
}

fn shaped(spec: &FieldSpec, rows: usize, width: usize, matrix: bool, make: &dyn Fn(usize) -> Vec<f32>) -> Stored {
    let (rows, shape, bad_shape) = match spec.shape {
        ShapeSpec::Right | ShapeSpec::Rows(_) => {
            let r = match spec.shape {
                ShapeSpec::Rows(d) => (rows as i64 + d as i64).max(0) as usize,
                _ => rows,
            };
            (r, if matrix { vec![r as u64, width as u64] } else { vec![r as u64] }, false)
        }
        ShapeSpec::Width(w) => {
            if matrix {
                let w = if w as usize == width { width + 1 } else { w as usize };
                return Stored {
                    shape: vec![rows as u64, w as u64],
                    values: vec![0.0; rows * w],
                    rows,
                    bad_shape: true,
                };
            }
            return Stored { shape: vec![rows as u64, 2], values: vec![0.0; rows * 2], rows, bad_shape: true };
        }
        ShapeSpec::ExtraDim => {
            let mut s = vec![rows as u64, width as u64, 1];
            if !matrix {
                s = vec![rows as u64, 1, 1];
            }
            (rows, s, true)
        }
        ShapeSpec::Flat => {
            if matrix {
                (rows, vec![(rows * width) as u64], true)
            } else {
                // [N, 1] is a valid vector.
                (rows, vec![rows as u64, 1], false)
            }
        }
    };
    let values = values_for(spec.dt, make(rows));
    Stored { shape, values, rows, bad_shape }
}

/// The expected outcome: the dataset, or the needles of which one must be in the error.
type Expected = Result<(Dataset, FileMeta), Vec<String>>;

impl FlatSpec {
    /// Builds the file and says what reading it must give.
    fn build(&self) -> (Vec<u8>, Expected) {
        let n = self.rows;
        let mut faults: Vec<String> = vec![];
        let mut b = hdf5_pure::FileBuilder::new();
        let goal = COMPLETE_GOAL;
        let flags_of = |rows: usize, which: u8| -> Vec<f32> {
            (0..rows)
                .map(|i| {
                    let end = self.split.contains(&(i + 1));
                    let set = if which == 0 { end } else { i % 4 == 2 };
                    if set { 1.0 } else { 0.0 }
                })
                .collect()
        };
        let specs: [(&str, &FieldSpec, usize, bool); 4] = [
            ("observations", &self.obs, FULL_OBS_DIM, true),
            ("actions", &self.act, ACTION_DIM, true),
            ("rewards", &self.rew, 1, false),
            ("terminals", &self.term, 1, false),
        ];
        let mut stored: Vec<Option<Stored>> = vec![];
        let mut all: Vec<(&str, &FieldSpec, usize, bool)> = specs.to_vec();
        if let Some(t) = &self.timeouts {
            all.push(("timeouts", t, 1, false));
        }
        for (i, (name, spec, width, matrix)) in all.iter().enumerate() {
            if !spec.present {
                // `timeouts` is optional (D4RL's kitchen files have none).
                if i != 4 {
                    faults.push(format!("`{name}`"));
                }
                stored.push(None);
                continue;
            }
            let make = |rows: usize| -> Vec<f32> {
                match i {
                    0 => obs_rows(rows, &goal),
                    1 => act_rows(rows),
                    2 => (0..rows).map(|r| (r % 5) as f32).collect(),
                    3 => flags_of(rows, 0),
                    _ => flags_of(rows, 1),
                }
            };
            let mut s = shaped(spec, n, *width, *matrix, &make);
            if s.bad_shape || spec.dt == Dt::Str {
                faults.push(format!("`{name}`"));
            } else if let Some((field, row, col, p)) = self.poison
                && field as usize == i
                && s.rows > 0
                && matches!(spec.dt, Dt::F32 | Dt::F64)
            {
                let r = row % s.rows;
                let k = r * width + col % width;
                s.values[k] = match p {
                    Poison::Nan => f64::NAN,
                    Poison::Inf => f64::INFINITY,
                    Poison::NegInf => f64::NEG_INFINITY,
                    Poison::F64Overflow if spec.dt == Dt::F64 => -1e300,
                    Poison::F64Overflow => f64::INFINITY,
                    Poison::Far => -97.8,
                };
                if p == Poison::Far {
                    // Goal-block columns are not checked; every other column is.
                    if i != 0 || col % width < 30 {
                        faults.push("implausible".into());
                    }
                } else {
                    faults.push("non-finite".into());
                }
            }
            put(b.create_dataset(name), spec.dt, &s.values, &s.shape, self.gzip);
            stored.push(Some(s));
        }
        // Row counts must agree with `observations`.
        let obs_rows_n = stored[0].as_ref().map(|s| s.rows);
        if let Some(m) = obs_rows_n {
            for (k, s) in stored.iter().enumerate().skip(1) {
                if let Some(s) = s
                    && s.rows != m
                {
                    faults.push(format!("`{}`", all[k].0));
                }
            }
        }
        let rows = obs_rows_n.unwrap_or(n);
        // Episode boundaries.
        let good_split = self.split.iter().all(|&e| e <= rows) && self.split.last().copied().unwrap_or(0) == rows;
        let mut ends: Vec<usize> = self.split.clone();
        let written_ends: Option<Vec<i64>> = match self.ends {
            EndsSpec::Absent => None,
            EndsSpec::Valid => Some(self.split.iter().map(|&e| e as i64).collect()),
            EndsSpec::ZeroLength if !self.split.is_empty() => {
                let mut v: Vec<i64> = self.split.iter().map(|&e| e as i64).collect();
                v.insert(0, v[0]);
                Some(v)
            }
            EndsSpec::PastTheEnd => Some(vec![rows as i64 + 3]),
            EndsSpec::ShortOfTheEnd if rows > 1 => Some(vec![rows as i64 - 1]),
            EndsSpec::Negative => Some(vec![-1, rows as i64]),
            EndsSpec::Decreasing if rows > 2 => Some(vec![2, 1, rows as i64]),
            EndsSpec::Empty if rows > 0 => Some(vec![]),
            EndsSpec::Float => None,
            _ => Some(self.split.iter().map(|&e| e as i64).collect()),
        };
        let explicit = written_ends.is_some() || self.ends == EndsSpec::Float;
        match (&written_ends, self.ends) {
            (_, EndsSpec::Float) => {
                b.create_dataset("episode_ends")
                    .with_f64_data(&self.split.iter().map(|&e| e as f64).collect::<Vec<_>>());
                faults.push("episode_ends".into());
            }
            (Some(v), _) => {
                b.create_dataset("episode_ends").with_i64_data(v).with_shape(&[v.len() as u64]);
                let ok = v.last().copied() == Some(rows as i64) || (v.is_empty() && rows == 0);
                let increasing = v.windows(2).all(|w| w[0] < w[1]) && v.first().is_none_or(|&f| f > 0);
                if !(ok && increasing) || v.iter().any(|&e| e < 0) {
                    faults.push("episode".into());
                } else {
                    ends = v.iter().map(|&e| e as usize).collect();
                }
            }
            (None, _) => {}
        }
        if !explicit {
            // D4RL: boundaries from the flags.
            if let Some(Some(t)) = stored.get(3) {
                let term: Vec<bool> = t.values.iter().map(|&v| v != 0.0).collect();
                let tout: Vec<bool> = match stored.get(4) {
                    Some(Some(s)) => s.values.iter().map(|&v| v != 0.0).collect(),
                    _ => vec![false; term.len()],
                };
                ends = Dataset::ends_from_flags(&term, &tout);
            }
        } else if !good_split && faults.is_empty() {
            faults.push("episode".into());
        }
        let episodes = ends.len();
        // Plans and seeds.
        let mut plans = vec![];
        match self.plans {
            ListSpec::Absent => {}
            ListSpec::Match | ListSpec::Longer | ListSpec::Negative => {
                let k = episodes + usize::from(self.plans == ListSpec::Longer);
                let p: Vec<String> = (0..k).map(|e| format!("plan {e}")).collect();
                let r: Vec<&str> = p.iter().map(String::as_str).collect();
                b.create_dataset("episode_plans").with_vlen_strings(&r);
                if k != episodes && k > 0 {
                    faults.push("episode_plans".into());
                }
                if k > 0 {
                    plans = p;
                }
            }
            ListSpec::WrongType => {
                b.create_dataset("episode_plans").with_f32_data(&vec![1.0; episodes]).with_shape(&[episodes as u64]);
                faults.push("episode_plans".into());
            }
        }
        let mut seeds = vec![];
        match self.seeds {
            ListSpec::Absent => {}
            ListSpec::Match | ListSpec::Longer => {
                let k = episodes + usize::from(self.seeds == ListSpec::Longer);
                let s: Vec<u64> = (0..k as u64).map(|e| e.wrapping_mul(0x9e37_79b9_7f4a_7c15)).collect();
                b.create_dataset("episode_noise_seeds").with_u64_data(&s).with_shape(&[k as u64]);
                if k != episodes && k > 0 {
                    faults.push("episode_noise_seeds".into());
                }
                seeds = s;
            }
            ListSpec::WrongType => {
                b.create_dataset("episode_noise_seeds")
                    .with_f64_data(&vec![1.0; episodes])
                    .with_shape(&[episodes as u64]);
                faults.push("episode_noise_seeds".into());
            }
            ListSpec::Negative => {
                let s: Vec<i64> = (0..episodes as i64).map(|e| -e - 1).collect();
                b.create_dataset("episode_noise_seeds").with_i64_data(&s).with_shape(&[episodes as u64]);
                if episodes > 0 {
                    faults.push("episode_noise_seeds".into());
                }
            }
        }
        for (k, &x) in self.extras.iter().enumerate() {
            match x {
                0 => {
                    b.create_dataset("infos").with_i64_data(&vec![0; rows]).with_shape(&[rows as u64]);
                }
                1 => {
                    b.create_dataset(&format!("extra_{k}")).with_f32_data(&[1.0, 2.0]).with_shape(&[2]);
                }
                2 => {
                    let mut g = b.create_group(&format!("metadata_{k}"));
                    g.create_dataset("note").with_vlen_strings(&["extra"]);
                    b.add_group(g.finish());
                }
                _ => b.set_attr(&format!("attr_{k}"), hdf5_pure::AttrValue::String("x".into())),
            }
        }
        let bytes = b.finish().unwrap();
        if !faults.is_empty() {
            return (bytes, Err(faults));
        }
        let f32s = |s: &Option<Stored>| s.as_ref().unwrap().values.iter().map(|&v| v as f32).collect::<Vec<f32>>();
        let flags = |s: &Option<Stored>| s.as_ref().unwrap().values.iter().map(|&v| v != 0.0).collect::<Vec<bool>>();
        let timeouts = match stored.get(4) {
            Some(Some(s)) => s.values.iter().map(|&v| v != 0.0).collect(),
            _ => vec![false; rows],
        };
        let d = Dataset {
            name: String::new(),
            observations: f32s(&stored[0]),
            actions: f32s(&stored[1]),
            rewards: f32s(&stored[2]),
            terminals: flags(&stored[3]),
            timeouts,
            episode_ends: ends,
        };
        let meta = FileMeta { episode_plans: plans, episode_noise_seeds: seeds, ..FileMeta::default() };
        (bytes, Ok((d, meta)))
    }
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

#[test]
fn flat_files_with_wrong_fields_are_refused_naming_the_field() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let n = cases(1200);
    let (ok, err) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let started = Instant::now();
    runner(n, 2)
        .run(&flat_spec(), |spec| {
            let (bytes, want) = spec.build();
            let what = format!("{spec:?}");
            let got = run_case(dir.path(), &bytes, &what)?;
            if got.result.is_ok() {
                ok.set(ok.get() + 1)
            } else {
                err.set(err.get() + 1)
            }
            tally("flat", spec.kind(), &got.result);
            compare(&got, &want, &what)
        })
        .unwrap();
    print_tally("flat");
    println!("flat files: {n} cases ({} Ok, {} Err) in {:.1} s", ok.get(), err.get(), started.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// Minari files, flat or dict observations, with the expected answer.

#[derive(Debug, Clone, Copy, PartialEq)]
enum EpFault {
    None,
    /// T observations instead of T + 1.
    ObsRows(i8),
    ActionWidth,
    Missing(u8),
    RewardRows,
    FlagStrings,
    /// Dict only: `observation` of another width.
    GymWidth(u8),
    NoDesiredGoal,
    UnknownTask,
    GoalWidth,
    GoalRows,
    GoalSubgroup,
    /// A NaN in the observations.
    Nan,
    /// The other kind of observations than the first episode.
    OtherKind,
}

#[derive(Debug, Clone)]
struct EpisodeSpec {
    steps: usize,
    dict: bool,
    tasks: Vec<usize>,
    fault: EpFault,
}

impl EpisodeSpec {
    fn valid(steps: usize, dict: bool) -> Self {
        Self { steps, dict, tasks: vec![0, 5], fault: EpFault::None }
    }
}

#[derive(Debug, Clone)]
struct MinariSpec {
    episodes: Vec<EpisodeSpec>,
    /// Group numbers (sorted numerically by the reader, not as text).
    ids: Vec<u64>,
}

const GYM_TASKS: [(&str, &[usize], &[f32]); 7] = [
    ("bottom burner", &[11, 12], &[-0.88, -0.01]),
    ("top burner", &[15, 16], &[-0.92, -0.01]),
    ("light switch", &[17, 18], &[-0.69, -0.05]),
    ("slide cabinet", &[19], &[0.37]),
    ("hinge cabinet", &[20, 21], &[0.0, 1.45]),
    ("microwave", &[22], &[-0.75]),
    ("kettle", &[23, 24, 25, 26, 27, 28, 29], &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06]),
];

fn minari_spec() -> impl Strategy<Value = MinariSpec> {
    let fault = prop_oneof![
        10 => Just(EpFault::None),
        1 => prop_oneof![
            prop_oneof![Just(-1i8), Just(1), Just(-2)].prop_map(EpFault::ObsRows),
            Just(EpFault::ActionWidth),
            (0u8..5).prop_map(EpFault::Missing),
            Just(EpFault::RewardRows),
            Just(EpFault::FlagStrings),
            (0u8..70).prop_map(EpFault::GymWidth),
            Just(EpFault::NoDesiredGoal),
            Just(EpFault::UnknownTask),
            Just(EpFault::GoalWidth),
            Just(EpFault::GoalRows),
            Just(EpFault::GoalSubgroup),
            Just(EpFault::Nan),
            Just(EpFault::OtherKind),
        ],
    ];
    let episode = (
        prop_oneof![1 => Just(0usize), 8 => 1usize..6],
        proptest::sample::subsequence((0..7).collect::<Vec<_>>(), 0..=7),
        fault,
    );
    (any::<bool>(), proptest::collection::vec(episode, 1..4), proptest::collection::btree_set(0u64..40, 3)).prop_map(
        |(dict, eps, ids)| MinariSpec {
            episodes: eps.into_iter().map(|(steps, tasks, fault)| EpisodeSpec { steps, dict, tasks, fault }).collect(),
            ids: ids.into_iter().collect(),
        },
    )
}

impl MinariSpec {
    /// The first episode fault (or the kind of a valid file), for the tally.
    fn kind(&self) -> String {
        let dict = if self.episodes[0].dict { "dict" } else { "flat" };
        for e in &self.episodes {
            if e.steps == 0 {
                return format!("{dict}: a zero-step episode");
            }
            if e.fault != EpFault::None {
                let f = format!("{:?}", e.fault);
                return format!("{dict}: {}", f.split('(').next().unwrap_or_default());
            }
        }
        format!("{dict}: valid")
    }

    fn build(&self) -> (Vec<u8>, Expected) {
        let mut b = hdf5_pure::FileBuilder::new();
        let mut faults: Vec<String> = vec![];
        let (mut obs, mut act, mut rew, mut term, mut trunc, mut ends) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let first_dict = self.episodes[0].dict;
        let kinds: Vec<bool> = self
            .episodes
            .iter()
            .map(|e| if e.fault == EpFault::OtherKind { !first_dict } else { first_dict })
            .collect();
        if kinds.iter().any(|&k| k != kinds[0]) {
            faults.push("episode_".into());
        }
        // The task set is the env's: the same in every episode of a file.
        let tasks = self.episodes[0].tasks.clone();
        for (k, ep) in self.episodes.iter().enumerate() {
            let name = format!("episode_{}", self.ids[k]);
            let mut g = b.create_group(&name);
            let t = ep.steps;
            let dict = kinds[k];
            let f = ep.fault;
            let mut fault = |s: &str| faults.push(s.to_string());
            if t == 0 {
                fault(&name);
            }
            let o_rows = match f {
                EpFault::ObsRows(d) => (t as i64 + 1 + d as i64).max(0) as usize,
                _ => t + 1,
            };
            if o_rows != t + 1 {
                fault(&name);
            }
            let goal: Vec<(usize, f32)> = tasks
                .iter()
                .flat_map(|&i| GYM_TASKS[i].1.iter().copied().zip(GYM_TASKS[i].2.iter().copied()))
                .collect();
            let mut rows60 = obs_rows(o_rows, &goal);
            if f == EpFault::Nan && o_rows > 0 {
                rows60[o_rows / 2 * FULL_OBS_DIM + 3] = f32::NAN;
                if o_rows / 2 < t {
                    fault("non-finite");
                }
            }
            let missing = |i: u8| f == EpFault::Missing(i);
            if !missing(0) {
                if dict {
                    let mut o = g.create_group("observations");
                    let width = match f {
                        EpFault::GymWidth(w) if w as usize != 59 => {
                            fault(&name);
                            w as usize
                        }
                        _ => 59,
                    };
                    let mut gym = vec![0.0f64; o_rows * width];
                    for r in 0..o_rows {
                        let src = &rows60[r * 60..r * 60 + 30];
                        let dst = &mut gym[r * width..(r + 1) * width];
                        for (i, x) in dst.iter_mut().enumerate() {
                            *x = match i {
                                0..9 => f64::from(src[i]),
                                9..18 => 0.01 * i as f64,
                                18..39 => f64::from(src[i - 9]),
                                _ => -0.02,
                            };
                        }
                    }
                    o.create_dataset("observation").with_f64_data(&gym).with_shape(&[o_rows as u64, width as u64]);
                    if f != EpFault::NoDesiredGoal {
                        let mut dg = o.create_group("desired_goal");
                        let mut ag = o.create_group("achieved_goal");
                        for &ti in &tasks {
                            let (tname, idx, gv) = GYM_TASKS[ti];
                            let w = if f == EpFault::GoalWidth && ti == tasks[0] { idx.len() + 1 } else { idx.len() };
                            let r = if f == EpFault::GoalRows && ti == tasks[0] { o_rows + 1 } else { o_rows };
                            let vals: Vec<f64> =
                                (0..r).flat_map(|_| (0..w).map(|j| f64::from(gv[j.min(gv.len() - 1)]))).collect();
                            dg.create_dataset(tname).with_f64_data(&vals).with_shape(&[r as u64, w as u64]);
                            ag.create_dataset(tname).with_f64_data(&vals).with_shape(&[r as u64, w as u64]);
                        }
                        let first = !tasks.is_empty();
                        if first && matches!(f, EpFault::GoalWidth | EpFault::GoalRows) {
                            fault(&name);
                        }
                        if f == EpFault::UnknownTask {
                            dg.create_dataset("toaster")
                                .with_f64_data(&vec![0.0; o_rows])
                                .with_shape(&[o_rows as u64, 1]);
                            fault("toaster");
                        }
                        if f == EpFault::GoalSubgroup {
                            let mut sub = dg.create_group("nested");
                            sub.create_dataset("x").with_f64_data(&[0.0]);
                            dg.add_group(sub.finish());
                            fault(&name);
                        }
                        o.add_group(dg.finish());
                        o.add_group(ag.finish());
                    } else {
                        fault(&name);
                    }
                    g.add_group(o.finish());
                } else {
                    let v: Vec<f64> = rows60.iter().map(|&x| f64::from(x)).collect();
                    // The dict-only faults do not apply: a valid episode.
                    g.create_dataset("observations").with_f64_data(&v).with_shape(&[o_rows as u64, 60]);
                }
            } else {
                fault(&name);
            }
            let aw = if f == EpFault::ActionWidth { 8 } else { ACTION_DIM };
            if aw != ACTION_DIM {
                fault(&name);
            }
            let a = act_rows(t);
            if !missing(1) {
                let v: Vec<f32> = (0..t * aw).map(|i| a.get(i).copied().unwrap_or(0.0)).collect();
                g.create_dataset("actions").with_f32_data(&v).with_shape(&[t as u64, aw as u64]);
            } else {
                fault(&name);
            }
            let rr = if f == EpFault::RewardRows { t + 1 } else { t };
            if rr != t {
                fault(&name);
            }
            let r: Vec<f64> = (0..rr).map(|i| (i % 3) as f64).collect();
            if !missing(2) {
                g.create_dataset("rewards").with_f64_data(&r).with_shape(&[rr as u64]);
            } else {
                fault(&name);
            }
            let te: Vec<u8> = (0..t).map(|i| u8::from(i + 1 == t && k % 2 == 0)).collect();
            let tr: Vec<u8> = (0..t).map(|i| u8::from(i + 1 == t && k % 2 == 1)).collect();
            let bools =
                || hdf5_pure::EnumTypeBuilder::u8_based().u8_value("FALSE", 0).u8_value("TRUE", 1).build().unwrap();
            if !missing(3) {
                if f == EpFault::FlagStrings {
                    let s: Vec<&str> = te.iter().map(|&x| if x == 1 { "yes" } else { "no" }).collect();
                    g.create_dataset("terminations").with_vlen_strings(&s);
                    fault(&name);
                } else {
                    g.create_dataset("terminations").with_enum_u8_data(bools(), &te).with_shape(&[t as u64]);
                }
            } else {
                fault(&name);
            }
            if !missing(4) {
                g.create_dataset("truncations").with_enum_u8_data(bools(), &tr).with_shape(&[t as u64]);
            } else {
                fault(&name);
            }
            b.add_group(g.finish());
            obs.extend_from_slice(&rows60[..t.min(o_rows) * FULL_OBS_DIM]);
            act.extend_from_slice(&a);
            rew.extend(r.iter().take(t).map(|&x| x as f32));
            term.extend(te.iter().map(|&x| x == 1));
            trunc.extend(tr.iter().map(|&x| x == 1));
            ends.push(rew.len());
        }
        b.set_attr("total_episodes", hdf5_pure::AttrValue::I64(self.episodes.len() as i64));
        let bytes = b.finish().unwrap();
        if !faults.is_empty() {
            return (bytes, Err(faults));
        }
        let d = Dataset {
            name: String::new(),
            observations: obs,
            actions: act,
            rewards: rew,
            terminals: term,
            timeouts: trunc,
            episode_ends: ends,
        };
        (bytes, Ok((d, FileMeta::default())))
    }
}

#[test]
fn minari_files_with_wrong_episodes_are_refused_naming_the_episode() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let n = cases(1200);
    let (ok, err) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let started = Instant::now();
    runner(n, 3)
        .run(&minari_spec(), |spec| {
            let (bytes, want) = spec.build();
            let what = format!("{spec:?}");
            let got = run_case(dir.path(), &bytes, &what)?;
            if got.result.is_ok() {
                ok.set(ok.get() + 1)
            } else {
                err.set(err.get() + 1)
            }
            tally("minari", spec.kind(), &got.result);
            compare(&got, &want, &what)
        })
        .unwrap();
    print_tally("minari");
    println!(
        "minari files: {n} cases ({} Ok, {} Err) in {:.1} s",
        ok.get(),
        err.get(),
        started.elapsed().as_secs_f64()
    );
}

// ---------------------------------------------------------------------------------------------
// Huge declared sizes, and the corpus.

/// Replaces every `[rows, width]` pair of little-endian u64s (a dataspace's dimensions and
/// maximum dimensions) with `[new_rows, width]`; returns how many.
fn patch_dims(bytes: &mut [u8], rows: u64, width: u64, new_rows: u64) -> usize {
    let mut pat = rows.to_le_bytes().to_vec();
    pat.extend_from_slice(&width.to_le_bytes());
    let at: Vec<usize> = bytes.windows(16).enumerate().filter(|(_, w)| *w == pat.as_slice()).map(|(i, _)| i).collect();
    for &i in &at {
        bytes[i..i + 8].copy_from_slice(&new_rows.to_le_bytes());
    }
    at.len()
}

/// h5py's files (as D4RL's) carry no header checksums, so a size field can be patched.
#[test]
fn a_huge_declared_size_is_refused_without_allocating_it() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    for seed in ["d4rl_h5py_raw.hdf5", "d4rl_h5py_gzip.hdf5"] {
        let good = std::fs::read(data_file(seed)).unwrap();
        for (rows, needle) in [
            (1u64 << 40, "more than the reader's limit"),
            (1_000_000, "declares shape [1000000, 60]"),
            (u64::MAX / 60, "more than the reader's limit"),
            (u64::MAX, "overflows"),
        ] {
            let mut bytes = good.clone();
            assert!(patch_dims(&mut bytes, 20, 60, rows) > 0, "{seed}: dims not found");
            let what = format!("{seed} with observations declared as [{rows}, 60]");
            let out = run_case(dir.path(), &bytes, &what).unwrap_or_else(|e| panic!("{e}"));
            let e = out.result.err().unwrap_or_else(|| panic!("{what}: read"));
            assert!(e.contains("`observations`") && e.contains(needle), "{what}: {e}");
            assert!(out.peak < 16 << 20, "{what}: {} bytes allocated", out.peak);
        }
    }
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

/// Each line of `tests/corpus/expected.txt`: a file name, a tab, a text the error must hold.
#[test]
fn corpus_cases_are_refused_with_their_error() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let list = std::fs::read_to_string(corpus_dir().join("expected.txt")).unwrap();
    let mut n = 0;
    for line in list.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')) {
        let (file, needle) = line.split_once('\t').unwrap_or_else(|| panic!("bad line {line:?}"));
        let bytes = std::fs::read(corpus_dir().join(file)).unwrap();
        let out = run_case(dir.path(), &bytes, file).unwrap_or_else(|e| panic!("{e}"));
        let e = out.result.err().unwrap_or_else(|| panic!("{file} must be refused"));
        assert!(e.contains(needle), "{file}: `{needle}` not in {e}");
        println!("{file}: {e}");
        n += 1;
    }
    assert!(n > 0, "the corpus is empty");
}
