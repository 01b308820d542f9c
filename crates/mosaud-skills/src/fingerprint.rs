//! Content fingerprints that tie checkpoints and label caches to their inputs.

use mosaud_core::hash::Hasher;
use mosaud_data::{Dataset, FULL_OBS_DIM};

/// Hex SHA-256 of every field of the dataset (rows, flags and episode ends, little-endian),
/// so the same numbers give the same fingerprint whatever file they came from.
pub fn dataset_fingerprint(ds: &Dataset) -> String {
    let mut h = Hasher::new();
    for v in [&ds.observations, &ds.actions, &ds.rewards] {
        update_f32s(&mut h, v);
    }
    update_episode_structure(&mut h, ds);
    h.finish_hex()
}

/// Hex SHA-256 of what skill pretraining reads of the dataset: each row's first `obs_dim`
/// observation columns, the actions, the end flags and the episode ends — not the rewards
/// and not the goal columns. kitchen-partial and kitchen-mixed share these (the same
/// episodes, other tasks rewarded), so a skill model trained on one serves the other.
pub fn training_inputs_fingerprint(ds: &Dataset, obs_dim: usize) -> String {
    assert!(obs_dim <= FULL_OBS_DIM, "training_inputs_fingerprint: obs_dim {obs_dim} > {FULL_OBS_DIM}");
    let mut h = Hasher::new();
    h.update(&(obs_dim as u64).to_le_bytes());
    for row in ds.observations.chunks(FULL_OBS_DIM) {
        update_f32s(&mut h, &row[..obs_dim]);
    }
    update_f32s(&mut h, &ds.actions);
    update_episode_structure(&mut h, ds);
    h.finish_hex()
}

/// `values`, little-endian.
fn update_f32s(h: &mut Hasher, values: &[f32]) {
    h.update(&values.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>());
}

/// The end flags (one byte each) and the episode ends (u64 each), as both fingerprints hash them.
fn update_episode_structure(h: &mut Hasher, ds: &Dataset) {
    h.update(&ds.terminals.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    h.update(&ds.timeouts.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    for &e in &ds.episode_ends {
        h.update(&(e as u64).to_le_bytes());
    }
}

/// Hex SHA-256 of a string (config JSON, cache keys).
pub fn text_fingerprint(s: &str) -> String {
    mosaud_core::hash::sha256_hex(s.as_bytes())
}
