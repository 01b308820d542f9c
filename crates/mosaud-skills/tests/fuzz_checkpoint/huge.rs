//! A corrupt width in `checkpoint.json` (`skills.gru_hidden` = 2^20, `skill_dim` = 2^31,
//! `encoder_obs_hidden` = [2^30]) must be refused before the model it describes is built.

use crate::{Outcome, run_case, seed};
use serde_json::{Value, json};

/// A corrupt width in `checkpoint.json` must not build (allocate) the model it describes.
#[test]
fn a_huge_width_in_the_metadata_is_refused_before_the_model_is_built() {
    let _serial = mosaud_fuzz::serial();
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
