//! The pretraining checkpoint: weights and optimiser state in safetensors, metadata in JSON.
//!
//! Layout of a checkpoint folder:
//! - `weights-<step>.safetensors`: `model.<param>` (the VAE), `adam.m.<param>`,
//!   `adam.v.<param>`, `adam.step`, with `pretrain.ema_decay > 0` the weight average
//!   `ema.<param>`, and the state format version ([`mosaud_core::state`]);
//! - `checkpoint.json`: [`CheckpointMeta`], naming the weights file and its SHA-256.
//!
//! Both are written atomically ([`mosaud_core::atomic`]); the JSON goes last and is the
//! commit point, so an interruption at any moment leaves the previous checkpoint readable.
//! Older weight files are removed after the JSON is in place.

use crate::config::{PretrainConfig, SkillsConfig};
use crate::vae::SkillVae;
use mosaud_core::CheckpointError;
use mosaud_core::atomic::atomic_write;
use mosaud_core::checkpoint::sha256_file;
use mosaud_core::state::{Checkpointable, StateReader, write_state};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::Device;

/// Version tag of the layout above.
pub const FORMAT: &str = "mosaud-skills/1";
/// Name of the metadata file inside a checkpoint folder.
pub const META_FILE: &str = "checkpoint.json";

/// What `checkpoint.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    pub format: String,
    /// Adam steps done.
    pub step: u64,
    /// File name of the weights, inside the folder.
    pub weights_file: String,
    /// Hex SHA-256 of the weights file: the checkpoint's fingerprint (label caches key on it).
    pub weights_sha256: String,
    pub skills: SkillsConfig,
    pub pretrain: PretrainConfig,
    /// [`crate::fingerprint::dataset_fingerprint`] of the training data.
    pub dataset_fingerprint: String,
    pub dataset_name: String,
}

/// Errors of checkpoint reading; all name the folder or file.
#[derive(Debug, thiserror::Error)]
pub enum SkillCheckpointError {
    #[error(transparent)]
    Io(#[from] CheckpointError),
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
}

/// Writes the components' state (`("model.", vae)` first, then e.g. the optimiser) and then
/// the metadata.
pub fn write_checkpoint(
    dir: &Path,
    components: &[(&str, &dyn Checkpointable)],
    mut meta: CheckpointMeta,
) -> Result<(), SkillCheckpointError> {
    let file = format!("weights-{:010}.safetensors", meta.step);
    let path = dir.join(&file);
    write_state(&path, components, Vec::new())?;
    meta.format = FORMAT.into();
    meta.weights_file = file.clone();
    meta.weights_sha256 = sha256_file(&path)?;
    let json = serde_json::to_vec_pretty(&meta).expect("metadata serialises");
    atomic_write(&dir.join(META_FILE), &json)?;
    // Only now is the older weight file unreferenced.
    mosaud_core::atomic::remove_superseded(dir, "weights-", ".safetensors", &file);
    Ok(())
}

/// Reads `checkpoint.json` of `dir`, or `None` when the folder holds no checkpoint.
pub fn read_meta(dir: &Path) -> Result<Option<CheckpointMeta>, SkillCheckpointError> {
    let path = dir.join(META_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read(&path).map_err(|source| CheckpointError::Read { path: path.clone(), source })?;
    let meta: CheckpointMeta = serde_json::from_slice(&text).map_err(|e| SkillCheckpointError::Invalid {
        path: path.clone(),
        detail: format!("not a skill checkpoint: {e}"),
    })?;
    if meta.format != FORMAT {
        return Err(SkillCheckpointError::Invalid {
            path,
            detail: format!("format `{}`, this build reads `{FORMAT}`", meta.format),
        });
    }
    Ok(Some(meta))
}

/// Opens the checkpoint's weights file, after checking its SHA-256.
pub fn open_weights(dir: &Path, meta: &CheckpointMeta) -> Result<StateReader, SkillCheckpointError> {
    let path = dir.join(&meta.weights_file);
    let sha = sha256_file(&path)?;
    if sha != meta.weights_sha256 {
        return Err(SkillCheckpointError::Invalid {
            path,
            detail: "content does not match the SHA-256 in checkpoint.json (corrupted or replaced)".into(),
        });
    }
    Ok(StateReader::open(&path)?)
}

/// The frozen skill model of a checkpoint folder, as the online phase uses it: the weight
/// average (`ema.`) when the run kept one (`pretrain.ema_decay > 0`), else the trained weights.
pub fn load_skill_model(dir: &Path, device: Device) -> Result<(SkillVae, CheckpointMeta), SkillCheckpointError> {
    let meta = read_meta(dir)?.ok_or_else(|| SkillCheckpointError::Invalid {
        path: dir.join(META_FILE),
        detail: "no checkpoint here (run `mosaud pretrain` first)".into(),
    })?;
    meta.skills
        .validate()
        .map_err(|e| SkillCheckpointError::Invalid { path: dir.join(META_FILE), detail: e.to_string() })?;
    let mut reader = open_weights(dir, &meta)?;
    let mut vae = SkillVae::new(&meta.skills, device);
    let prefix = if meta.pretrain.ema_decay > 0.0 { crate::trainer::EMA_PREFIX } else { "model." };
    reader.scoped(prefix, |r| vae.load_state(r))?;
    Ok((vae, meta))
}
