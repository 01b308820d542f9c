//! # mosaud-skills
//!
//! Offline skill learning as in SUPE (OPAL-style trajectory VAE), `reference-algorithm.md` §3.
//!
//! - [`config`]: one serde struct per component ([`SkillsConfig`], [`ChunkConfig`],
//!   [`LabelConfig`], [`PretrainConfig`]); every number a key, reference defaults.
//! - [`gru`]: a stacked bidirectional GRU in Flax `GRUCell` form (equal to torch's `nn.GRU`).
//! - [`encoder`], [`gaussian_mlp`], [`gaussian`], [`vae`]: posterior q(z|s,a), state prior
//!   p(z|s0), skill decoder π(a|s,z), the loss; [`SkillVae`] implements
//!   [`mosaud_core::SkillModel`].
//! - [`chunks`], [`sampler`]: which H-step windows are chunks (inside one episode by default;
//!   the reference's boundary-crossing rule behind `skills.chunks.cross_episode_boundaries`)
//!   and batch sampling without replacement.
//! - [`trainer`], [`checkpoint`]: pretraining with validation, CSV output and exact resume
//!   (the keys that may change on resume: [`mosaud_core::config::ResumeRules`] on each config),
//!   or an in-memory training state for benchmarks.
//! - [`data_match`]: whether a skill checkpoint may serve a dataset (its own, or one with the
//!   same training inputs: kitchen-partial and kitchen-mixed).
//! - [`labels`]: posterior-mean skill labels of every chunk for the online phase, cached.
//! - [`cost`]: analytic FLOPs of a training step, for benchmark reports.
//! - [`bench`]: the pretraining and labelling benchmark (`mosaud skills bench`).
//! - [`synthetic`]: kitchen-shaped synthetic data for tests and benchmarks.
//!
//! Shapes: `obs [B,H,S]`, `actions [B,H,A]`, skills `[B,Z]`. Skills leave this crate in
//! **tanh space** (`mosaud_core::tanh_space`); only the decoder sees raw latents.

pub mod bench;
pub mod checkpoint;
pub mod chunks;
pub mod config;
pub mod cost;
pub mod data_match;
pub mod device;
pub mod encoder;
pub mod fingerprint;
pub mod gaussian;
pub mod gaussian_mlp;
pub mod gru;
pub mod labels;
pub mod sampler;
pub mod synthetic;
pub mod trainer;
pub mod vae;

pub use checkpoint::{CheckpointMeta, load_skill_model};
pub use config::{ChunkConfig, LabelConfig, Preset, PretrainConfig, SkillsConfig};
pub use labels::{label_dataset, labels_cached};
pub use trainer::{LogRow, PretrainError, Pretrainer};
pub use vae::{SkillVae, VaeLoss};
