//! The harness the readers' fuzz tests share (a dev-dependency of mosaud-data, mosaud-skills
//! and mosaud-config; `docs/reliability.md` describes the tests).
//!
//! A fuzz test is a set of **generators**: `proptest` strategies, each run by a [`runner`] for
//! a number of [`cases`], each case one input (a file, a folder of files) built from the
//! strategy's value and handed to the reader under test. This crate holds what every such test
//! needs around the reader:
//!
//! - [`cases`] and [`runner`]: how many cases a generator runs and with which seed, both from
//!   the environment, so that every run of the default `cargo test` tries the same cases and a
//!   failure reproduces;
//! - [`isolated`]: one case on its own thread under `catch_unwind`, waited for at most a time
//!   bound ([`CASE_TIME`] in the tests), so that a panic or a hang is reported as the case's
//!   [`Failure`] instead of ending or blocking the test;
//! - [`Tally`]: what the cases came to, `(generator, kind of case, class of outcome) → count`,
//!   the class found from the error's message by a table of [`Rule`]s each test passes;
//! - [`bytes::Edit`]: the byte edits (cut, flip, overwrite, delete, insert) of a valid file;
//! - [`memory`]: a counting allocator (the static that installs it is declared in each test
//!   binary) and the process's peak resident memory, for a case's memory bound;
//! - [`serial`], [`variant`] and [`corpus_expectations`]: running generators one at a time, the
//!   name of an enum variant for a tally's kind, and the list of kept regression cases.
//!
//! # Environment
//!
//! | Variable | Effect | Default |
//! |---|---|---|
//! | `MOSAUD_FUZZ_CASES` | a factor on every generator's number of cases (`0.05`, `10`) | 1 |
//! | `MOSAUD_FUZZ_SEED` | the seed (a `u64`), combined with each generator's salt | `0x6d6f_7361_7564` |
//!
//! (`MOSAUD_FUZZ_SAVE`, where failing files are written, is the dataset test's own.)

pub mod bytes;
pub mod case;
pub mod memory;
pub mod tally;

pub use case::{CASE_TIME, Failure, isolated, isolated_with_stack, panic_message};
pub use tally::{Rule, Tally};

use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

/// The seed when `MOSAUD_FUZZ_SEED` is not set ("mosaud" in ASCII).
pub const DEFAULT_SEED: u64 = 0x6d6f_7361_7564;

/// Shrinking iterations of a failing case in [`runner`]: shrinking re-runs the case many
/// times, and a few hundred are enough to make it small.
pub const MAX_SHRINK_ITERS: u32 = 300;

/// The number of cases of a generator whose default is `default`: `default` times
/// `MOSAUD_FUZZ_CASES` (a float; 1 when unset or not a number), rounded, at least 1.
pub fn cases(default: u32) -> u32 {
    scaled(default, std::env::var("MOSAUD_FUZZ_CASES").ok().as_deref())
}

fn scaled(default: u32, scale: Option<&str>) -> u32 {
    let scale: f64 = scale.and_then(|v| v.parse().ok()).unwrap_or(1.0);
    ((default as f64 * scale).round() as u32).max(1)
}

/// The seed of the generators: `MOSAUD_FUZZ_SEED` (a `u64`), else [`DEFAULT_SEED`].
pub fn seed() -> u64 {
    std::env::var("MOSAUD_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_SEED)
}

/// A `proptest` runner of `cases` cases with the fixed seed [`seed`]` ^ salt` (each generator
/// of a test passes its own salt, so that they draw different values), no failure
/// persistence (the seed makes every run the same), and [`MAX_SHRINK_ITERS`].
pub fn runner(cases: u32, salt: u64) -> TestRunner {
    runner_with_shrink_iters(cases, salt, MAX_SHRINK_ITERS)
}

/// [`runner`] with another bound on the shrinking of a failing case (cases that are slow to
/// run shrink less).
pub fn runner_with_shrink_iters(cases: u32, salt: u64, max_shrink_iters: u32) -> TestRunner {
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed() ^ salt),
        max_shrink_iters,
        ..Config::default()
    })
}

static SERIAL: Mutex<()> = Mutex::new(());

/// A lock that makes the generators of a test binary run one at a time (`cargo test` runs a
/// binary's tests on several threads): needed where a case's memory is measured for the whole
/// process. A generator that failed while holding it does not poison it for the others.
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

/// The name of an enum variant from its `Debug` text (`Flip { at: …, bit: 3 }` → `Flip`,
/// `Truncate(7)` → `Truncate`): a case's kind in a [`Tally`].
pub fn variant(x: &impl std::fmt::Debug) -> String {
    format!("{x:?}").split(['(', ' ', '{']).next().unwrap_or_default().to_string()
}

/// The kept regression cases of a test: each line of `corpus/expected.txt` that is neither
/// empty nor a `#` comment is a case (a file or folder name in `corpus`), a tab, and a text the
/// reader's error must hold. Panics on a malformed line or an empty list.
pub fn corpus_expectations(corpus: &Path) -> Vec<(String, String)> {
    let path = corpus.join("expected.txt");
    let list = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let cases = parse_expectations(&list);
    assert!(!cases.is_empty(), "the corpus is empty");
    cases
}

fn parse_expectations(list: &str) -> Vec<(String, String)> {
    list.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|line| {
            let (case, needle) = line.split_once('\t').unwrap_or_else(|| panic!("bad line {line:?}"));
            (case.to_string(), needle.to_string())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn cases_scale_and_round_and_stay_positive() {
        assert_eq!(scaled(1200, None), 1200);
        assert_eq!(scaled(1200, Some("0.05")), 60);
        assert_eq!(scaled(300, Some("10")), 3000);
        assert_eq!(scaled(3, Some("0.05")), 1);
        assert_eq!(scaled(8, Some("0")), 1);
        assert_eq!(scaled(400, Some("many")), 400);
    }

    #[test]
    fn a_runner_runs_its_cases_and_a_salt_draws_other_values() {
        let draw = |salt| {
            let seen = std::cell::RefCell::new(vec![]);
            runner(20, salt)
                .run(&any::<u64>(), |x| {
                    seen.borrow_mut().push(x);
                    Ok(())
                })
                .unwrap();
            seen.into_inner()
        };
        let (a, b) = (draw(1), draw(2));
        assert_eq!(a.len(), 20);
        assert_eq!(a, draw(1), "the same salt draws the same cases");
        assert_ne!(a, b);
    }

    #[derive(Debug)]
    #[allow(dead_code)]
    enum E {
        Unit,
        Tuple(u8),
        Named { at: u32 },
    }

    #[test]
    fn variant_is_the_name_before_the_fields() {
        assert_eq!(variant(&E::Unit), "Unit");
        assert_eq!(variant(&E::Tuple(3)), "Tuple");
        assert_eq!(variant(&E::Named { at: 1 }), "Named");
    }

    #[test]
    fn expectations_skip_comments_and_blank_lines() {
        let got = parse_expectations("# a comment\n\na.hdf5\tnon-finite\nb/\tformat version 2\n");
        assert_eq!(got, [("a.hdf5".into(), "non-finite".into()), ("b/".into(), "format version 2".into())]);
    }

    #[test]
    #[should_panic(expected = "bad line")]
    fn an_expectation_without_a_tab_is_refused() {
        parse_expectations("a.hdf5 non-finite\n");
    }
}
