//! Metrics maps returned by every update, with CleanRL-style fixed namespaces.

use std::collections::BTreeMap;

/// Namespaces metric names must start with.
/// The reference's (and CleanRL's) layout: `training/` for update losses and statistics,
/// `evaluation/` for eval episodes, `episode/` for training episodes, `planner/` for
/// planning diagnostics, `perf/` for speed.
pub const NAMESPACES: [&str; 5] = ["training/", "evaluation/", "episode/", "planner/", "perf/"];

/// An ordered `name → value` map (e.g. `training/critic_loss`, `evaluation/return`, `perf/sps`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Metrics(pub BTreeMap<String, f64>);

impl Metrics {
    pub fn new() -> Self {
        Self::default()
    }

    /// Inserts a value. Panics (a programming error) if the name is outside [`NAMESPACES`].
    pub fn insert(&mut self, name: impl Into<String>, value: f64) {
        let name = name.into();
        assert!(
            NAMESPACES.iter().any(|ns| name.starts_with(ns)),
            "metric `{name}` is outside the fixed namespaces {NAMESPACES:?}"
        );
        self.0.insert(name, value);
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.get(name).copied()
    }

    /// Adds every entry of `other`, overwriting equal names.
    pub fn extend(&mut self, other: Metrics) {
        self.0.extend(other.0);
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn iter(&self) -> impl Iterator<Item = (&String, &f64)> {
        self.0.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces_enforced() {
        let mut m = Metrics::new();
        m.insert("training/critic_loss", 1.0);
        assert_eq!(m.get("training/critic_loss"), Some(1.0));
        let r = std::panic::catch_unwind(|| Metrics::new().insert("critic", 1.0));
        assert!(r.is_err());
    }
}
