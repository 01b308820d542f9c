//! Errors of dataset file I/O. Every message names the file, the field where there is one,
//! and what to do about it.

use crate::dataset::DatasetError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DataFileError {
    #[error(
        "dataset file {path}: cannot be opened as HDF5 ({detail}); the file is truncated, corrupt or not HDF5: regenerate it with `mosaud data generate` or fetch it again"
    )]
    Open { path: PathBuf, detail: String },
    #[error("dataset file {path}: field `{field}` is missing; {hint}")]
    Missing { path: PathBuf, field: String, hint: &'static str },
    #[error(
        "dataset file {path}: field `{field}` cannot be read ({detail}); the file is truncated or corrupt: regenerate it"
    )]
    Read { path: PathBuf, field: String, detail: String },
    #[error("dataset file {path}: field `{field}` has shape {shape:?}, expected {expected}")]
    Shape { path: PathBuf, field: String, shape: Vec<u64>, expected: String },
    #[error("dataset file {path}: {source}")]
    Invalid { path: PathBuf, source: DatasetError },
    #[error("dataset file {path}: {detail}")]
    Layout { path: PathBuf, detail: String },
    #[error("cannot write dataset file {path}: {detail}")]
    Write { path: PathBuf, detail: String },
}
