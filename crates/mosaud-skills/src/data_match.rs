//! Whether a skill checkpoint may serve a dataset: the data it was trained on, or data that
//! gives pretraining the same inputs.
//!
//! Pretraining reads a dataset's first `obs_dim` observation columns, actions and episode
//! boundaries only ([`training_inputs_fingerprint`]). Datasets that differ just in rewards
//! or goal columns — the kitchen-partial and kitchen-mixed files hold the same episodes — give
//! the same model, so one pretraining serves both; anything else is refused, since labels
//! and relabelling from a model trained on other states would be silently wrong.

use crate::checkpoint::{CheckpointMeta, SkillCheckpointError};
use crate::fingerprint::training_inputs_fingerprint;
use mosaud_data::Dataset;
use std::path::Path;

/// How a dataset matches the checkpoint's training data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataMatch {
    /// The same data (every field).
    Same,
    /// Other data with the same training inputs (rewards or goal columns differ).
    SameInputs,
}

/// Checks that the checkpoint in `dir` (its `meta`) may serve `ds`, whose
/// [`crate::fingerprint::dataset_fingerprint`] the caller has computed (`dataset_fp`); the
/// error names the folder and both datasets.
pub fn check_training_data(
    meta: &CheckpointMeta,
    dir: &Path,
    ds: &Dataset,
    dataset_fp: &str,
) -> Result<DataMatch, SkillCheckpointError> {
    if meta.dataset_fingerprint == dataset_fp {
        return Ok(DataMatch::Same);
    }
    let inputs = training_inputs_fingerprint(ds, meta.skills.obs_dim);
    if meta.inputs_fingerprint.as_deref() == Some(inputs.as_str()) {
        return Ok(DataMatch::SameInputs);
    }
    let why = if meta.inputs_fingerprint.is_some() {
        "other observations, actions or episode boundaries"
    } else {
        "other data; this checkpoint predates the training-inputs fingerprint, so it serves its own dataset only"
    };
    Err(SkillCheckpointError::Invalid {
        path: dir.to_path_buf(),
        detail: format!(
            "the skills were trained on `{}` (fingerprint {}…), not on `{}` (fingerprint {}…): {why}",
            meta.dataset_name,
            &meta.dataset_fingerprint[..12.min(meta.dataset_fingerprint.len())],
            ds.name,
            &dataset_fp[..12.min(dataset_fp.len())],
        ),
    })
}
