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
//!
//! **Reading is data only.** The JSON is parsed by `serde_json` into [`CheckpointMeta`]
//! (unknown keys refused); the weights by the `safetensors` format (a JSON header of names,
//! dtypes, shapes and byte ranges, then raw little-endian numbers), never by pickle. What a
//! corrupt or foreign checkpoint could make the loader do is bounded before it is done:
//! `checkpoint.json` is at most [`MAX_META_BYTES`]; `weights_file` must be a file name inside
//! the folder; the weights must match the SHA-256 in the JSON; the format-version tensor must
//! be one integer; and [`load_skill_model`] builds the model only when the `[skills]` of the
//! JSON describe exactly as many parameters as the weights file holds (so a corrupt width
//! cannot allocate a model larger than the file), all of them finite f32.

use crate::config::{PretrainConfig, SkillsConfig};
use crate::vae::SkillVae;
use mosaud_core::CheckpointError;
use mosaud_core::atomic::atomic_write;
use mosaud_core::checkpoint::{load_tensors, sha256_file};
use mosaud_core::state::{Checkpointable, FORMAT_TENSOR, StateReader, write_state};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::{Device, Kind, Tensor};

/// Version tag of the layout above.
pub const FORMAT: &str = "mosaud-skills/1";
/// Name of the metadata file inside a checkpoint folder.
pub const META_FILE: &str = "checkpoint.json";
/// Largest `checkpoint.json` read: a real one is about 2 kB.
pub const MAX_META_BYTES: u64 = 1 << 20;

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
    /// [`crate::fingerprint::training_inputs_fingerprint`] of the training data: what the
    /// model saw of it, so that data differing only in rewards or goal columns (kitchen-partial
    /// and kitchen-mixed) can use it ([`crate::data_match`]). Absent in checkpoints written
    /// before it existed, which then serve their own dataset only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs_fingerprint: Option<String>,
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
    let invalid = |detail: String| SkillCheckpointError::Invalid { path: path.clone(), detail };
    let len =
        std::fs::metadata(&path).map_err(|source| CheckpointError::Read { path: path.clone(), reason: source })?.len();
    if len > MAX_META_BYTES {
        return Err(invalid(format!(
            "not a skill checkpoint: {len} bytes, more than checkpoint metadata can be ({} kB)",
            MAX_META_BYTES >> 10
        )));
    }
    let text = std::fs::read(&path).map_err(|source| CheckpointError::Read { path: path.clone(), reason: source })?;
    let meta: CheckpointMeta =
        serde_json::from_slice(&text).map_err(|e| invalid(format!("not a skill checkpoint: {e}")))?;
    if meta.format != FORMAT {
        return Err(invalid(format!("format `{}`, this build reads `{FORMAT}`", meta.format)));
    }
    if !is_plain_file_name(&meta.weights_file) {
        return Err(invalid(format!(
            "`weights_file` = {:?} is not a file name inside the checkpoint folder",
            meta.weights_file
        )));
    }
    Ok(Some(meta))
}

/// A name of a file directly in the folder: no separator, not `.`/`..`, not empty.
fn is_plain_file_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\', '\0'])
}

/// Opens the checkpoint's weights file, after checking its SHA-256 and its format version.
pub fn open_weights(dir: &Path, meta: &CheckpointMeta) -> Result<StateReader, SkillCheckpointError> {
    let (path, tensors) = load_weights(dir, meta)?;
    Ok(StateReader::new(&path, tensors))
}

/// The tensors of the weights file, checked as [`open_weights`] does.
fn load_weights(dir: &Path, meta: &CheckpointMeta) -> Result<(PathBuf, Vec<(String, Tensor)>), SkillCheckpointError> {
    if !is_plain_file_name(&meta.weights_file) {
        return Err(SkillCheckpointError::Invalid {
            path: dir.join(META_FILE),
            detail: format!("`weights_file` = {:?} is not a file name inside the checkpoint folder", meta.weights_file),
        });
    }
    let path = dir.join(&meta.weights_file);
    let sha = sha256_file(&path)?;
    if sha != meta.weights_sha256 {
        return Err(SkillCheckpointError::Invalid {
            path,
            detail: "content does not match the SHA-256 in checkpoint.json (corrupted or replaced)".into(),
        });
    }
    let tensors = load_tensors(&path)?;
    mosaud_core::state::check_format_version(&path, tensors.iter().find(|(n, _)| n == FORMAT_TENSOR).map(|(_, t)| t))?;
    Ok((path, tensors))
}

/// Parameters of the [`SkillVae`] that `c` describes (`None` if the count overflows): the
/// encoder's observation MLP, its bidirectional GRU and projection, the prior and the
/// decoder (each an MLP trunk with a mean and a log-std head). Tested against the model.
pub fn parameter_count(c: &SkillsConfig) -> Option<u64> {
    let u = |x: usize| u64::try_from(x).ok();
    let w = |x: i64| u64::try_from(x).ok();
    let linear = |i: u64, o: u64| i.checked_mul(o)?.checked_add(o);
    let mlp = |input: u64, widths: &[i64]| -> Option<(u64, u64)> {
        let (mut total, mut width) = (0u64, input);
        for &h in widths {
            let h = w(h)?;
            total = total.checked_add(linear(width, h)?)?;
            width = h;
        }
        Some((total, width))
    };
    let (s, a, z, horizon, hidden) =
        (u(c.obs_dim)?, u(c.action_dim)?, u(c.skill_dim)?, u(c.horizon)?, w(c.gru_hidden)?);
    let (obs_mlp, last) = mlp(s, &c.encoder_obs_hidden)?;
    // Per direction and layer: w_ih [3H, input], w_hh [3H, H], b_ih [3H], b_hn [H]; the first
    // layer's input is the MLP's output and the action, the others' the 2H of the one below
    // (closed form: a corrupt `gru_layers` of 2^40 must not loop 2^40 times).
    let three = hidden.checked_mul(3)?;
    let layer = |input: u64| -> Option<u64> {
        three
            .checked_mul(input)?
            .checked_add(three.checked_mul(hidden)?)?
            .checked_add(three)?
            .checked_add(hidden)?
            .checked_mul(2)
    };
    let gru = match u(c.gru_layers)? {
        0 => 0,
        n => layer(last.checked_add(a)?)?.checked_add(layer(hidden.checked_mul(2)?)?.checked_mul(n - 1)?)?,
    };
    let proj = linear(horizon.checked_mul(hidden)?.checked_mul(2)?, z.checked_mul(2)?)?;
    let gaussian = |input: u64, widths: &[i64], out: u64| -> Option<u64> {
        let (trunk, last) = mlp(input, widths)?;
        trunk.checked_add(linear(last, out)?.checked_mul(2)?)
    };
    let prior = gaussian(s, &c.prior_hidden, z)?;
    let decoder = gaussian(s.checked_add(z)?, &c.decoder_hidden, a)?;
    obs_mlp.checked_add(gru)?.checked_add(proj)?.checked_add(prior)?.checked_add(decoder)
}

/// Checks the tensors under `prefix` before a model is built for them: as many parameters as
/// `skills` describes, every one a finite f32.
fn check_model_tensors(
    path: &Path,
    tensors: &[(String, Tensor)],
    prefix: &str,
    skills: &SkillsConfig,
) -> Result<(), SkillCheckpointError> {
    let invalid = |detail: String| SkillCheckpointError::Invalid { path: path.to_path_buf(), detail };
    let mut held = 0u64;
    // In name order: the loaded list's order is the file reader's (a hash map), and a file
    // with two faults must always be named by the same one.
    let mut under: Vec<&(String, Tensor)> = tensors.iter().filter(|(n, _)| n.starts_with(prefix)).collect();
    under.sort_by(|a, b| a.0.cmp(&b.0));
    for (name, t) in under {
        if t.kind() != Kind::Float {
            return Err(invalid(format!("tensor `{name}` is stored as {:?}, the model's weights are f32", t.kind())));
        }
        if t.isfinite().all().int64_value(&[]) == 0 {
            return Err(invalid(format!("tensor `{name}` holds a non-finite value (NaN or ±inf)")));
        }
        held = held.saturating_add(t.numel() as u64);
    }
    let described = parameter_count(skills);
    if described != Some(held) {
        let described = described.map_or("more than 2^64".to_string(), |n| n.to_string());
        return Err(invalid(format!(
            "holds {held} parameters under `{prefix}`, but the `[skills]` of {META_FILE} describe a model of {described}: the two files belong to different models"
        )));
    }
    Ok(())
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
    let (path, tensors) = load_weights(dir, &meta)?;
    let prefix = if meta.pretrain.ema_decay > 0.0 { crate::trainer::EMA_PREFIX } else { "model." };
    check_model_tensors(&path, &tensors, prefix, &meta.skills)?;
    let mut reader = StateReader::new(&path, tensors);
    let mut vae = SkillVae::new(&meta.skills, device);
    reader.scoped(prefix, |r| vae.load_state(r))?;
    Ok((vae, meta))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_count_is_the_models() {
        let mut tiny = SkillsConfig {
            obs_dim: 5,
            action_dim: 3,
            skill_dim: 2,
            horizon: 3,
            encoder_obs_hidden: vec![4, 6],
            gru_hidden: 5,
            gru_layers: 2,
            prior_hidden: vec![7],
            decoder_hidden: vec![3, 4],
            ..SkillsConfig::default()
        };
        for c in [SkillsConfig::default(), tiny.clone(), {
            tiny.gru_layers = 1;
            tiny
        }] {
            let vae = SkillVae::new(&c, Device::Cpu);
            let n: i64 = vae.var_store().variables().values().map(|t| t.numel() as i64).sum();
            assert_eq!(parameter_count(&c), Some(n as u64), "{c:?}");
        }
        let huge = SkillsConfig { gru_hidden: i64::MAX, ..SkillsConfig::default() };
        assert_eq!(parameter_count(&huge), None);
        // Closed form: no loop over a corrupt layer count.
        let deep = SkillsConfig { gru_layers: 1 << 40, ..SkillsConfig::default() };
        assert!(parameter_count(&deep).is_some_and(|n| n > 1 << 50));
    }

    #[test]
    fn weights_file_must_be_a_plain_name() {
        for ok in ["weights-0000000001.safetensors", "w"] {
            assert!(is_plain_file_name(ok), "{ok}");
        }
        for bad in ["", ".", "..", "../w.safetensors", "/etc/passwd", "sub/w", "a\\b"] {
            assert!(!is_plain_file_name(bad), "{bad}");
        }
    }
}
