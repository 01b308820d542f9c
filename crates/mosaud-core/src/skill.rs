//! The skill model contract: an offline-learned latent skill space (SUPE/OPAL VAE).

use tch::Tensor;

/// A frozen skill model as the online phase uses it.
///
/// Shapes: `obs [B, H, S]`, `actions [B, H, A]`, `s [B, S]`, skills `[B, Z]` in **tanh space**.
/// Sampling methods draw from torch's RNG (see the crate docs). All methods run without
/// gradient tracking, in eval mode.
pub trait SkillModel {
    /// Skill dimension `Z`.
    fn skill_dim(&self) -> usize;
    /// Steps per skill `H`.
    fn horizon(&self) -> usize;
    /// Agent observation dimension `S`.
    fn observation_dim(&self) -> usize;
    /// Low-level action dimension `A`.
    fn action_dim(&self) -> usize;

    /// Labels chunks with `to_tanh(posterior mean)`: `obs [B,H,S]`, `actions [B,H,A]` → `[B,Z]`.
    fn label(&self, obs: &Tensor, actions: &Tensor) -> Tensor;

    /// A skill from the state prior p(z|s): `s [B,S]` → `[B,Z]` tanh space; the mean when
    /// `deterministic`.
    fn prior_skill(&self, s: &Tensor, deterministic: bool) -> Tensor;

    /// Low-level action from the skill policy π(a|s,z): `s [B,S]`, `skill [B,Z]` (tanh space,
    /// converted with `from_tanh` inside) → `[B,A]` clipped to `[-1, 1]`; the mean when
    /// `deterministic`, a sample otherwise.
    fn act(&self, s: &Tensor, skill: &Tensor, deterministic: bool) -> Tensor;
}
