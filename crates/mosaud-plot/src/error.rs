//! The one error type of the crate: every variant names the file or folder at fault, so a
//! message on the command line says where to look without a backtrace.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file could not be read (missing, unreadable).
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    /// A file was read but its content is not what it should be; `line` is 1-based.
    #[error("{path}, line {line}: {detail}")]
    Format { path: PathBuf, line: usize, detail: String },
    /// A run folder has no evaluations to plot (no `eval.csv`, or only its header).
    #[error(
        "run folder {dir} has {what}: the run has not evaluated yet (its first evaluation comes after `online.eval_interval` env steps); wait for it, or leave the folder out"
    )]
    NotEvaluated { dir: PathBuf, what: &'static str },
    /// A run folder does not exist or is not a folder.
    #[error("run folder {dir} does not exist or is not a folder")]
    NoRunDir { dir: PathBuf },
    /// A results grid folder without a single run to draw.
    #[error(
        "no runs found in {dir}: it {detail}. Expected the layout of `cargo xtask reproduce-figure1 --out DIR`: DIR/<dataset>/<method>-seed<S>/eval.csv, e.g. DIR/kitchen-mixed/mosaud-seed1/eval.csv"
    )]
    NoGridRuns { dir: PathBuf, detail: String },
    /// plotters failed while drawing `path`.
    #[error("cannot draw the plot {path}: {detail}")]
    Draw { path: PathBuf, detail: String },
    /// The (atomic) write of an output file failed.
    #[error(transparent)]
    Write(#[from] mosaud_base::CheckpointError),
    /// What was asked for cannot be drawn or computed (e.g. an output that is not a `.png`).
    #[error("{0}")]
    Invalid(String),
}
