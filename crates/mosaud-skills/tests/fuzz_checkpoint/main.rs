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
//! Every case runs on its own thread under `catch_unwind` with a time limit
//! (`mosaud_fuzz::isolated`), and its peak resident memory (libtorch allocates outside Rust's
//! allocator) is measured. It must end in `Ok` with exactly the weights that were saved, or in
//! an `Err` naming a file of the checkpoint folder; a panic, a hang or more than
//! [`CASE_MEMORY`] fails the test. The generators are in [`bytes`] (JSON and weights bytes),
//! [`fields`], [`tensors`] and [`huge`]; the kept regression cases in [`corpus`].

mod bytes;
mod corpus;
mod fields;
mod huge;
mod tensors;

use mosaud_core::checkpoint::sha256_file;
use mosaud_core::state::Checkpointable;
use mosaud_fuzz::memory::{peak_rss, reset_peak_rss};
use mosaud_fuzz::{CASE_TIME, Rule, Tally, isolated};
use mosaud_skills::checkpoint::{CheckpointMeta, META_FILE, write_checkpoint};
use mosaud_skills::{PretrainConfig, SkillVae, SkillsConfig, load_skill_model};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use serde_json::Value;
use std::path::PathBuf;
use std::sync::MutexGuard;
use tch::{Device, Tensor};

/// Peak resident memory one case may add (the model has a few thousand parameters).
const CASE_MEMORY: u64 = 256 << 20;

/// Shrinking iterations of a failing case (each loads a model).
const MAX_SHRINK_ITERS: u32 = 200;

/// The runner of a generator: `cases` cases, seeded with `salt`.
fn runner(cases: u32, salt: u64) -> proptest::test_runner::TestRunner {
    mosaud_fuzz::runner_with_shrink_iters(cases, salt, MAX_SHRINK_ITERS)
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
        inputs_fingerprint: Some("e".repeat(64)),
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

/// Starts a generator: alone (a case's peak memory is the process's), on one libtorch thread,
/// with the two valid checkpoints (without and with a weight average) and their parsed JSON.
fn start() -> (MutexGuard<'static, ()>, [Seed; 2], [Value; 2]) {
    let serial = mosaud_fuzz::serial();
    tch::set_num_threads(1);
    let seeds = [seed(false), seed(true)];
    let parsed = [&seeds[0], &seeds[1]].map(|s| serde_json::from_slice(&s.json).unwrap());
    (serial, seeds, parsed)
}

/// Writes the two files into a fresh folder and loads it on a thread, under `catch_unwind`.
fn run_case(json: &[u8], weights_file: &str, weights: &[u8], what: &str) -> Result<(Outcome, PathBuf), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(META_FILE), json).unwrap();
    std::fs::write(dir.path().join(weights_file), weights).unwrap();
    let p = dir.path().to_path_buf();
    let base = reset_peak_rss();
    let r = isolated(CASE_TIME, move || match load_skill_model(&p, Device::Cpu) {
        Ok((vae, meta)) => Outcome::Ok(
            vae.named_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect(),
            meta.pretrain.ema_decay,
        ),
        Err(e) => Outcome::Err(e.to_string()),
    });
    let used = peak_rss().saturating_sub(base);
    let out = r.map_err(|f| f.fail(what, "the loader"))?;
    prop_assert!(used <= CASE_MEMORY, "{what}: the load took {} MiB", used >> 20);
    let dir_name = dir.path().display().to_string();
    if let Outcome::Err(e) = &out {
        prop_assert!(e.contains(&dir_name), "{what}: the error names no file of the checkpoint: {e}");
    }
    Ok((out, dir.keep()))
}

/// The class of an error, by the first rule whose text its message holds.
const RULES: &[Rule] = &[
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

/// What each kind of case came to: `(generator, kind, outcome) → count`, printed at the end of
/// each generator (the table of `docs/reliability.md`).
static TALLY: Tally = Tally::new(RULES);

fn tally(generator: &str, kind: String, out: &Outcome) {
    let error = match out {
        Outcome::Ok(..) => None,
        Outcome::Err(e) => Some(e.as_str()),
    };
    TALLY.record(generator, kind, error);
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
