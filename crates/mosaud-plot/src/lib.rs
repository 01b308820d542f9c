//! # mosaud-plot
//!
//! Learning curves and result tables from the `eval.csv` files that online runs write
//! (`mosaud curves`): [`eval_csv`] reads a run's evaluations, [`runs`] loads run folders and
//! groups them by label (e.g. three seeds of one method), [`curves`] draws eval return
//! against env steps into a PNG, and [`summary`] computes the numbers of the results table
//! (final return, mean of the last evaluations; mean ± std over a group's runs).
//! [`dynamics_errors`] draws the k-step prediction errors of `mosaud dynamics report` (one
//! log-scale panel per state group) and writes their markdown tables.
//!
//! [`figure`] draws the paper's Figure 1 from the output folder of
//! `cargo xtask reproduce-figure1` (`mosaud figure`) as PNG and SVG: [`grid_runs`] finds the
//! runs of the grid and says which are missing (expected from its manifest, read by
//! [`grid_manifest`], or inferred from the folders), [`bootstrap`] computes the 95%
//! percentile-bootstrap intervals over seeds, and [`figure_table`] writes the figure's
//! markdown table, with every run to its own last evaluation below it ([`run_table`]). [`grid_record`] copies the few files the figure is drawn from into a
//! folder that can be committed, from which the figure redraws; [`run_provenance`] tells which
//! skill weights each run used.
//!
//! Text is rendered from DejaVu Sans, a TrueType font embedded in the binary and registered
//! with plotters' `ab_glyph` renderer ([`font`]), because a fresh machine has no system
//! fonts. Like `mosaud-base`, the crate links neither libtorch nor MuJoCo, so it builds and
//! tests in seconds, also on a machine that has not been set up.
//!
//! Errors ([`PlotError`]) name the file (and the line) at fault; nothing here panics on bad
//! input.

pub mod bootstrap;
pub mod curves;
pub mod dynamics_errors;
pub mod error;
pub mod eval_csv;
pub mod figure;
mod figure_legend;
pub mod figure_table;
pub mod font;
pub mod grid_manifest;
pub mod grid_record;
pub mod grid_runs;
pub mod run_config;
pub mod run_provenance;
pub mod run_table;
pub mod runs;
pub mod summary;

pub use curves::{CurveSpec, Group, draw_curves};
pub use dynamics_errors::{Dash, ErrorPanel, ErrorSeries, ErrorSpec, draw_errors, error_tables};
pub use error::PlotError;
pub use eval_csv::{EvalPoint, read_eval_csv};
pub use runs::{RunGroup, RunSpec, load_groups};
pub use summary::{GroupSummary, MeanStd, markdown_table};
