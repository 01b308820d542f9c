//! # mosaud-nn
//!
//! Small network pieces over `tch` that several model crates share, written once so that the
//! reference's initialisations and numerics (Flax defaults) are the same everywhere.
//!
//! - [`init`]: Flax/JAX initialisers (xavier-uniform, variance scaling, lecun-normal).
//! - [`mlp`]: a configurable MLP (hidden sizes, activation, LayerNorm with eps, dropout).
//! - [`adam`]: Adam/AdamW with checkpointable state, golden-tested against torch.

pub mod adam;
pub mod init;
pub mod mlp;

pub use adam::{Adam, AdamConfig, AdamStateError};
pub use init::Init;
pub use mlp::{Activation, Mlp, MlpConfig};
