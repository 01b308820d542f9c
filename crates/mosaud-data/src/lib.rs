//! # mosaud-data
//!
//! The offline dataset as the learning code consumes it: [`Dataset`], rows of 60-d kitchen
//! observations (goal block included) with actions, rewards and **explicit episode
//! boundaries**, so that skill chunks never cross from one demo into the next.
//!
//! - [`dataset`]: the in-memory type and its validation.
//! - [`d4rl_file`]: writing D4RL-layout HDF5 files (atomically, with provenance) and reading them.
//! - [`minari_file`]: reading Minari's episode-group layout (flat 60-d observations, or
//!   gymnasium-robotics dict observations as in Minari's D4RL/kitchen v2).
//! - [`read`]: [`read_dataset`], which recognises the layout and checks plausibility.
//! - [`plausibility`]: rows no kitchen episode can produce (actions outside the action space,
//!   observations outside the joint ranges).
//! - [`limits`]: the size bounds that keep a corrupt header from allocating gigabytes.
//!
//! Files are data, never code: HDF5 is parsed by `hdf5-pure` into numbers and strings; no
//! field is ever deserialised into objects (no pickle).
//!
//! HDF5 goes through `hdf5-pure`, a pure-Rust implementation, so building needs no C HDF5
//! library and no cmake.

pub mod d4rl_file;
pub mod dataset;
pub mod file_error;
pub mod file_meta;
mod h5_fields;
pub mod limits;
pub mod minari_file;
pub mod plausibility;
pub mod read;

pub use d4rl_file::write_d4rl;
pub use dataset::{ACTION_DIM, AGENT_OBS_DIM, Dataset, DatasetError, FULL_OBS_DIM};
pub use file_error::DataFileError;
pub use file_meta::{FileLayout, FileMeta, Semantics, WriteOptions};
pub use plausibility::PlausibilityReport;
pub use read::{LoadedFile, ReadOptions, read_dataset, read_dataset_with};
