//! # mosaud-base
//!
//! What every mosaud crate shares that needs no tensors: the [`Env`] contract and its
//! value types, the error types, seeding and the one RNG, config loading (with `extends`
//! inheritance and resume checks), atomic file writes, one-writer folder locks, the interval of plain progress lines, SHA-256 hashing, metrics maps and the
//! kitchen's dimensions. It links neither libtorch nor MuJoCo, so the environment, data and
//! scripted crates build and test without them, and `xtask` can use it before set-up.
//!
//! The tch-backed model traits live one level up, in `mosaud-core`.
//!
//! Errors name the file, field or value at fault and say how to fix it.

pub mod atomic;
pub mod config;
pub mod dir_lock;
pub mod env;
pub mod error;
pub mod hash;
pub mod kitchen_dims;
pub mod metrics;
pub mod progress_interval;
pub mod rng;
pub mod seed;
pub mod torch_version;
pub mod types;

pub use env::{Env, Step};
pub use error::{CheckpointError, ConfigError, EnvError};
pub use metrics::Metrics;
pub use types::{SkillTransition, Transition};
