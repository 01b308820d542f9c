//! # mosaud-kernels
//!
//! The pure-Rust numerical kernels of mosaud's CPU fast paths, over plain `f32` (or bf16-bit) slices. They
//! live apart from `mosaud-nn` (which re-exports them under the same module names) because
//! `mosaud-nn` links libtorch, which Miri cannot run; this crate has no dependencies, so
//! `cargo +nightly miri test -p mosaud-kernels` (`.ci/miri`) checks its `unsafe` code.
//!
//! - [`gru_cell`]: fused GRU cell kernels (forward/backward of one row).
//! - [`fast_math`]: vectorisable f32 `exp`, `sigmoid`, `tanh` for those kernels.
//! - [`raw_rows`]: disjoint mutable rows of one buffer, for loops that write rows from several
//!   threads (the view `mosaud_nn::tensor_memory` builds over a tensor's memory).
//! - [`norm_relu`]: LayerNorm + per-row scale and offset + ReLU in one pass over a row (the
//!   critic ensemble's hidden layer in inference), for f32 or [`bf16`] storage;
//!   [`norm_relu_grad`]: the same in training (forward keeping its statistics, backward).

pub mod bf16;
pub mod fast_math;
pub mod gru_cell;
mod multiversion;
pub mod norm_relu;
pub mod norm_relu_grad;
pub mod raw_rows;
