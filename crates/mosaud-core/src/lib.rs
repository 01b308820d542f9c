//! # mosaud-core
//!
//! The small crate every other mosaud crate depends on (ripgrep-style): traits with their
//! contracts, the shared value types, and a few helpers that must behave the same everywhere
//! (seeding, config loading, atomic checkpoint I/O). It knows nothing about MuJoCo.
//!
//! ## Conventions shared by every trait
//! - **Shapes.** `B` = batch, `S` = agent observation dim (30 for kitchen: the goal block is
//!   dropped), `A` = low-level action dim (9), `Z` = skill dim (8), `H` = skill horizon (4).
//!   Tensors are `f32` on the device the implementation was built for.
//! - **Skills cross crate boundaries in tanh space**: a skill `ã` lies in
//!   `[-1 + 1e-5, 1 - 1e-5]^Z` ([`tanh_space`]). Only a skill decoder ever sees the raw
//!   Gaussian latent `z = atanh(ã)`.
//! - **RNG ownership.** Network sampling (VAE, SAC actor, planner noise, dropout) draws from
//!   libtorch's generator, seeded once per run by [`seed::seed_torch`]. Environments own a
//!   separate RNG seeded through [`Env::reset`]; nothing in an environment touches torch's RNG,
//!   so adding an evaluation episode never shifts the training noise and vice versa.
//! - **Errors** name the file, field or value at fault and say how to fix it.

pub mod checkpoint;
pub mod config;
pub mod dynamics;
pub mod env;
pub mod error;
pub mod metrics;
pub mod planner;
pub mod policy;
pub mod reward;
pub mod seed;
pub mod skill;
pub mod tanh_space;
pub mod types;

pub use dynamics::SkillDynamics;
pub use env::{Env, Step};
pub use error::{CheckpointError, ConfigError, EnvError};
pub use metrics::Metrics;
pub use planner::{Planner, PlanningModels};
pub use policy::{SkillPolicy, ValueFunction};
pub use reward::OptimisticReward;
pub use skill::SkillModel;
pub use types::{SkillBatch, SkillTransition, Transition};
