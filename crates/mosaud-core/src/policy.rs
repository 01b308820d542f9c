//! What a planner needs from the high-level agent: a skill policy and a value function.

use tch::Tensor;

/// The high-level skill policy π_hi(ã|s): `s [B,S]` → `[B,Z]` tanh space.
pub trait SkillPolicy {
    /// A sample (torch RNG).
    fn sample(&self, s: &Tensor) -> Tensor;
    /// The deterministic action, tanh(mean).
    fn mode(&self, s: &Tensor) -> Tensor;
}

/// An ensemble of critics Q_i(s, ã): `s [B,S]`, `skill [B,Z]` → `[E,B]`, no gradients.
pub trait ValueFunction {
    fn q_values(&self, s: &Tensor, skill: &Tensor) -> Tensor;
}
