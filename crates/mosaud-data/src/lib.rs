//! # mosaud-data
//!
//! The offline dataset as the learning code consumes it: [`Dataset`], rows of 60-d kitchen
//! observations (goal block included) with actions, rewards and **explicit episode
//! boundaries**, so that skill chunks never cross from one demo into the next.
//!
//! - [`dataset`]: the in-memory type and its validation.
//! - [`d4rl_file`]: writing D4RL-layout HDF5 files (atomically, with provenance) and reading them.
//! - [`minari_file`]: reading Minari's episode-group layout.
//! - [`read`]: [`read_dataset`], which recognises the layout.
//!
//! HDF5 goes through `hdf5-pure`, a pure-Rust implementation, so building needs no C HDF5
//! library and no cmake.

pub mod d4rl_file;
pub mod dataset;
pub mod file_error;
pub mod file_meta;
mod h5_fields;
pub mod minari_file;
pub mod read;

pub use d4rl_file::write_d4rl;
pub use dataset::{ACTION_DIM, AGENT_OBS_DIM, Dataset, DatasetError, FULL_OBS_DIM};
pub use file_error::DataFileError;
pub use file_meta::{FileLayout, FileMeta, WriteOptions};
pub use read::{LoadedFile, read_dataset};
