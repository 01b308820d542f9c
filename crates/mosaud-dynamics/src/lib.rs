//! # mosaud-dynamics
//!
//! The skill dynamics model of MoSAUD, D(s, ã) → ŝ_{t+H}: where a skill held for H = 4 env
//! steps leads, used by the CEM planner to roll candidate skill sequences forward
//! (`reference-algorithm.md` §4 row "Dynamics D", §5.4, §9.2).
//!
//! - [`config`]: [`DynamicsConfig`] (`[dynamics]`, with `[dynamics.pretrain]`), reference
//!   defaults, a `validate` that names the key.
//! - [`model`]: [`ResidualDynamics`], `[s ‖ ã] → MLP → Δ`, ŝ = s + Δ, with its own Adam;
//!   implements [`mosaud_core::SkillDynamics`] and [`mosaud_core::Checkpointable`].
//! - [`offline`]: [`pretrain_offline`] on the skill-labelled chunks, with an episode-wise
//!   validation split ([`split_by_episode`]), early stopping and the copy-state baseline.
//! - [`checkpoint`]: [`save_checkpoint`] / [`load_checkpoint`], tied to the fingerprint of
//!   the skill checkpoint whose labels trained D.
//! - [`state_groups`]: the kitchen observation's robot and per-object index groups and
//!   [`group_errors`], to see which part of the state D gets wrong.
//! - [`report`]: the k-step open-loop error of D along chains of consecutive labelled
//!   chunks ([`build_chains`], [`rollout`], [`open_loop_errors`]) beside the copy-state
//!   baseline (`mosaud dynamics report`).
//!
//! **Reference and paper.** The network, its initialisation, the loss, the optimiser (AdamW
//! with decay 0) and the online update — one step per skill step from env step 5,000 on the
//! 5,120-row combined offline + online batch, §7.2 step 9 — are the reference code's
//! (aarontrinh02/MoSAUD, `train_finetuning_mosaud.py`), which trains D online only. Training
//! it offline as well is the paper's (§10.1: "trained … at the same time" as the skill VAE);
//! both are switches (`dynamics.offline`, `dynamics.online`), on by default. The offline
//! schedule (split, batch size, early stopping) is this project's: neither source gives one.
//! When D learns online is decided by the online loop; this crate only offers the update.
//!
//! **Contract.** `s [B,S]` (S = 30, no normalisation), skills `[B,Z]` (Z = 8) in **tanh
//! space**; `predict` runs in eval mode (no dropout) without gradients; `update` runs in
//! train mode with dropout drawn from torch's generator. A checkpointed model (weights and
//! Adam state) continues bit for bit.

pub mod checkpoint;
pub mod config;
pub mod model;
pub mod offline;
pub mod report;
pub mod state_groups;

pub use checkpoint::{
    DynamicsCheckpointError, DynamicsCheckpointMeta, load_checkpoint, load_checkpoint_into, read_meta, save_checkpoint,
};
pub use config::{DynamicsConfig, InvalidDynamicsConfig, OfflinePretrainConfig};
pub use model::ResidualDynamics;
pub use offline::{EvalPoint, OfflineError, OfflineReport, pretrain_offline, split_batch, split_by_episode};
pub use report::{
    Depth, GroupedMse, KStepErrors, Rollout, Window, build_chains, grouped_mse, open_loop_errors, rollout,
};
pub use state_groups::{KITCHEN_GROUPS, StateGroup, group_errors, group_means};
