//! # mosaud-sac
//!
//! The high-level SAC over skills of SUPE/MoSAUD (`reference-algorithm.md` §4, §5.1, §5.2):
//! a tanh-Gaussian actor over the 8-d tanh-space skill, ten critics with LayerNorm computed
//! as one batched ensemble, target critics (Polyak after every critic step), a random
//! 2-of-10 min in the backup with no entropy term, the actor on the mean of all ten, and a
//! learned temperature from α = 1 towards entropy −Z/2.
//!
//! [`SacAgent`] holds the state and implements [`mosaud_core::SkillPolicy`],
//! [`mosaud_core::ValueFunction`] and [`mosaud_core::Checkpointable`]; [`update`] holds the
//! updates as functions that take the agent and a batch and return metrics.
//!
//! Shapes: `s [B, S]`, skills `[B, Z]` in tanh space (−1, 1), Q-values `[E, B]`.
//!
//! The actor's and critics' matmuls run in fp32 or, with `precision = "bf16"`, in bf16 on the
//! CPU's AMX units with fp32 master weights, losses and checkpoints (docs/precision.md).

pub mod actor;
pub mod actor_copy;
pub mod agent;
pub mod bench;
mod bench_eager;
pub mod bench_profile;
pub mod config;
pub mod ensemble;
pub mod update;

pub use actor_copy::{ActorCopy, FrozenGaussianMlp};
pub use agent::SacAgent;
pub use config::SacConfig;
pub use ensemble::CriticEnsemble;
