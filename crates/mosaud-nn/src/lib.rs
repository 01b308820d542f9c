//! # mosaud-nn
//!
//! Small network pieces over `tch` that several model crates share, written once so that the
//! reference's initialisations and numerics (Flax defaults) are the same everywhere.
//!
//! - [`init`]: Flax/JAX initialisers (xavier-uniform, variance scaling, lecun-normal).
//! - [`mlp`]: a configurable MLP (hidden sizes, activation, LayerNorm with eps, dropout).
//! - [`norm_relu`]: the critic ensemble's LayerNorm + per-member affine + ReLU in one pass,
//!   in place, for inference (f32 or bf16); [`norm_relu_grad`]: the same for training
//!   (forward keeping its statistics, hand-written backward).
//! - [`grad`]: storing the gradients of hand-written backward passes where autograd would.
//! - [`adam`]: Adam/AdamW with checkpointable state, golden-tested against torch.
//! - [`lr_schedule`]: learning-rate factors by step (constant, as the reference, or a decay).
//! - [`polyak`]: Polyak averaging of weights (EMA of a model; SAC's target networks).
//! - [`gru_cell`]: fused GRU cell kernels (forward/backward of one row) over f32 slices.
//! - [`fast_math`]: vectorisable f32 `exp`, `sigmoid`, `tanh` for those kernels.
//!   (These two are `mosaud-kernels`' modules, re-exported: a crate without libtorch, so
//!   their tests run under Miri.)
//! - [`tensor_memory`]: raw views of a CPU tensor's memory for those fast paths (`unsafe`,
//!   with their contract in `# Safety`; empty tensors and bounds handled).
//! - [`omp`]: loops on libtorch's own OpenMP threads (for the fused kernels' rows).
//! - [`heap`]: keep freed tensor memory in the process (glibc `mallopt`), so eager op chains
//!   on MiB-sized activations do not fault in fresh pages at every op.
//! - [`precision`]: fp32 or bf16 matmuls (`Precision`, issue 20) and the run-time check for
//!   the CPU's AMX-BF16 units that bf16 needs; [`precision_check`]: comparing a network's bf16
//!   path with its fp32 one against the rounding model (for the networks' tests).
//! - [`subnormals`]: flush-to-zero mode of the calling thread for CPU training (subnormal
//!   arithmetic is slow), switched in a small C shim.

pub mod adam;
pub mod grad;
pub mod heap;
pub mod init;
pub mod lr_schedule;
pub mod mlp;
pub mod norm_relu;
pub mod norm_relu_grad;
pub mod omp;
pub mod polyak;
pub mod precision;
pub mod precision_check;
pub mod subnormals;
pub mod tensor_memory;

pub use mosaud_kernels::{fast_math, gru_cell};

pub use adam::{Adam, AdamConfig};
pub use init::Init;
pub use lr_schedule::{LrSchedule, LrScheduleKind};
pub use mlp::{Activation, Mlp, MlpConfig};
pub use polyak::polyak_update;
pub use precision::Precision;
