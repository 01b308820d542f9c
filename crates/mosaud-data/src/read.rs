//! One entry point for every supported file: the layout is recognised from the contents.

use crate::d4rl_file::read_flat;
use crate::dataset::Dataset;
use crate::file_error::DataFileError;
use crate::file_meta::{FileLayout, FileMeta, Semantics};
use crate::h5_fields::H5File;
use crate::minari_file::{episode_groups, read_minari};
use crate::plausibility::{self, PlausibilityReport};
use std::path::Path;

/// A loaded file: the rows with episode boundaries, how they were stored, provenance (empty
/// fields where the file records none), how its values were produced, and the rows that hold
/// implausible values.
#[derive(Debug, Clone)]
pub struct LoadedFile {
    pub dataset: Dataset,
    pub layout: FileLayout,
    pub meta: FileMeta,
    /// D4RL semantics, or gymnasium-robotics' (Minari's dict-observation kitchen files).
    pub semantics: Semantics,
    /// Implausible rows ([`crate::plausibility`]); within [`ReadOptions`]'s allowance, else the
    /// read failed.
    pub plausibility: PlausibilityReport,
}

/// Knobs of [`read_dataset_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// Share of the rows that may hold implausible values ([`crate::plausibility`]) before the
    /// file is refused; below it they are logged as a warning (`tracing`) and reported in
    /// [`LoadedFile::plausibility`]. `1.0` accepts any file.
    pub max_implausible_fraction: f64,
}

impl ReadOptions {
    /// The default allowance: 0.1 % of the rows (rounded down: none in a file of under 1,000 rows).
    pub const DEFAULT_MAX_IMPLAUSIBLE_FRACTION: f64 = 0.001;

    /// Accepts implausible rows (they are still reported).
    pub fn allow_implausible() -> Self {
        Self { max_implausible_fraction: 1.0 }
    }

    /// How many of `rows` rows may be implausible.
    pub fn allowed_rows(&self, rows: usize) -> usize {
        (self.max_implausible_fraction.clamp(0.0, 1.0) * rows as f64).floor() as usize
    }
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self { max_implausible_fraction: Self::DEFAULT_MAX_IMPLAUSIBLE_FRACTION }
    }
}

/// [`read_dataset_with`] with the default [`ReadOptions`].
pub fn read_dataset(path: &Path) -> Result<LoadedFile, DataFileError> {
    read_dataset_with(path, &ReadOptions::default())
}

/// Reads a D4RL-layout file (ours or an original) or a Minari dataset's `main_data.hdf5`
/// (flat 60-d observations, or gymnasium-robotics dict observations as in Minari's
/// D4RL/kitchen v2). A top-level `observations` dataset means the flat layout; `episode_N`
/// groups mean Minari. Then checks plausibility: more implausible rows than `options` allow
/// is an error, fewer are a warning.
pub fn read_dataset_with(path: &Path, options: &ReadOptions) -> Result<LoadedFile, DataFileError> {
    let h5 = H5File::open(path)?;
    let (dataset, layout, meta, semantics) = if h5.has_dataset("", "observations")? {
        let (dataset, layout, meta) = read_flat(&h5)?;
        (dataset, layout, meta, Semantics::D4rl)
    } else if !episode_groups(&h5)?.is_empty() {
        let (dataset, semantics) = read_minari(&h5)?;
        (dataset, FileLayout::Minari, FileMeta::default(), semantics)
    } else {
        return Err(DataFileError::Missing {
            path: path.into(),
            field: "observations".into(),
            hint: "neither a D4RL-layout file (top-level `observations`) nor a Minari file (`episode_N` groups)",
        });
    };
    let report = plausibility::check(&dataset);
    let allowed = options.allowed_rows(dataset.len());
    if report.implausible_rows.len() > allowed {
        return Err(DataFileError::Implausible {
            path: path.into(),
            summary: report.summary(),
            allowed,
            fraction: format!("{} %", options.max_implausible_fraction.clamp(0.0, 1.0) * 100.0),
        });
    }
    if !report.is_clean() {
        tracing::warn!(file = %path.display(), "{}", report.summary());
    }
    Ok(LoadedFile { dataset, layout, meta, semantics, plausibility: report })
}
