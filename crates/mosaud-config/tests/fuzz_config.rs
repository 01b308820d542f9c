//! Fuzzing the config loader (`MosaudConfig::load`: TOML, `extends` chains, every section's
//! serde struct) and the section validators after it, in the default `cargo test`.
//!
//! Over copies of the shipped `configs/base.toml` and `configs/kitchen-complete.toml`, 1,300
//! cases by default (`MOSAUD_FUZZ_CASES` scales them, `MOSAUD_FUZZ_SEED` changes the seed):
//!
//! - **bytes**: either file cut, bit-flipped, overwritten, runs deleted, and TOML fragments
//!   inserted (`[`, `]]`, `"`, `=`, `nan`, `inf`, `1e999`, a section header, an `extends` line,
//!   invalid UTF-8, a NUL);
//! - **keys**: a key of the merged config removed, renamed (unknown), or its value replaced by
//!   another type, `nan`, `±inf`, 0, −1, `i64::MAX`, an empty or a nested array, an empty table;
//!   the `extends` chain pointed at itself, a loop, a missing file, a folder, a binary file, a
//!   number, or 20 files deep;
//! - **nesting**: arrays and inline tables nested thousands deep (a recursive parser must not
//!   overflow the stack).
//!
//! Every case runs on its own thread (with a large stack for the parser) under
//! `catch_unwind` with a time limit. It must end in `Ok` with a config whose every number is
//! finite and that survives a serialise / parse round trip, after which the validators of every
//! section must return (`Ok` or `Err`) without panicking; or in an `Err` that names a file of
//! the chain.

use mosaud_config::MosaudConfig;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const CASE_TIME: Duration = Duration::from_secs(30);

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
        max_shrink_iters: 300,
        ..Config::default()
    })
}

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

enum Outcome {
    Ok,
    Err(String),
}

/// What each kind of case came to: `(generator, kind, outcome) → count`, printed at the end of
/// each generator (the table of `docs/reliability.md`).
type Tally = std::collections::BTreeMap<(String, String, &'static str), usize>;
static TALLY: std::sync::Mutex<Tally> = std::sync::Mutex::new(std::collections::BTreeMap::new());

fn outcome_class(out: &Outcome) -> &'static str {
    let Outcome::Err(e) = out else { return "Ok" };
    let rules: [(&str, &'static str); 11] = [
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
    rules.iter().find(|(needle, _)| e.contains(needle)).map_or("other error", |(_, c)| c)
}

fn tally(generator: &str, kind: String, out: &Outcome) {
    if let (Outcome::Err(e), "other error") = (out, outcome_class(out)) {
        println!("OTHER ERROR ({generator}, {kind}): {e}");
    }
    *TALLY.lock().unwrap().entry((generator.to_string(), kind, outcome_class(out))).or_insert(0) += 1;
}

fn print_tally(generator: &str) {
    for ((g, kind, outcome), n) in TALLY.lock().unwrap().iter().filter(|((g, ..), _)| g == generator) {
        println!("TALLY {g} | {kind} | {outcome} | {n}");
    }
}

/// Loads `dir/kitchen-complete.toml` on a thread under `catch_unwind`, then checks the result.
fn run_case(dir: &Path, what: &str) -> Result<Outcome, TestCaseError> {
    let path = dir.join("kitchen-complete.toml");
    let (tx, rx) = mpsc::channel();
    let p = path.clone();
    std::thread::Builder::new()
        .stack_size(8 << 20)
        .spawn(move || {
            let r = std::panic::catch_unwind(|| {
                let r = MosaudConfig::load(&p);
                if let Ok(c) = &r {
                    validate_all(c);
                }
                r.map_err(|e| e.to_string())
            });
            let _ = tx.send(r);
        })
        .unwrap();
    let r = rx
        .recv_timeout(CASE_TIME)
        .map_err(|_| TestCaseError::fail(format!("{what}: no answer after {CASE_TIME:?}")))?;
    let r = r.map_err(|p| {
        let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
        TestCaseError::fail(format!("{what}: the loader or a validator panicked: {}", msg.unwrap_or_default()))
    })?;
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

// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
enum Edit {
    Truncate(u32),
    Flip(u32, u8),
    Byte(u32, u8),
    Delete(u32, u8),
    Insert(u32, &'static str),
}

const FRAGMENTS: &[&str] = &[
    "[",
    "]",
    "]]",
    "[[",
    "\"",
    "'",
    "=",
    "= =",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "-0",
    "0x",
    "9223372036854775808",
    "\n[sac]\n",
    "\n[skills]\nhorizon = 0\n",
    "\nextends = \"base.toml\"\n",
    "\nextends = \"kitchen-complete.toml\"\n",
    "\u{0}",
    "\u{fffd}",
    "{",
    "}",
    ",",
    "\n",
    "#",
    "\"\"\"",
    "tau = nan\n",
    "\n[[planner.cem]]\n",
    "\\",
];

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<u32>().prop_map(Edit::Truncate),
        (any::<u32>(), 0u8..8).prop_map(|(a, b)| Edit::Flip(a, b)),
        (any::<u32>(), any::<u8>()).prop_map(|(a, b)| Edit::Byte(a, b)),
        (any::<u32>(), 1u8..40).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<u32>(), proptest::sample::select(FRAGMENTS)).prop_map(|(a, f)| Edit::Insert(a, f)),
    ]
}

fn at(f: u32, len: usize) -> usize {
    ((f as u64 * len.max(1) as u64) >> 32) as usize
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        if b.is_empty() {
            b.push(b' ');
        }
        match e {
            Edit::Truncate(f) => b.truncate(at(*f, b.len())),
            Edit::Flip(f, bit) => {
                let i = at(*f, b.len());
                b[i] ^= 1 << bit;
            }
            Edit::Byte(f, v) => {
                let i = at(*f, b.len());
                b[i] = *v;
            }
            Edit::Delete(f, n) => {
                let i = at(*f, b.len());
                let j = (i + *n as usize).min(b.len());
                b.drain(i..j);
            }
            Edit::Insert(f, s) => {
                let i = at(*f, b.len());
                b.splice(i..i, s.bytes());
            }
        }
    }
    b
}

#[test]
fn byte_edits_of_the_shipped_configs_end_in_ok_or_a_named_error() {
    let (base, child) = (shipped("base.toml"), shipped("kitchen-complete.toml"));
    let n = cases(600);
    let (ok, started) = (std::cell::Cell::new(0), Instant::now());
    runner(n, 21)
        .run(&(any::<bool>(), proptest::collection::vec(edit(), 1..4)), |(edit_base, edits)| {
            let dir = tempfile::tempdir().unwrap();
            if edit_base {
                write_pair(dir.path(), &apply(&base, &edits), &child);
            } else {
                write_pair(dir.path(), &base, &apply(&child, &edits));
            }
            let what = format!("{} edits {edits:?}", if edit_base { "base.toml" } else { "kitchen-complete.toml" });
            let out = run_case(dir.path(), &what)?;
            let kind = match &edits[0] {
                Edit::Insert(_, f) => format!("Insert {f:?}"),
                e => format!("{e:?}").split('(').next().unwrap_or_default().to_string(),
            };
            tally("bytes", kind, &out);
            if let Outcome::Ok = out {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    print_tally("bytes");
    println!("config byte edits: {n} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
enum KeyEdit {
    Remove,
    Rename,
    Replace(&'static str),
    Extends(u8),
}

const VALUES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "+nan",
    "0",
    "-1",
    "1",
    "9223372036854775807",
    "-9223372036854775808",
    "1e308",
    "-1e308",
    "0.0",
    "1e-320",
    "\"\"",
    "\"x\"",
    "true",
    "[]",
    "[[]]",
    "[1, \"a\"]",
    "{}",
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "[nan]",
    "[1e999]",
];

fn key_edit() -> impl Strategy<Value = KeyEdit> {
    prop_oneof![
        2 => Just(KeyEdit::Remove),
        1 => Just(KeyEdit::Rename),
        8 => proptest::sample::select(VALUES).prop_map(KeyEdit::Replace),
        1 => (0u8..8).prop_map(KeyEdit::Extends),
    ]
}

/// The dotted paths of the leaves of a table.
fn leaves(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(sub) => leaves(sub, &p, out),
            _ => out.push(p),
        }
    }
}

/// The table at `path` in `t`, created where missing (`None` where a value is in the way).
fn table_at<'a>(t: &'a mut toml::Table, path: &[&str]) -> Option<&'a mut toml::Table> {
    let mut cur = t;
    for p in path {
        cur = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new())).as_table_mut()?;
    }
    Some(cur)
}

/// Applies `edit` to the key `which` of the full config and returns the child's text: a
/// replaced or renamed key is written into the child (which overrides the base there), a
/// removed one is taken out of both files. Values TOML cannot parse (`[1e999]`) go in as text.
fn key_case(dir: &Path, child: &str, all: &[String], which: usize, edit: &KeyEdit) -> String {
    let key = &all[which % all.len()];
    let parts: Vec<&str> = key.split('.').collect();
    let (section, leaf) = parts.split_at(parts.len() - 1);
    let leaf = leaf[0];
    let mut text = child.to_string();
    let Ok(mut table) = toml::from_str::<toml::Table>(child) else { return text };
    let set = |table: &mut toml::Table, name: String, value: toml::Value| {
        if let Some(t) = table_at(table, section) {
            t.insert(name, value);
        }
    };
    match edit {
        KeyEdit::Remove => {
            let base_text = std::fs::read_to_string(dir.join("base.toml")).unwrap();
            if let Ok(mut base) = toml::from_str::<toml::Table>(&base_text) {
                if let Some(t) = table_at(&mut base, section) {
                    t.remove(leaf);
                }
                std::fs::write(dir.join("base.toml"), toml::to_string(&base).unwrap()).unwrap();
            }
            if let Some(t) = table_at(&mut table, section) {
                t.remove(leaf);
            }
            text = toml::to_string(&table).unwrap();
        }
        KeyEdit::Rename => {
            set(&mut table, format!("{leaf}_renamed"), toml::Value::Integer(1));
            text = toml::to_string(&table).unwrap();
        }
        KeyEdit::Replace(v) => match toml::from_str::<toml::Table>(&format!("v = {v}")) {
            Ok(mut one) => {
                set(&mut table, leaf.to_string(), one.remove("v").unwrap());
                text = toml::to_string(&table).unwrap();
            }
            Err(_) => text.push_str(&format!("\n[{}]\n{leaf} = {v}\n", section.join("."))),
        },
        KeyEdit::Extends(k) => {
            let target = match k {
                0 => "\"kitchen-complete.toml\"".to_string(),
                1 => {
                    std::fs::write(dir.join("base.toml"), "extends = \"kitchen-complete.toml\"\n").unwrap();
                    "\"base.toml\"".into()
                }
                2 => "\"missing.toml\"".into(),
                3 => {
                    std::fs::create_dir_all(dir.join("folder.toml")).unwrap();
                    "\"folder.toml\"".into()
                }
                4 => {
                    std::fs::write(dir.join("binary.toml"), [0u8, 159, 146, 150, 255, 0]).unwrap();
                    "\"binary.toml\"".into()
                }
                5 => "7".into(),
                6 => {
                    for i in 0..20 {
                        let next = if i == 19 { "base.toml".to_string() } else { format!("c{}.toml", i + 1) };
                        std::fs::write(dir.join(format!("c{i}.toml")), format!("extends = \"{next}\"\n")).unwrap();
                    }
                    "\"c0.toml\"".into()
                }
                _ => format!("\"{}\"", dir.join("base.toml").display()),
            };
            text = text.replace("extends = \"base.toml\"", &format!("extends = {target}"));
        }
    }
    text
}

#[test]
fn key_edits_end_in_ok_or_a_named_error() {
    let (base, child) = (shipped("base.toml"), shipped("kitchen-complete.toml"));
    let merged = toml::Table::try_from(MosaudConfig::default()).unwrap();
    let mut all = vec![];
    leaves(&merged, "", &mut all);
    let child_text = String::from_utf8(child.clone()).unwrap();
    let n = cases(600);
    let (ok, started) = (std::cell::Cell::new(0), Instant::now());
    runner(n, 22)
        .run(&proptest::collection::vec((any::<usize>(), key_edit()), 1..3), |edits| {
            let dir = tempfile::tempdir().unwrap();
            write_pair(dir.path(), &base, &child);
            let mut text = child_text.clone();
            for (which, e) in &edits {
                text = key_case(dir.path(), &text, &all, *which, e);
            }
            std::fs::write(dir.path().join("kitchen-complete.toml"), &text).unwrap();
            let what =
                format!("key edits {:?}", edits.iter().map(|(w, e)| (&all[w % all.len()], e)).collect::<Vec<_>>());
            let out = run_case(dir.path(), &what)?;
            let kind = match &edits[0].1 {
                KeyEdit::Replace(v) => format!("value {v}"),
                KeyEdit::Extends(k) => format!(
                    "extends {}",
                    [
                        "itself",
                        "a loop",
                        "a missing file",
                        "a folder",
                        "a binary file",
                        "a number",
                        "20 deep",
                        "an absolute path"
                    ][*k as usize]
                ),
                e => format!("{e:?}"),
            };
            tally("keys", kind, &out);
            if let Outcome::Ok = out {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    print_tally("keys");
    println!("config key edits: {n} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}

#[test]
fn deep_nesting_is_refused_without_overflowing_the_stack() {
    let base = shipped("base.toml");
    let mut n = 0;
    for depth in [100usize, 1_000, 10_000, 100_000] {
        for (open, close) in [("[", "]"), ("{ a = ", " }")] {
            let dir = tempfile::tempdir().unwrap();
            let text = format!("extends = \"base.toml\"\n[env]\nx = {}1{}\n", open.repeat(depth), close.repeat(depth));
            write_pair(dir.path(), &base, text.as_bytes());
            let what = format!("depth {depth} of {open}");
            match run_case(dir.path(), &what).unwrap_or_else(|e| panic!("{e}")) {
                Outcome::Err(e) => assert!(e.contains("kitchen-complete.toml"), "{what}: {e}"),
                Outcome::Ok => panic!("{what}: loaded"),
            }
            n += 1;
        }
    }
    println!("nesting: {n} cases");
}

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

/// Each line of `tests/corpus/expected.txt`: a config file (extending the shipped base), a tab,
/// a text the error must hold.
#[test]
fn corpus_cases_are_refused_with_their_error() {
    let base = shipped("base.toml");
    let list = std::fs::read_to_string(corpus().join("expected.txt")).unwrap();
    let mut n = 0;
    for line in list.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')) {
        let (file, needle) = line.split_once('\t').unwrap_or_else(|| panic!("bad line {line:?}"));
        let dir = tempfile::tempdir().unwrap();
        write_pair(dir.path(), &base, &std::fs::read(corpus().join(file)).unwrap());
        match run_case(dir.path(), file).unwrap_or_else(|e| panic!("{e}")) {
            Outcome::Err(e) => {
                assert!(e.contains(needle), "{file}: `{needle}` not in {e}");
                println!("{file}: {e}");
            }
            Outcome::Ok => panic!("{file}: loaded"),
        }
        n += 1;
    }
    assert!(n > 0, "the corpus is empty");
}
