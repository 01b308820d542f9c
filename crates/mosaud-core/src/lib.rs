//! # mosaud-core
//!
//! The model traits every mosaud model crate implements (ripgrep-style: a small crate that
//! the implementations depend on), with their contracts, and the tch-bound helpers they
//! share: tensor batches, tensor files, the [`Checkpointable`] state contract, torch
//! seeding. What needs no tensors (the [`Env`] contract, errors, seeding, the RNG, config
//! loading, atomic I/O, metrics) is in `mosaud-base`, re-exported here.
//!
//! ## Conventions shared by every trait
//! - **Shapes.** `B` = batch, `S` = agent observation dim (30 for kitchen: the goal block is
//!   dropped), `A` = low-level action dim (9), `Z` = skill dim (8), `H` = skill horizon (4).
//!   Tensors are `f32` on the device the implementation was built for.
//! - **Skills cross crate boundaries in tanh space**: a skill `ã` lies in
//!   `[-1 + 1e-5, 1 - 1e-5]^Z` ([`tanh_space`]). Only a skill decoder ever sees the raw
//!   Gaussian latent `z = atanh(ã)`.
//! - **RNG ownership.** Network sampling (VAE, SAC actor, planner noise, dropout) draws from
//!   libtorch's generator, seeded once per run by [`torch_setup::seed_torch`]. Environments
//!   own a separate RNG ([`mosaud_base::rng`]) seeded through [`Env::reset`]; nothing in an
//!   environment touches torch's RNG, so adding an evaluation episode never shifts the
//!   training noise and vice versa.
//! - **State.** Every learned component implements [`Checkpointable`], so a run's whole
//!   state can be saved and resumed bit for bit.
//! - **Errors** name the file, field or value at fault and say how to fix it.

pub mod checkpoint;
pub mod dynamics;
pub mod imagination;
pub mod planner;
pub mod policy;
pub mod reward;
pub mod sampling;
pub mod skill;
pub mod state;
pub mod tanh_space;
pub mod torch_setup;
pub mod types;

pub use mosaud_base::{atomic, config, dir_lock, env, error, hash, kitchen_dims, metrics, rng, seed};

pub use dynamics::SkillDynamics;
pub use mosaud_base::{CheckpointError, ConfigError, Env, EnvError, Metrics, Step};
pub use planner::{Plan, Planner, PlanningModels};
pub use policy::{SkillPolicy, ValueFunction};
pub use reward::{NoveltyBonus, Optimism, OptimisticReward, RewardModel};
pub use skill::SkillModel;
pub use state::{Checkpointable, StateReader};
pub use types::{SkillBatch, SkillTransition, Transition};
