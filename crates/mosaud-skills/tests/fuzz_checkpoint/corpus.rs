//! The regression cases kept from the fuzzing (`tests/corpus/<case>/`, each once a bug: a
//! panic, an abort, a model of terabytes, or a wrong `Ok`), replayed and refused with their
//! error; `write_corpus` writes them.

use crate::tensors::{St, TensorEdit, rebuild};
use crate::{Seed, seed, with_sha};
use mosaud_fuzz::{CASE_TIME, corpus_expectations, isolated};
use mosaud_skills::checkpoint::META_FILE;
use mosaud_skills::load_skill_model;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use tch::Device;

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
    let _serial = mosaud_fuzz::serial();
    for (case, needle) in corpus_expectations(&corpus()) {
        let dir = corpus().join(&case);
        let d = dir.clone();
        let e = isolated(CASE_TIME, move || load_skill_model(&d, Device::Cpu).map(|_| ()).map_err(|e| e.to_string()))
            .unwrap_or_else(|f| panic!("{case}: the loader {f}"))
            .err()
            .unwrap_or_else(|| panic!("{case}: loaded"));
        assert!(e.contains(&needle) && e.contains(&dir.display().to_string()), "{case}: `{needle}` not in {e}");
        println!("{case}: {e}");
    }
}
