//! # mosaud-nn
//!
//! Small network pieces over `tch` that several model crates share, written once so that the
//! reference's initialisations and numerics (Flax defaults) are the same everywhere.
//!
//! - [`init`]: Flax/JAX initialisers (xavier-uniform, variance scaling, lecun-normal).
//! - [`mlp`]: a configurable MLP (hidden sizes, activation, LayerNorm with eps, dropout).

pub mod init;
pub mod mlp;

pub use init::Init;
pub use mlp::{Activation, Mlp, MlpConfig};
