//! Skill labels of the offline data for the online phase (`reference-algorithm.md` §3.5).
//!
//! Every valid chunk start t (the chunk rule of [`crate::chunks`], with s_{t+H} required)
//! becomes one high-level transition:
//!
//! | field | value |
//! |---|---|
//! | `obs` | s_t `[M,S]` |
//! | `skills` | `to_tanh(posterior mean)` `[M,Z]`, in `[-1+1e-5, 1-1e-5]` |
//! | `rewards` | Σ_{k<H} γ^k r_{t+k} · c_k, with c_0 = 1, c_{k+1} = c_k · (1 − terminal_{t+k}) |
//! | `masks` | c_H, the product of the H masks |
//! | `next_obs` | s_{t+H} `[M,S]` |
//!
//! Labels are cached in a safetensors file whose name carries a key over the checkpoint's
//! weights SHA-256, the dataset fingerprint and the chunk/label config, so a second run
//! loads instead of re-encoding.

use crate::chunks::{ChunkData, chunk_starts, segments};
use crate::config::SkillsConfig;
use crate::fingerprint::{dataset_fingerprint, text_fingerprint};
use crate::vae::SkillVae;
use mosaud_core::checkpoint::{load_tensors, save_tensors, take_tensor};
use mosaud_core::{CheckpointError, SkillBatch, SkillModel};
use mosaud_data::Dataset;
use std::path::{Path, PathBuf};
use tch::{Device, Kind, Tensor};

/// Start rows of the chunks that get a label, in order (row i of the labels ↔ `starts[i]`).
pub fn label_starts(ds: &Dataset, config: &SkillsConfig) -> Vec<usize> {
    chunk_starts(&segments(ds, &config.chunks), config.horizon, true)
}

/// Encodes every valid chunk of `ds` (blocks of `skills.labels.block_size`) on the model's
/// device.
pub fn label_dataset(vae: &SkillVae, ds: &Dataset) -> SkillBatch {
    let c = vae.config();
    let device = vae.device();
    let starts = label_starts(ds, c);
    let data = ChunkData::new(ds, c.obs_dim, c.horizon, device);
    let mut skills = Vec::new();
    for block in starts.chunks(c.labels.block_size) {
        let (obs, actions) = data.gather(block);
        skills.push(vae.label(&obs, &actions));
    }
    let z = c.skill_dim as i64;
    let skills = if skills.is_empty() { Tensor::zeros([0, z], (Kind::Float, device)) } else { Tensor::cat(&skills, 0) };
    let idx = Tensor::from_slice(&starts.iter().map(|&i| i as i64).collect::<Vec<_>>()).to_device(device);
    let h = c.horizon as i64;
    let rows = idx.unsqueeze(1) + Tensor::arange(h, (Kind::Int64, device)).unsqueeze(0); // [M,H]
    let rewards_all = Tensor::from_slice(&ds.rewards).to_device(device);
    let masks_all = Tensor::from_slice(&ds.terminals.iter().map(|&t| if t { 0.0f32 } else { 1.0 }).collect::<Vec<_>>())
        .to_device(device);
    let m = starts.len() as i64;
    let r = rewards_all.index_select(0, &rows.view([-1])).view([m, h]);
    let mk = masks_all.index_select(0, &rows.view([-1])).view([m, h]);
    let cum = mk.cumprod(1, Kind::Float);
    // c_k: 1 for k = 0, then the product of the masks before k.
    let carry = Tensor::cat(&[Tensor::ones([m, 1], (Kind::Float, device)), cum.narrow(1, 0, h - 1)], 1);
    let disc: Vec<f32> = (0..h).map(|k| c.labels.discount.powi(k as i32) as f32).collect();
    let disc = Tensor::from_slice(&disc).to_device(device).unsqueeze(0);
    let rewards = (r * carry * disc).sum_dim_intlist([1i64].as_slice(), false, Kind::Float);
    let masks = cum.select(1, h - 1);
    let obs = data.obs.index_select(0, &idx);
    SkillBatch { obs, skills, rewards, masks, next_obs: data.next_obs(&starts) }
}

/// Path of the cache file for this model, data and config.
pub fn cache_path(cache_dir: &Path, weights_sha256: &str, ds: &Dataset, config: &SkillsConfig) -> PathBuf {
    let spec = format!(
        "{weights_sha256}|{}|{}|{}|{}",
        dataset_fingerprint(ds),
        serde_json::to_string(&config.chunks).expect("serialises"),
        serde_json::to_string(&config.labels).expect("serialises"),
        config.horizon
    );
    cache_dir.join(format!("labels-{}.safetensors", &text_fingerprint(&spec)[..16]))
}

/// Labels from the cache when present, otherwise computed and written there (atomically).
/// Returns the labels and whether they came from the cache.
pub fn labels_cached(
    vae: &SkillVae,
    weights_sha256: &str,
    ds: &Dataset,
    cache_dir: &Path,
) -> Result<(SkillBatch, bool), CheckpointError> {
    let path = cache_path(cache_dir, weights_sha256, ds, vae.config());
    let device = vae.device();
    if path.exists() {
        let mut t = load_tensors(&path)?;
        let mut take = |n: &str| take_tensor(&path, &mut t, n).map(|x| x.to_device(device));
        let b = SkillBatch {
            obs: take("obs")?,
            skills: take("skills")?,
            rewards: take("rewards")?,
            masks: take("masks")?,
            next_obs: take("next_obs")?,
        };
        return Ok((b, true));
    }
    let b = label_dataset(vae, ds);
    let named = [
        ("obs", &b.obs),
        ("skills", &b.skills),
        ("rewards", &b.rewards),
        ("masks", &b.masks),
        ("next_obs", &b.next_obs),
    ]
    .iter()
    .map(|(n, t)| (n.to_string(), t.to_device(Device::Cpu)))
    .collect::<Vec<_>>();
    save_tensors(&path, &named)?;
    Ok((b, false))
}
