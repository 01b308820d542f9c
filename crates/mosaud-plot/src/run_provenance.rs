//! Which skill pretraining a run used, by content: the SHA-256 of the skill checkpoint's
//! weights that `mosaud train` records in its checkpoint (`provenance` in
//! `checkpoint/checkpoint.json`). A record keeps it as `provenance.json` beside the curve,
//! since the checkpoint stays behind. Two runs with the same `pretrain.out_dir` but other
//! weights used a pretraining that ran again (after a lost machine, or on other threads).

use std::path::Path;

/// The record's copy of a run's provenance, in the run folder.
pub const PROVENANCE_FILE: &str = "provenance.json";
/// Where `mosaud train` keeps it, relative to the run folder.
const CHECKPOINT_JSON: &str = "checkpoint/checkpoint.json";

/// The bytes of `provenance.json` for the run in `dir`: the `provenance` object of its
/// checkpoint, or the `provenance.json` it already holds (a run adopted from a record).
/// `Ok(None)` when it has neither; an error names the file that cannot be read.
pub fn provenance_json(dir: &Path) -> Result<Option<Vec<u8>>, String> {
    let checkpoint = dir.join(CHECKPOINT_JSON);
    if checkpoint.is_file() {
        let value = read_json(&checkpoint)?;
        let Some(p) = value.get("provenance") else { return Ok(None) };
        let text = serde_json::to_string_pretty(p).expect("a JSON value serializes");
        return Ok(Some(format!("{text}\n").into_bytes()));
    }
    let own = dir.join(PROVENANCE_FILE);
    if own.is_file() {
        return std::fs::read(&own).map(Some).map_err(|e| format!("cannot read {}: {e}", own.display()));
    }
    Ok(None)
}

/// The skill weights' SHA-256 (hex) that the run in `dir` used, from [`provenance_json`]'s
/// sources; `Ok(None)` when neither is there.
pub fn skills_weights_sha256(dir: &Path) -> Result<Option<String>, String> {
    let Some(bytes) = provenance_json(dir)? else { return Ok(None) };
    let value: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| format!("the provenance of {} is not JSON: {e}", dir.display()))?;
    match value.get("skills_weights_sha256") {
        Some(serde_json::Value::String(s)) => Ok(Some(s.clone())),
        _ => Err(format!("the provenance of {} has no `skills_weights_sha256` string", dir.display())),
    }
}

fn read_json(path: &Path) -> Result<serde_json::Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_checkpoint_comes_first_then_the_records_copy() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(skills_weights_sha256(dir.path()).unwrap(), None);
        std::fs::write(dir.path().join(PROVENANCE_FILE), r#"{"skills_weights_sha256":"aa"}"#).unwrap();
        assert_eq!(skills_weights_sha256(dir.path()).unwrap().as_deref(), Some("aa"));
        std::fs::create_dir_all(dir.path().join("checkpoint")).unwrap();
        let ckpt = r#"{"env_step":8,"provenance":{"skills_weights_sha256":"bb","dataset_fingerprint":"cc"}}"#;
        std::fs::write(dir.path().join(CHECKPOINT_JSON), ckpt).unwrap();
        assert_eq!(skills_weights_sha256(dir.path()).unwrap().as_deref(), Some("bb"));
        let copied: serde_json::Value = serde_json::from_slice(&provenance_json(dir.path()).unwrap().unwrap()).unwrap();
        assert_eq!(copied, serde_json::json!({"skills_weights_sha256": "bb", "dataset_fingerprint": "cc"}));

        std::fs::write(dir.path().join(CHECKPOINT_JSON), "{").unwrap();
        assert!(skills_weights_sha256(dir.path()).unwrap_err().contains("checkpoint.json is not JSON"));
        std::fs::write(dir.path().join(CHECKPOINT_JSON), r#"{"provenance":{"skills_weights_sha256":1}}"#).unwrap();
        assert!(skills_weights_sha256(dir.path()).unwrap_err().contains("skills_weights_sha256"));
    }
}
