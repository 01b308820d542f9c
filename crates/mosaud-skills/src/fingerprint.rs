//! Content fingerprints that tie checkpoints and label caches to their inputs.

use mosaud_core::hash::Hasher;
use mosaud_data::{Dataset, FULL_OBS_DIM};

/// Hex SHA-256 of every field of the dataset (rows, flags and episode ends, little-endian),
/// so the same numbers give the same fingerprint whatever file they came from.
pub fn dataset_fingerprint(ds: &Dataset) -> String {
    let mut h = Hasher::new();
    for v in [&ds.observations, &ds.actions, &ds.rewards] {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        h.update(&bytes);
    }
    h.update(&ds.terminals.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    h.update(&ds.timeouts.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    for &e in &ds.episode_ends {
        h.update(&(e as u64).to_le_bytes());
    }
    h.finish_hex()
}

/// Hex SHA-256 of what skill pretraining reads of the dataset: each row's first `obs_dim`
/// observation columns, the actions, the end flags and the episode ends — not the rewards
/// and not the goal columns. kitchen-partial and kitchen-mixed share these (the same
/// episodes, other tasks rewarded), so a skill model trained on one serves the other.
pub fn training_inputs_fingerprint(ds: &Dataset, obs_dim: usize) -> String {
    let mut h = Hasher::new();
    h.update(&(obs_dim as u64).to_le_bytes());
    assert!(obs_dim <= FULL_OBS_DIM, "training_inputs_fingerprint: obs_dim {obs_dim} > {FULL_OBS_DIM}");
    let obs: Vec<u8> = ds
        .observations
        .chunks(FULL_OBS_DIM)
        .flat_map(|row| row[..obs_dim].iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    h.update(&obs);
    h.update(&ds.actions.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>());
    h.update(&ds.terminals.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    h.update(&ds.timeouts.iter().map(|&b| u8::from(b)).collect::<Vec<_>>());
    for &e in &ds.episode_ends {
        h.update(&(e as u64).to_le_bytes());
    }
    h.finish_hex()
}

/// Hex SHA-256 of a string (config JSON, cache keys).
pub fn text_fingerprint(s: &str) -> String {
    mosaud_core::hash::sha256_hex(s.as_bytes())
}
