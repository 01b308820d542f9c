//! The skill dynamics contract: D(s, ã) → ŝ_{t+H}.

use crate::types::SkillBatch;
use mosaud_base::metrics::Metrics;
use tch::Tensor;

/// A learned model of where a skill leads.
///
/// `predict`: `s [B,S]`, `skill [B,Z]` (tanh space) → `ŝ_{t+H} [B,S]`, in eval mode (no
/// dropout) and without gradients. `update`: one optimiser step on the batch's
/// `(obs, skills) → next_obs` pairs; returns metrics under `training/dynamics*`.
pub trait SkillDynamics {
    fn predict(&self, s: &Tensor, skill: &Tensor) -> Tensor;
    fn update(&mut self, batch: &SkillBatch) -> Metrics;
}
