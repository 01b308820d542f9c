//! The pretrained dynamics checkpoint: a folder with
//! - `dynamics-<adam steps>.safetensors`: `model.dynamics.l{i}.*` (weights) and
//!   `model.adam.*` (optimiser state) with the state format version ([`mosaud_core::state`]);
//! - `dynamics.json`: [`DynamicsCheckpointMeta`], naming the tensor file and its SHA-256 and
//!   the fingerprint of the skill checkpoint whose labels D was trained on.
//!
//! Both are written atomically (`<name>.partial.<pid>.<n>` in the same folder, fsync, rename:
//! [`mosaud_core::atomic`]); the JSON goes last and is the commit point, so an interruption
//! leaves the previous checkpoint readable, and only then is the older tensor file removed.
//! A checkpoint only fits the skills whose labels trained it: loading it against another
//! skill fingerprint is an error, as are a truncated or replaced tensor file (SHA-256) and a
//! truncated JSON.

use crate::config::DynamicsConfig;
use crate::model::ResidualDynamics;
use crate::offline::OfflineReport;
use mosaud_core::CheckpointError;
use mosaud_core::atomic::{atomic_write, remove_superseded};
use mosaud_core::checkpoint::sha256_file;
use mosaud_core::state::{Checkpointable, StateReader, write_state};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::Device;

/// Version tag of the layout above.
pub const FORMAT: &str = "mosaud-dynamics/1";
/// Name of the metadata file inside a checkpoint folder.
pub const META_FILE: &str = "dynamics.json";
/// Prefix of the model's tensors inside the tensor file.
const PREFIX: &str = "model.";

/// What `dynamics.json` holds. Its f64s are for reading (serde_json may round their last bit);
/// the state itself is in the tensor file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsCheckpointMeta {
    pub format: String,
    /// Adam steps of the saved state (the best step of pretraining).
    pub adam_steps: u64,
    /// Adam steps the pretraining run took (≥ `adam_steps` when it went past its best).
    pub steps_run: usize,
    pub best_step: usize,
    pub best_val_mse: f64,
    pub initial_val_mse: f64,
    pub copy_baseline_mse: f64,
    /// Fingerprint (weights SHA-256) of the skill checkpoint whose labels were used.
    pub skills_fingerprint: String,
    /// File name of the tensors, inside the folder.
    pub weights_file: String,
    /// Hex SHA-256 of the tensor file.
    pub weights_sha256: String,
    /// The model's configuration (the architecture a load rebuilds).
    pub config: DynamicsConfig,
}

/// Errors of checkpoint reading and writing; all name the file.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsCheckpointError {
    #[error(transparent)]
    Io(#[from] CheckpointError),
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error("{path}: no dynamics checkpoint here; run `mosaud dynamics pretrain` first")]
    Missing { path: PathBuf },
    #[error(
        "{path}: the dynamics model was trained on the labels of skill checkpoint {}, but the skills in use are {}; re-run `mosaud dynamics pretrain` to train it on the current skills",
        short(.found),
        short(.expected)
    )]
    Fingerprint { path: PathBuf, found: String, expected: String },
}

fn short(fp: &str) -> &str {
    fp.get(..12).unwrap_or(fp)
}

/// Writes `model` (its current state: after [`crate::pretrain_offline`], the best one) and
/// the report's numbers into `dir`, tied to `skills_fingerprint`. Returns the metadata.
pub fn save_checkpoint(
    dir: &Path,
    model: &ResidualDynamics,
    report: &OfflineReport,
    skills_fingerprint: &str,
) -> Result<DynamicsCheckpointMeta, DynamicsCheckpointError> {
    let file = format!("dynamics-{:010}.safetensors", model.step_count());
    let path = dir.join(&file);
    write_state(&path, &[(PREFIX, model)], Vec::new())?;
    let meta = DynamicsCheckpointMeta {
        format: FORMAT.into(),
        adam_steps: model.step_count(),
        steps_run: report.steps,
        best_step: report.best_step,
        best_val_mse: report.best_val_mse,
        initial_val_mse: report.initial_val_mse,
        copy_baseline_mse: report.copy_baseline_mse,
        skills_fingerprint: skills_fingerprint.to_string(),
        weights_file: file.clone(),
        weights_sha256: sha256_file(&path)?,
        config: model.config().clone(),
    };
    let json = serde_json::to_vec_pretty(&meta).expect("metadata serialises");
    atomic_write(&dir.join(META_FILE), &json)?;
    // Only now is an older tensor file unreferenced.
    remove_superseded(dir, "dynamics-", ".safetensors", &file);
    Ok(meta)
}

/// Reads and checks `dir/dynamics.json`: format, skill fingerprint, config.
pub fn read_meta(dir: &Path, expected_fingerprint: &str) -> Result<DynamicsCheckpointMeta, DynamicsCheckpointError> {
    let path = dir.join(META_FILE);
    if !path.exists() {
        return Err(DynamicsCheckpointError::Missing { path });
    }
    let invalid = |detail: String| DynamicsCheckpointError::Invalid { path: path.clone(), detail };
    let bytes = std::fs::read(&path).map_err(|source| CheckpointError::Read { path: path.clone(), reason: source })?;
    let meta: DynamicsCheckpointMeta = serde_json::from_slice(&bytes).map_err(|e| {
        invalid(format!("not a dynamics checkpoint ({e}); it may be truncated: re-run `mosaud dynamics pretrain`"))
    })?;
    if meta.format != FORMAT {
        return Err(invalid(format!("format `{}`, this build reads `{FORMAT}`", meta.format)));
    }
    if meta.skills_fingerprint != expected_fingerprint {
        return Err(DynamicsCheckpointError::Fingerprint {
            path,
            found: meta.skills_fingerprint,
            expected: expected_fingerprint.to_string(),
        });
    }
    meta.config.validate().map_err(|e| invalid(e.to_string()))?;
    Ok(meta)
}

/// Loads the checkpoint of `dir` into `model` (whose architecture must match: a mismatch
/// names the tensor), after checking the skill fingerprint and the tensor file's SHA-256.
/// On error the model is unchanged.
pub fn load_checkpoint_into(
    dir: &Path,
    expected_fingerprint: &str,
    model: &mut ResidualDynamics,
) -> Result<DynamicsCheckpointMeta, DynamicsCheckpointError> {
    let meta = read_meta(dir, expected_fingerprint)?;
    let path = dir.join(&meta.weights_file);
    if sha256_file(&path)? != meta.weights_sha256 {
        return Err(DynamicsCheckpointError::Invalid {
            path,
            detail: format!(
                "content does not match the SHA-256 in {META_FILE} (truncated or replaced): re-run `mosaud dynamics pretrain`"
            ),
        });
    }
    let mut reader = StateReader::open(&path)?;
    reader.scoped(PREFIX, |r| model.load_state(r))?;
    Ok(meta)
}

/// A model rebuilt from the checkpoint's own config on `device`, with its state.
pub fn load_checkpoint(
    dir: &Path,
    expected_fingerprint: &str,
    device: Device,
) -> Result<(ResidualDynamics, DynamicsCheckpointMeta), DynamicsCheckpointError> {
    let meta = read_meta(dir, expected_fingerprint)?;
    let mut model = ResidualDynamics::new(&meta.config, device)
        .map_err(|e| DynamicsCheckpointError::Invalid { path: dir.join(META_FILE), detail: e.to_string() })?;
    let meta = load_checkpoint_into(dir, expected_fingerprint, &mut model)?;
    Ok((model, meta))
}
