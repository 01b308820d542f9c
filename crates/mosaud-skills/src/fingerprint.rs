//! Content fingerprints that tie checkpoints and label caches to their inputs.

use mosaud_core::hash::Hasher;
use mosaud_data::Dataset;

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

/// Hex SHA-256 of a string (config JSON, cache keys).
pub fn text_fingerprint(s: &str) -> String {
    mosaud_core::hash::sha256_hex(s.as_bytes())
}
