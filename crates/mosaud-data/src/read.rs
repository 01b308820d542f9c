//! One entry point for every supported file: the layout is recognised from the contents.

use crate::d4rl_file::read_flat;
use crate::dataset::Dataset;
use crate::file_error::DataFileError;
use crate::file_meta::{FileLayout, FileMeta};
use crate::h5_fields::H5File;
use crate::minari_file::{episode_groups, read_minari};
use std::path::Path;

/// A loaded file: the rows with episode boundaries, how they were stored, and provenance
/// (empty fields where the file records none).
#[derive(Debug, Clone)]
pub struct LoadedFile {
    pub dataset: Dataset,
    pub layout: FileLayout,
    pub meta: FileMeta,
}

/// Reads a D4RL-layout file (ours or an original) or a Minari dataset's `main_data.hdf5`.
/// A top-level `observations` dataset means the flat layout; `episode_N` groups mean Minari.
pub fn read_dataset(path: &Path) -> Result<LoadedFile, DataFileError> {
    let h5 = H5File::open(path)?;
    if h5.has_dataset("", "observations")? {
        let (dataset, layout, meta) = read_flat(&h5)?;
        return Ok(LoadedFile { dataset, layout, meta });
    }
    if !episode_groups(&h5)?.is_empty() {
        let dataset = read_minari(&h5)?;
        return Ok(LoadedFile { dataset, layout: FileLayout::Minari, meta: FileMeta::default() });
    }
    Err(DataFileError::Missing {
        path: path.into(),
        field: "observations".into(),
        hint: "neither a D4RL-layout file (top-level `observations`) nor a Minari file (`episode_N` groups)",
    })
}
