//! # mosaud-grid
//!
//! The experiment grid behind `cargo xtask reproduce-figure1`: a [`GridSpec`] (preset,
//! datasets, methods, seeds) is expanded into a [`Plan`] of steps with dependencies, each the
//! exact `mosaud` command it runs (data generation, skill pretraining, skill labels, dynamics
//! pretraining, online runs). [`status`] reads from the run folders how far each step got,
//! [`manifest`] records every step's state in `<out>/manifest.json`, and [`local`] runs the
//! plan on this machine with a bounded number of concurrent jobs, skipping what is done and
//! resuming what was interrupted; [`adopt`] counts the finished runs of a record (the curves
//! kept in git) as done, and [`adopted_weights`] says whether they were trained on the skills
//! this grid's pretraining holds; [`carry`] keeps the unfinished checkpoints in a folder that git
//! takes to the next machine; [`live_position`] reads how far a running step has logged, for
//! the progress line. [`slurm`] writes the same plan as Slurm job arrays, one per
//! stage, whose tasks keep the same skip and resume rules and report their states through
//! [`states`].
//!
//! Tensor-free: it starts the `mosaud` binary and reads JSON files, and links neither
//! libtorch nor MuJoCo.

pub mod adopt;
pub mod adopted_weights;
pub mod carry;
mod child;
pub mod first;
pub mod grid;
pub mod live_position;
pub mod local;
pub mod manifest;
mod overlay;
pub mod plan;
pub mod progress;
pub mod rate_window;
pub mod shell;
pub mod slurm;
pub mod states;
pub mod status;

pub use adopt::{AdoptError, AdoptedRun, Adoption, adopt_finished_runs};
pub use adopted_weights::{AdoptedWeights, WeightsCheck, check_adopted_weights};
pub use carry::{
    CarriedStep, CarryError, CarryIndex, CarryReport, restore_carry, save_carry, save_carry_while_running,
};
pub use first::{FirstPick, FirstRuns, InvalidFirst};
pub use grid::{Dataset, GridSpec, Method, Preset, UnknownName};
pub use local::{LocalError, LocalOptions, Summary, check_thread_budget, run_local};
pub use manifest::{Manifest, State, StepRecord};
pub use plan::{DoneWhen, Plan, PlanError, Step, StepKind, expand};
pub use slurm::{Emitted, SlurmError, SlurmOptions, emit};
pub use states::merge_states;
pub use status::{Status, StatusError, status};
