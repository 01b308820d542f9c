//! Error types shared across crates. Each message names what is wrong and the fix.

use std::path::PathBuf;

/// Errors an [`crate::Env`] reports instead of panicking.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("action has {got} entries, expected {expected}")]
    ActionLength { expected: usize, got: usize },
    #[error("action[{index}] is {value}: actions must be finite numbers (clip to [-1, 1] before stepping)")]
    NonFiniteAction { index: usize, value: f32 },
    #[error("step() called after the episode ended (terminated or truncated): call reset() first")]
    EpisodeOver,
    #[error("simulation diverged at step {step}: {detail}; the episode was ended, call reset()")]
    Diverged { step: usize, detail: String },
    #[error(
        "kitchen assets at {path}: {detail}. Fix: run `cargo xtask setup` (or point MOSAUD_ASSETS at the asset folder it creates)"
    )]
    Assets { path: PathBuf, detail: String },
    #[error("invalid environment configuration: {0}")]
    Config(String),
    #[error("MuJoCo error: {0}")]
    Simulator(String),
}

/// Errors of config loading; `Display` names the file and the offending key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("config file {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("config file {path}: field `{field}`: {message}")]
    Invalid { path: PathBuf, field: String, message: String },
    #[error("--set {set}: {message}")]
    Override { set: String, message: String },
}

/// Errors of checkpoint I/O; `Display` names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    // The OS's reason is in the message and not marked as the error's source, so that a
    // report of the whole chain (`{:#}`) says it once.
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: std::io::Error },
    #[error("cannot read {path}: {reason}")]
    Read { path: PathBuf, reason: std::io::Error },
    #[error("checkpoint {path}: {detail}")]
    Format { path: PathBuf, detail: String },
    #[error("checkpoint {path} is missing tensor `{name}`; it was written by another model or version")]
    MissingTensor { path: PathBuf, name: String },
    #[error(
        "checkpoint {path}: tensor `{name}` has shape {got:?}, this model expects {want:?}; it was written with another configuration"
    )]
    TensorShape { path: PathBuf, name: String, got: Vec<i64>, want: Vec<i64> },
    #[error(
        "checkpoint {path} has format version {found}; this build reads versions up to {supported}. Fix: use the mosaud release that wrote it, or start the run over"
    )]
    Version { path: PathBuf, found: i64, supported: i64 },
}
