//! Errors of dataset file I/O. Every message names the file (once), the field where there is
//! one, and what to do about it.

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
    /// A field whose header declares more data than the file stores, or more than the reader
    /// accepts ([`crate::limits`]): refused before anything is allocated for it.
    #[error("dataset file {path}: field `{field}` {detail}; the file is truncated or corrupt: regenerate it")]
    Storage { path: PathBuf, field: String, detail: String },
    /// The rows break a rule of [`crate::Dataset::validate`]. The dataset's own name is the
    /// path, so only the problem is shown (not a second copy of the path), and it is not
    /// chained as a `source` either (a `{:#}` report would print it again).
    #[error("dataset file {path}: {}", .problem.detail())]
    Invalid { path: PathBuf, problem: DatasetError },
    #[error("dataset file {path}: {detail}")]
    Layout { path: PathBuf, detail: String },
    /// Too many rows hold values no kitchen episode can produce ([`crate::plausibility`]).
    #[error(
        "dataset file {path}: {summary}; more than the {allowed} allowed ({fraction} of the rows): the file is corrupt or not a kitchen dataset. Fix: regenerate or fetch it again, or accept it with `mosaud data stats --allow-implausible` / `ReadOptions::max_implausible_fraction`"
    )]
    Implausible { path: PathBuf, summary: String, allowed: usize, fraction: String },
    #[error("cannot write dataset file {path}: {detail}")]
    Write { path: PathBuf, detail: String },
}
