//! Fuzzing the config loader (`MosaudConfig::load`: TOML, `extends` chains, every section's
//! serde struct) and the section validators after it, in the default `cargo test`.
//!
//! Over copies of the shipped `configs/base.toml` and `configs/kitchen-complete.toml`, 1,300
//! cases by default (`MOSAUD_FUZZ_CASES` scales them, `MOSAUD_FUZZ_SEED` changes the seed):
//!
//! - **bytes** ([`bytes`]): either file cut, bit-flipped, overwritten, runs deleted, and TOML
//!   fragments inserted (`[`, `]]`, `"`, `=`, `nan`, `inf`, `1e999`, a section header, an
//!   `extends` line, invalid UTF-8, a NUL);
//! - **keys** ([`keys`]): a key of the merged config removed, renamed (unknown), or its value
//!   replaced by another type, `nan`, `±inf`, 0, −1, `i64::MAX`, an empty or a nested array, an
//!   empty table; the `extends` chain pointed at itself, a loop, a missing file, a folder, a
//!   binary file, a number, or 20 files deep;
//! - **nesting** ([`nesting`]): arrays and inline tables nested thousands deep (a recursive
//!   parser must not overflow the stack).
//!
//! Every case runs on its own thread (with a large stack for the parser) under
//! `catch_unwind` with a time limit (`mosaud_fuzz::isolated_with_stack`). It must end in `Ok`
//! with a config whose every number is finite and that survives a serialise / parse round
//! trip, after which the validators of every section must return (`Ok` or `Err`) without
//! panicking; or in an `Err` that names a file of the chain. The kept regression cases are
//! replayed by [`corpus`].

mod bytes;
mod corpus;
mod keys;
mod nesting;

use mosaud_config::MosaudConfig;
use mosaud_fuzz::{CASE_TIME, Rule, Tally, isolated_with_stack, runner};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::path::Path;
use std::time::Instant;

/// The stack of a case's thread: the TOML parser recurses into nested arrays and tables.
const CASE_STACK: usize = 8 << 20;

fn shipped(name: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs").join(name)).unwrap()
}

/// Every section's validator.
fn validate_all(c: &MosaudConfig) {
    let _ = c.env.validate();
    let _ = c.skills.validate();
    let _ = c.pretrain.validate();
    let _ = c.sac.validate();
    let _ = c.explore.validate();
    let _ = c.online.validate(c.skills.horizon);
    let _ = c.dynamics.validate();
    let _ = c.planner.cem.resolve().validate();
    let _ = c.planner.mppi.validate();
}

/// Every float of a config, as the TOML it serialises to.
fn non_finite(v: &toml::Value, path: &str, out: &mut Vec<String>) {
    match v {
        toml::Value::Float(f) if !f.is_finite() => out.push(format!("{path} = {f}")),
        toml::Value::Table(t) => t.iter().for_each(|(k, x)| non_finite(x, &format!("{path}.{k}"), out)),
        toml::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| non_finite(x, &format!("{path}[{i}]"), out)),
        _ => {}
    }
}

/// What one load came to.
enum Outcome {
    Ok,
    Err(String),
}

impl Outcome {
    /// The error's message (`None` for `Ok`), for the tally.
    fn error(&self) -> Option<&str> {
        match self {
            Outcome::Ok => None,
            Outcome::Err(e) => Some(e),
        }
    }
}

/// The class of an error, by the first rule whose text its message holds.
const RULES: &[Rule] = &[
    ("must be finite", "non-finite number (file, key)"),
    ("loops or is too long", "`extends` loop / too long"),
    ("does not exist", "`extends` target missing"),
    ("in quotes", "`extends` not a string"),
    ("cannot read config file", "unreadable file (I/O, UTF-8)"),
    ("unknown field", "unknown key (file, line)"),
    ("invalid type", "wrong type (file, line)"),
    ("invalid value", "value out of the type's range (file, line)"),
    ("unknown variant", "unknown name (file, line)"),
    ("missing field", "required key missing (file, line)"),
    ("TOML parse error", "TOML syntax (file, line)"),
];

/// What each kind of case came to: `(generator, kind, outcome) → count`, printed at the end of
/// each generator (the table of `docs/reliability.md`).
static TALLY: Tally = Tally::new(RULES);

/// Loads `dir/kitchen-complete.toml` on a thread under `catch_unwind`, then checks the result.
fn run_case(dir: &Path, what: &str) -> Result<Outcome, TestCaseError> {
    let path = dir.join("kitchen-complete.toml");
    let r = isolated_with_stack(CASE_TIME, CASE_STACK, move || {
        let r = MosaudConfig::load(&path);
        if let Ok(c) = &r {
            validate_all(c);
        }
        r.map_err(|e| e.to_string())
    })
    .map_err(|f| f.fail(what, "the loader or a validator"))?;
    match r {
        Ok(c) => {
            let v =
                toml::Value::try_from(&c).map_err(|e| TestCaseError::fail(format!("{what}: cannot serialise: {e}")))?;
            let mut bad = vec![];
            non_finite(&v, "", &mut bad);
            prop_assert!(bad.is_empty(), "{what}: loaded with non-finite values {bad:?}");
            let text = toml::to_string(&c).unwrap();
            let back: MosaudConfig = toml::from_str(&text).map_err(|e| TestCaseError::fail(format!("{what}: {e}")))?;
            prop_assert!(back == c, "{what}: the loaded config does not survive a round trip");
            Ok(Outcome::Ok)
        }
        Err(e) => {
            let d = dir.display().to_string();
            prop_assert!(e.contains(&d), "{what}: the error names no file of the chain: {e}");
            Ok(Outcome::Err(e))
        }
    }
}

fn write_pair(dir: &Path, base: &[u8], child: &[u8]) {
    std::fs::write(dir.join("base.toml"), base).unwrap();
    std::fs::write(dir.join("kitchen-complete.toml"), child).unwrap();
}

/// Runs `cases` cases of `strategy` (seeded with `salt`), each written into a fresh folder by
/// `write` (which gives the case's description and its kind), loaded and checked; counts them
/// under `generator` and prints the counts and a summary line starting with `label`.
fn run_generator<S: Strategy>(
    generator: &str,
    label: &str,
    cases: u32,
    salt: u64,
    strategy: S,
    write: impl Fn(&Path, &S::Value) -> (String, String),
) {
    let (ok, started) = (std::cell::Cell::new(0), Instant::now());
    runner(cases, salt)
        .run(&strategy, |value| {
            let dir = tempfile::tempdir().unwrap();
            let (what, kind) = write(dir.path(), &value);
            let out = run_case(dir.path(), &what)?;
            TALLY.record(generator, kind, out.error());
            if let Outcome::Ok = out {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    TALLY.print(generator);
    println!("{label}: {cases} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}
