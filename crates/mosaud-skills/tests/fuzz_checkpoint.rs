//! Fuzzing the skill-checkpoint loader (`load_skill_model`: `checkpoint.json` through
//! `serde_json`, the weights through safetensors and libtorch) in the default `cargo test`.
//!
//! Four generators over a valid checkpoint of a tiny model (with and without a weight
//! average), 1,400 cases by default (`MOSAUD_FUZZ_CASES` scales them, `MOSAUD_FUZZ_SEED`
//! changes the fixed seed):
//!
//! - **json bytes**: `checkpoint.json` cut, bit-flipped, bytes overwritten, runs deleted and
//!   inserted;
//! - **json fields**: a key removed, added, or its value replaced by another type, a negative,
//!   huge (2^40, 2^63, u64::MAX, 1e308) or empty value; `weights_file` pointed outside the
//!   folder; the SHA-256 changed;
//! - **weights bytes**: the safetensors file cut and flipped (the SHA-256 in the JSON updated
//!   to match, so the parser is reached; in a tenth of the cases not);
//! - **weights tensors**: the file rebuilt with a tensor dropped, added, stored as f64 / f16 /
//!   i64 / bool / u8, reshaped, holding NaN or ±inf, the format-version tensor made a vector,
//!   a float or a newer version, and the header's length or byte ranges corrupted.
//!
//! Every case runs on its own thread under `catch_unwind` with a time limit, and its peak
//! resident memory (libtorch allocates outside Rust's allocator) is measured. It must end in
//! `Ok` with exactly the weights that were saved, or in an `Err` naming a file of the
//! checkpoint folder; a panic, a hang or more than [`CASE_MEMORY`] fails the test.

use mosaud_core::checkpoint::sha256_file;
use mosaud_core::state::Checkpointable;
use mosaud_skills::checkpoint::{CheckpointMeta, META_FILE, write_checkpoint};
use mosaud_skills::{PretrainConfig, SkillVae, SkillsConfig, load_skill_model};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, mpsc};
use std::time::{Duration, Instant};
use tch::{Device, Tensor};

/// Peak resident memory one case may add (the model has a few thousand parameters).
const CASE_MEMORY: u64 = 256 << 20;
const CASE_TIME: Duration = Duration::from_secs(30);

static SERIAL: Mutex<()> = Mutex::new(());

fn status_kb(key: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Resets the process's peak RSS (`VmHWM`) to its current RSS (Linux `clear_refs` 5).
fn reset_peak() -> u64 {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    status_kb("VmRSS:") << 10
}

fn peak() -> u64 {
    status_kb("VmHWM:") << 10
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
        max_shrink_iters: 200,
        ..Config::default()
    })
}

fn tiny() -> SkillsConfig {
    SkillsConfig {
        obs_dim: 30,
        action_dim: 9,
        skill_dim: 4,
        horizon: 2,
        encoder_obs_hidden: vec![8],
        gru_hidden: 4,
        gru_layers: 1,
        prior_hidden: vec![8],
        decoder_hidden: vec![8],
        ..SkillsConfig::default()
    }
}

/// A valid checkpoint folder's two files, and the weights a load must give.
struct Seed {
    json: Vec<u8>,
    weights: Vec<u8>,
    weights_file: String,
    /// The model's weights (`model.`) and the average (`ema.`), by parameter name.
    model: Vec<(String, Tensor)>,
    ema: Vec<(String, Tensor)>,
}

fn seed(with_ema: bool) -> Seed {
    tch::manual_seed(7);
    let vae = SkillVae::new(&tiny(), Device::Cpu);
    let avg = SkillVae::new(&tiny(), Device::Cpu);
    let dir = tempfile::tempdir().unwrap();
    let pretrain = PretrainConfig { ema_decay: if with_ema { 0.5 } else { 0.0 }, ..PretrainConfig::default() };
    let meta = CheckpointMeta {
        format: String::new(),
        step: 12,
        weights_file: String::new(),
        weights_sha256: String::new(),
        skills: tiny(),
        pretrain,
        dataset_fingerprint: "f".repeat(64),
        dataset_name: "kitchen-fuzz".into(),
    };
    let mut parts: Vec<(&str, &dyn Checkpointable)> = vec![("model.", &vae)];
    if with_ema {
        parts.push(("ema.", &avg));
    }
    write_checkpoint(dir.path(), &parts, meta).unwrap();
    let json = std::fs::read(dir.path().join(META_FILE)).unwrap();
    let v: Value = serde_json::from_slice(&json).unwrap();
    let weights_file = v["weights_file"].as_str().unwrap().to_string();
    let weights = std::fs::read(dir.path().join(&weights_file)).unwrap();
    let copy = |m: &SkillVae| m.named_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect();
    Seed { json, weights, weights_file, model: copy(&vae), ema: copy(&avg) }
}

/// What one load came to.
enum Outcome {
    Ok(Vec<(String, Tensor)>, f64),
    Err(String),
}

/// Writes the two files into a fresh folder and loads it on a thread, under `catch_unwind`.
fn run_case(json: &[u8], weights_file: &str, weights: &[u8], what: &str) -> Result<(Outcome, PathBuf), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(META_FILE), json).unwrap();
    std::fs::write(dir.path().join(weights_file), weights).unwrap();
    let p = dir.path().to_path_buf();
    let base = reset_peak();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(|| match load_skill_model(&p, Device::Cpu) {
            Ok((vae, meta)) => Outcome::Ok(
                vae.named_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect(),
                meta.pretrain.ema_decay,
            ),
            Err(e) => Outcome::Err(e.to_string()),
        });
        let _ = tx.send(r);
    });
    let r = rx
        .recv_timeout(CASE_TIME)
        .map_err(|_| TestCaseError::fail(format!("{what}: no answer after {CASE_TIME:?}")))?;
    let used = peak().saturating_sub(base);
    let out = r.map_err(|p| {
        let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
        TestCaseError::fail(format!("{what}: the loader panicked: {}", msg.unwrap_or_default()))
    })?;
    prop_assert!(used <= CASE_MEMORY, "{what}: the load took {} MiB", used >> 20);
    let dir_name = dir.path().display().to_string();
    if let Outcome::Err(e) = &out {
        prop_assert!(e.contains(&dir_name), "{what}: the error names no file of the checkpoint: {e}");
    }
    Ok((out, dir.keep()))
}

/// What each kind of case came to: `(generator, kind, outcome) → count`, printed at the end of
/// each generator (the table of `docs/reliability.md`).
type Tally = std::collections::BTreeMap<(String, String, &'static str), usize>;
static TALLY: Mutex<Tally> = Mutex::new(std::collections::BTreeMap::new());

fn outcome_class(out: &Outcome) -> &'static str {
    let Outcome::Err(e) = out else { return "Ok" };
    let rules: [(&str, &'static str); 15] = [
        ("not a file name inside", "weights_file outside the folder"),
        ("cannot read", "weights file missing"),
        ("not a skill checkpoint", "checkpoint.json not a skill checkpoint (serde_json)"),
        ("format `", "another format tag"),
        ("does not match the SHA-256", "weights do not match the SHA-256"),
        ("not a readable safetensors", "weights not readable safetensors"),
        ("cannot initialise f32", "head_init_scale too large"),
        ("must hold one integer", "format-version tensor not one integer"),
        ("format version", "newer format version"),
        ("is missing tensor", "tensor missing"),
        ("has shape", "tensor of another shape"),
        ("is stored as", "tensor not f32"),
        ("non-finite", "tensor not finite"),
        ("describe a model of", "parameter count differs from [skills]"),
        ("skills.", "[skills] invalid (validate)"),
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

fn variant(x: &impl std::fmt::Debug) -> String {
    format!("{x:?}").split(['(', ' ', '{']).next().unwrap_or_default().to_string()
}

/// `Ok` must hand on exactly the saved weights (the average when the run kept one); with
/// `values_may_differ` (the weights' bytes were edited and the SHA-256 updated to match: a
/// valid file with other numbers) the same tensors, finite, with any values.
fn check_values(out: &Outcome, seed: &Seed, what: &str, values_may_differ: bool) -> Result<bool, TestCaseError> {
    match out {
        Outcome::Ok(got, ema_decay) => {
            let want = if *ema_decay > 0.0 { &seed.ema } else { &seed.model };
            prop_assert_eq!(got.len(), want.len(), "{}", what);
            for ((n, t), (m, u)) in got.iter().zip(want) {
                prop_assert_eq!(n, m, "{}", what);
                prop_assert_eq!(t.size(), u.size(), "{}", what);
                prop_assert!(t.isfinite().all().int64_value(&[]) == 1, "{what}: Ok with a non-finite `{n}`");
                prop_assert!(values_may_differ || t.equal(u), "{what}: Ok, but `{n}` differs from the saved weights");
            }
            Ok(true)
        }
        Outcome::Err(_) => Ok(false),
    }
}

fn check(out: &Outcome, seed: &Seed, what: &str) -> Result<bool, TestCaseError> {
    check_values(out, seed, what, false)
}

/// The JSON with `weights_sha256` set to the SHA-256 of `weights`.
fn with_sha(json: &Value, weights: &[u8]) -> Vec<u8> {
    let tmp = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(tmp.path(), weights).unwrap();
    let mut v = json.clone();
    v["weights_sha256"] = Value::String(sha256_file(tmp.path()).unwrap());
    serde_json::to_vec_pretty(&v).unwrap()
}

// ---------------------------------------------------------------------------------------------
// Byte edits (shared by the JSON and weights generators).

#[derive(Debug, Clone)]
enum Edit {
    Truncate(u32),
    Flip(u32, u8),
    Byte(u32, u8),
    Word(u32, u64),
    Delete(u32, u8),
    Insert(u32, Vec<u8>),
}

fn edit() -> impl Strategy<Value = Edit> {
    let word = prop_oneof![Just(0u64), Just(u64::MAX), Just(1 << 40), Just(0x7fff_ffff), any::<u64>()];
    prop_oneof![
        any::<u32>().prop_map(Edit::Truncate),
        (any::<u32>(), 0u8..8).prop_map(|(a, b)| Edit::Flip(a, b)),
        (any::<u32>(), any::<u8>()).prop_map(|(a, b)| Edit::Byte(a, b)),
        (any::<u32>(), word).prop_map(|(a, w)| Edit::Word(a, w)),
        (any::<u32>(), 1u8..32).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<u32>(), proptest::collection::vec(any::<u8>(), 1..12)).prop_map(|(a, b)| Edit::Insert(a, b)),
    ]
}

/// A position: the first 256 bytes (headers) half of the time, anywhere else otherwise.
fn at(f: u32, len: usize) -> usize {
    let len = len.max(1);
    if f & 1 == 0 {
        ((f as usize) >> 1) % len.min(256)
    } else {
        ((((f as u64) >> 1) * len as u64) >> 31) as usize % len
    }
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        if b.is_empty() {
            break;
        }
        match e {
            Edit::Truncate(f) => b.truncate(((*f as u64 * b.len() as u64) >> 32) as usize),
            Edit::Flip(f, bit) => {
                let i = at(*f, b.len());
                b[i] ^= 1 << bit;
            }
            Edit::Byte(f, v) => {
                let i = at(*f, b.len());
                b[i] = *v;
            }
            Edit::Word(f, w) => {
                let i = at(*f, b.len());
                for (k, v) in w.to_le_bytes().into_iter().enumerate() {
                    if let Some(x) = b.get_mut(i + k) {
                        *x = v;
                    }
                }
            }
            Edit::Delete(f, n) => {
                let i = at(*f, b.len());
                let j = (i + *n as usize).min(b.len());
                b.drain(i..j);
            }
            Edit::Insert(f, bytes) => {
                let i = at(*f, b.len());
                b.splice(i..i, bytes.iter().copied());
            }
        }
    }
    b
}

#[test]
fn json_byte_edits_end_in_ok_or_a_named_error() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    tch::set_num_threads(1);
    let seeds = [seed(false), seed(true)];
    let n = cases(300);
    let started = Instant::now();
    runner(n, 11)
        .run(&(0..2usize, proptest::collection::vec(edit(), 1..4)), |(s, edits)| {
            let seed = &seeds[s];
            let json = apply(&seed.json, &edits);
            let what = format!("seed {s}, json edits {edits:?}");
            let (out, dir) = run_case(&json, &seed.weights_file, &seed.weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            tally("json bytes", variant(&edits[0]), &out);
            check(&out, seed, &what).map(|_| ())
        })
        .unwrap();
    print_tally("json bytes");
    println!("json byte edits: {n} cases in {:.1} s", started.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// JSON field edits.

#[derive(Debug, Clone)]
enum FieldEdit {
    Remove,
    Replace(Value),
    AddKey,
}

fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                prefix.push(k.clone());
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                prefix.push(i.to_string());
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    let mut cur = v;
    for p in path {
        cur = match cur {
            Value::Object(m) => m.get_mut(p)?,
            Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn field_edit() -> impl Strategy<Value = FieldEdit> {
    let value = prop_oneof![
        Just(Value::Null),
        Just(json!(true)),
        Just(json!("text")),
        Just(json!("")),
        Just(json!(-1)),
        Just(json!(0)),
        Just(json!(3)),
        Just(json!(1u64 << 40)),
        Just(json!(i64::MAX)),
        Just(json!(u64::MAX)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(0.5)),
        Just(json!([])),
        Just(json!([1, 2])),
        Just(json!({})),
        Just(json!("../weights.safetensors")),
        Just(json!("/etc/hostname")),
        Just(json!("a/b")),
        Just(json!("0".repeat(64))),
    ];
    prop_oneof![
        2 => Just(FieldEdit::Remove),
        6 => value.prop_map(FieldEdit::Replace),
        1 => Just(FieldEdit::AddKey),
    ]
}

fn short_value(v: &Value) -> String {
    let t = v.to_string();
    if t.len() > 24 { format!("{}…", &t[..24]) } else { t }
}

fn apply_field(json: &Value, which: usize, e: &FieldEdit) -> Value {
    let mut v = json.clone();
    let mut all = vec![];
    paths(&v, &mut vec![], &mut all);
    let path = &all[which % all.len()];
    let (parent, last) = path.split_at(path.len() - 1);
    match e {
        FieldEdit::Remove => match node(&mut v, parent) {
            Some(Value::Object(m)) => {
                m.remove(&last[0]);
            }
            Some(Value::Array(a)) => {
                let i: usize = last[0].parse().unwrap();
                if i < a.len() {
                    a.remove(i);
                }
            }
            _ => {}
        },
        FieldEdit::Replace(x) => {
            if let Some(n) = node(&mut v, path) {
                *n = x.clone();
            }
        }
        FieldEdit::AddKey => {
            if let Some(Value::Object(m)) = node(&mut v, parent) {
                m.insert("unexpected_key".into(), json!(1));
            }
        }
    }
    v
}

#[test]
fn json_field_edits_end_in_ok_or_a_named_error() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    tch::set_num_threads(1);
    let seeds = [seed(false), seed(true)];
    let parsed: Vec<Value> = seeds.iter().map(|s| serde_json::from_slice(&s.json).unwrap()).collect();
    let n = cases(400);
    let started = Instant::now();
    let ok = std::cell::Cell::new(0);
    runner(n, 12)
        .run(&(0..2usize, proptest::collection::vec((any::<usize>(), field_edit()), 1..3)), |(s, edits)| {
            let seed = &seeds[s];
            let mut v = parsed[s].clone();
            for (which, e) in &edits {
                v = apply_field(&v, *which, e);
            }
            let json = serde_json::to_vec_pretty(&v).unwrap();
            let what = format!("seed {s}, field edits {edits:?}");
            let (out, dir) = run_case(&json, &seed.weights_file, &seed.weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            let kind = match &edits[0].1 {
                FieldEdit::Replace(x) => format!("Replace with {}", short_value(x)),
                e => variant(e),
            };
            tally("json fields", kind, &out);
            if check(&out, seed, &what)? {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    print_tally("json fields");
    println!("json field edits: {n} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// Weights bytes.

#[test]
fn weights_byte_edits_end_in_ok_or_a_named_error() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    tch::set_num_threads(1);
    let seeds = [seed(false), seed(true)];
    let parsed: Vec<Value> = seeds.iter().map(|s| serde_json::from_slice(&s.json).unwrap()).collect();
    let n = cases(300);
    let started = Instant::now();
    let ok = std::cell::Cell::new(0);
    runner(n, 13)
        .run(&(0..2usize, proptest::collection::vec(edit(), 1..4), proptest::bool::weighted(0.9)), |(s, edits, sha)| {
            let seed = &seeds[s];
            let weights = apply(&seed.weights, &edits);
            let json = if sha { with_sha(&parsed[s], &weights) } else { seed.json.clone() };
            let what = format!("seed {s}, weights edits {edits:?}, sha updated {sha}");
            let (out, dir) = run_case(&json, &seed.weights_file, &weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            let sha_note = if sha { "SHA-256 updated" } else { "SHA-256 kept" };
            tally("weights bytes", format!("{} ({sha_note})", variant(&edits[0])), &out);
            if check_values(&out, seed, &what, true)? {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    print_tally("weights bytes");
    println!("weights byte edits: {n} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// Weights rebuilt tensor by tensor.

/// A safetensors file as its parts: the header's tensors (name, dtype, shape, bytes).
#[derive(Clone)]
struct St {
    tensors: Vec<(String, String, Vec<u64>, Vec<u8>)>,
}

impl St {
    fn parse(bytes: &[u8]) -> Self {
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
        let data = &bytes[8 + n..];
        let mut tensors = vec![];
        for (name, info) in header.as_object().unwrap() {
            if name == "__metadata__" {
                continue;
            }
            let off: Vec<usize> =
                info["data_offsets"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect();
            let shape = info["shape"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
            tensors.push((
                name.clone(),
                info["dtype"].as_str().unwrap().to_string(),
                shape,
                data[off[0]..off[1]].to_vec(),
            ));
        }
        Self { tensors }
    }

    /// Serialises, with `header_edit` applied to the header JSON and `len_edit` to its length.
    fn bytes(&self, header_edit: Option<&dyn Fn(&mut Value)>, len_edit: Option<u64>) -> Vec<u8> {
        let mut header = serde_json::Map::new();
        let mut data = vec![];
        for (name, dtype, shape, bytes) in &self.tensors {
            let start = data.len();
            data.extend_from_slice(bytes);
            header.insert(name.clone(), json!({"dtype": dtype, "shape": shape, "data_offsets": [start, data.len()]}));
        }
        let mut h = Value::Object(header);
        if let Some(f) = header_edit {
            f(&mut h);
        }
        let text = serde_json::to_vec(&h).unwrap();
        let mut out = len_edit.unwrap_or(text.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(&text);
        out.extend_from_slice(&data);
        out
    }
}

#[derive(Debug, Clone)]
enum TensorEdit {
    Drop(usize),
    Extra,
    Dtype(usize, &'static str),
    Reshape(usize, u8),
    Poison(usize, usize, u8),
    Version(u8),
    HeaderLen(u64),
    Offsets(usize, u64),
    UnknownDtype(usize),
}

fn tensor_edit() -> impl Strategy<Value = TensorEdit> {
    prop_oneof![
        any::<usize>().prop_map(TensorEdit::Drop),
        Just(TensorEdit::Extra),
        (any::<usize>(), proptest::sample::select(&["F64", "F16", "BF16", "I64", "I32", "BOOL", "U8"][..]))
            .prop_map(|(i, d)| TensorEdit::Dtype(i, d)),
        (any::<usize>(), 0u8..4).prop_map(|(i, k)| TensorEdit::Reshape(i, k)),
        (any::<usize>(), any::<usize>(), 0u8..3).prop_map(|(i, j, k)| TensorEdit::Poison(i, j, k)),
        (0u8..5).prop_map(TensorEdit::Version),
        prop_oneof![Just(0u64), Just(7), Just(u64::MAX), Just(100_000_001), Just(1 << 40)]
            .prop_map(TensorEdit::HeaderLen),
        (any::<usize>(), prop_oneof![Just(u64::MAX), Just(1 << 40), Just(3)])
            .prop_map(|(i, o)| TensorEdit::Offsets(i, o)),
        any::<usize>().prop_map(TensorEdit::UnknownDtype),
    ]
}

/// Converts f32 bytes to another dtype (values kept where the dtype can hold them).
fn convert(bytes: &[u8], dtype: &str) -> Vec<u8> {
    let vals: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    let t = Tensor::from_slice(&vals);
    let kind = match dtype {
        "F64" => tch::Kind::Double,
        "F16" => tch::Kind::Half,
        "BF16" => tch::Kind::BFloat16,
        "I64" => tch::Kind::Int64,
        "I32" => tch::Kind::Int,
        "BOOL" => tch::Kind::Bool,
        _ => tch::Kind::Uint8,
    };
    let t = t.to_kind(kind);
    let mut out = vec![0u8; t.numel() * kind.elt_size_in_bytes()];
    t.copy_data_u8(&mut out, t.numel());
    out
}

/// An edit of the safetensors header JSON.
type HeaderEdit = Box<dyn Fn(&mut Value)>;

/// The edited file, its tensors after the edits, and whether its header was corrupted.
fn rebuild(st: &St, edits: &[TensorEdit]) -> (Vec<u8>, St, bool) {
    let mut st = st.clone();
    let mut header_edit: Option<HeaderEdit> = None;
    let mut len_edit = None;
    let pick = |i: usize, st: &St| i % st.tensors.len().max(1);
    for e in edits {
        if st.tensors.is_empty() {
            break;
        }
        match e {
            TensorEdit::Drop(i) => {
                let i = pick(*i, &st);
                st.tensors.remove(i);
            }
            TensorEdit::Extra => st.tensors.push(("model.extra.weight".into(), "F32".into(), vec![2], vec![0; 8])),
            TensorEdit::Dtype(i, d) => {
                let i = pick(*i, &st);
                if st.tensors[i].1 == "F32" {
                    st.tensors[i].3 = convert(&st.tensors[i].3, d);
                    st.tensors[i].1 = d.to_string();
                }
            }
            TensorEdit::Reshape(i, k) => {
                let i = pick(*i, &st);
                let t = &mut st.tensors[i];
                let n: u64 = t.2.iter().product();
                t.2 = match k {
                    0 => vec![n],
                    1 => t.2.iter().rev().copied().collect(),
                    2 => t.2.iter().copied().chain([1]).collect(),
                    _ => vec![1, n],
                };
            }
            TensorEdit::Poison(i, j, k) => {
                let i = pick(*i, &st);
                let t = &mut st.tensors[i];
                if t.1 == "F32" && t.3.len() >= 4 {
                    let at = (j % (t.3.len() / 4)) * 4;
                    let v = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][*k as usize];
                    t.3[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            TensorEdit::Version(k) => {
                st.tensors.retain(|t| t.0 != "__format_version__");
                let (dtype, shape, bytes): (&str, Vec<u64>, Vec<u8>) = match k {
                    0 => ("I64", vec![3], [1i64, 1, 1].iter().flat_map(|x| x.to_le_bytes()).collect()),
                    1 => ("I64", vec![0], vec![]),
                    2 => ("F32", vec![], 1f32.to_le_bytes().to_vec()),
                    3 => ("I64", vec![], 2i64.to_le_bytes().to_vec()),
                    _ => ("BOOL", vec![], vec![1]),
                };
                st.tensors.push(("__format_version__".into(), dtype.into(), shape, bytes));
            }
            TensorEdit::HeaderLen(n) => len_edit = Some(*n),
            TensorEdit::Offsets(i, o) => {
                let name = st.tensors[pick(*i, &st)].0.clone();
                let o = *o;
                header_edit = Some(Box::new(move |h: &mut Value| {
                    if let Some(end) =
                        h.get_mut(&name).and_then(|t| t.get_mut("data_offsets")).and_then(|d| d.get_mut(1))
                    {
                        *end = json!(o);
                    }
                }));
            }
            TensorEdit::UnknownDtype(i) => {
                let name = st.tensors[pick(*i, &st)].0.clone();
                header_edit = Some(Box::new(move |h: &mut Value| {
                    if let Some(t) = h.get_mut(&name) {
                        t["dtype"] = json!("F8_E9M9");
                    }
                }));
            }
        }
    }
    let bytes = st.bytes(header_edit.as_deref(), len_edit);
    // A header edit whose tensor was dropped afterwards left the header as it was.
    let corrupt = len_edit.is_some() || (header_edit.is_some() && bytes != st.bytes(None, None));
    (bytes, st, corrupt)
}

/// Whether the edited tensors must be refused: a corrupt header, a format-version tensor that
/// is not one integer ≤ 1, or a tensor the model loads that is missing, not f32 or not finite.
fn must_refuse(seed: &St, edited: &St, corrupt: bool, prefix: &str) -> bool {
    if corrupt {
        return true;
    }
    let version_ok = |t: &(String, String, Vec<u64>, Vec<u8>)| {
        t.1 == "I64" && t.2.iter().product::<u64>() == 1 && i64::from_le_bytes(t.3[..8].try_into().unwrap()) <= 1
    };
    if edited.tensors.iter().any(|t| t.0 == "__format_version__" && !version_ok(t)) {
        return true;
    }
    seed.tensors.iter().filter(|t| t.0.starts_with(prefix)).any(|want| {
        match edited.tensors.iter().find(|t| t.0 == want.0) {
            None => true,
            Some(t) => {
                t.1 != "F32" || t.3.chunks_exact(4).any(|c| !f32::from_le_bytes(c.try_into().unwrap()).is_finite())
            }
        }
    })
}

#[test]
fn weights_tensor_edits_end_in_ok_or_a_named_error() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    tch::set_num_threads(1);
    let seeds = [seed(false), seed(true)];
    let parsed: Vec<Value> = seeds.iter().map(|s| serde_json::from_slice(&s.json).unwrap()).collect();
    let files: Vec<St> = seeds.iter().map(|s| St::parse(&s.weights)).collect();
    // Rebuilding without an edit gives a valid file.
    for (s, st) in files.iter().enumerate() {
        let w = st.bytes(None, None);
        let (out, dir) = run_case(&with_sha(&parsed[s], &w), &seeds[s].weights_file, &w, "unedited").unwrap();
        let _ = std::fs::remove_dir_all(dir);
        assert!(check(&out, &seeds[s], "unedited").unwrap(), "the rebuilt seed {s} must load");
    }
    let n = cases(400);
    let started = Instant::now();
    let (ok, refused) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    runner(n, 14)
        .run(&(0..2usize, proptest::collection::vec(tensor_edit(), 1..3)), |(s, edits)| {
            let seed = &seeds[s];
            let (weights, edited, corrupt) = rebuild(&files[s], &edits);
            let json = with_sha(&parsed[s], &weights);
            let what = format!("seed {s}, tensor edits {edits:?}");
            let (out, dir) = run_case(&json, &seed.weights_file, &weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            let kind = match &edits[0] {
                TensorEdit::Dtype(_, d) => format!("Dtype {d}"),
                TensorEdit::Version(k) => {
                    format!("Version {}", ["[1, 1, 1]", "empty", "f32", "2", "bool"][*k as usize])
                }
                e => variant(e),
            };
            tally("weights tensors", kind, &out);
            let loaded = check(&out, seed, &what)?;
            let prefix = if s == 1 { "ema." } else { "model." };
            if must_refuse(&files[s], &edited, corrupt, prefix) {
                refused.set(refused.get() + 1);
                prop_assert!(!loaded, "{what}: loaded, but the file must be refused");
            }
            if loaded {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    print_tally("weights tensors");
    println!(
        "weights tensor edits: {n} cases, {} Ok, {} that must be refused, in {:.1} s",
        ok.get(),
        refused.get(),
        started.elapsed().as_secs_f64()
    );
}

/// A corrupt width in `checkpoint.json` must not build (allocate) the model it describes.
#[test]
fn a_huge_width_in_the_metadata_is_refused_before_the_model_is_built() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let s = seed(false);
    for (key, value) in [
        ("gru_hidden", json!(1u64 << 20)),
        ("skill_dim", json!(1u64 << 31)),
        ("encoder_obs_hidden", json!([1u64 << 30])),
    ] {
        let mut v: Value = serde_json::from_slice(&s.json).unwrap();
        v["skills"][key] = value.clone();
        let json = serde_json::to_vec_pretty(&v).unwrap();
        let what = format!("skills.{key} = {value}");
        let (out, dir) = run_case(&json, &s.weights_file, &s.weights, &what).unwrap_or_else(|e| panic!("{e}"));
        let _ = std::fs::remove_dir_all(dir);
        match out {
            Outcome::Err(e) => assert!(e.contains("parameters") && e.contains("describe a model"), "{what}: {e}"),
            Outcome::Ok(..) => panic!("{what}: loaded"),
        }
    }
}

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

/// The regression cases kept from the fuzzing (each once a bug: a panic, an abort, a model of
/// terabytes, or a wrong `Ok`): `(folder, what was done to the valid checkpoint)`.
fn corpus_cases(s: &Seed) -> Vec<(&'static str, Vec<u8>, Vec<u8>)> {
    let v: Value = serde_json::from_slice(&s.json).unwrap();
    let st = St::parse(&s.weights);
    let json_with = |key: &str, value: Value| {
        let mut v = v.clone();
        v["skills"][key] = value;
        serde_json::to_vec_pretty(&v).unwrap()
    };
    let weights_with = |edit: TensorEdit| rebuild(&st, &[edit]).0;
    let first_model = st.tensors.iter().position(|t| t.0.starts_with("model.")).unwrap();
    let mut outside = v.clone();
    outside["weights_file"] = json!(format!("../{}", s.weights_file));
    let bool_w = weights_with(TensorEdit::Dtype(first_model, "BOOL"));
    let nan_w = weights_with(TensorEdit::Poison(first_model, 0, 0));
    let version_w = weights_with(TensorEdit::Version(0));
    vec![
        ("gru_layers_2e40", json_with("gru_layers", json!(1u64 << 40)), s.weights.clone()),
        ("gru_hidden_2e20", json_with("gru_hidden", json!(1u64 << 20)), s.weights.clone()),
        ("version_vector", with_sha(&v, &version_w), version_w),
        ("bool_weights", with_sha(&v, &bool_w), bool_w),
        ("nan_weight", with_sha(&v, &nan_w), nan_w),
        ("weights_outside", serde_json::to_vec_pretty(&outside).unwrap(), s.weights.clone()),
        ("head_init_scale_1e308", json_with("head_init_scale", json!(1e308)), s.weights.clone()),
    ]
}

/// Writes `tests/corpus/<case>/` (run by hand: `cargo test -p mosaud-skills --test
/// fuzz_checkpoint -- --ignored write_corpus`).
#[test]
#[ignore]
fn write_corpus() {
    let s = seed(false);
    for (name, json, weights) in corpus_cases(&s) {
        let dir = corpus().join(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(META_FILE), json).unwrap();
        std::fs::write(dir.join(&s.weights_file), weights).unwrap();
    }
}

/// Each line of `tests/corpus/expected.txt`: a case folder, a tab, a text the error must hold.
#[test]
fn corpus_cases_are_refused_with_their_error() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let list = std::fs::read_to_string(corpus().join("expected.txt")).unwrap();
    let mut n = 0;
    for line in list.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')) {
        let (case, needle) = line.split_once('\t').unwrap_or_else(|| panic!("bad line {line:?}"));
        let dir = corpus().join(case);
        let (tx, rx) = mpsc::channel();
        let d = dir.clone();
        std::thread::spawn(move || {
            let _ = tx.send(std::panic::catch_unwind(|| {
                load_skill_model(&d, Device::Cpu).map(|_| ()).map_err(|e| e.to_string())
            }));
        });
        let r = rx.recv_timeout(CASE_TIME).unwrap_or_else(|_| panic!("{case}: no answer"));
        let e = r
            .unwrap_or_else(|_| panic!("{case}: the loader panicked"))
            .err()
            .unwrap_or_else(|| panic!("{case}: loaded"));
        assert!(e.contains(needle) && e.contains(&dir.display().to_string()), "{case}: `{needle}` not in {e}");
        println!("{case}: {e}");
        n += 1;
    }
    assert!(n > 0, "the corpus is empty");
}
