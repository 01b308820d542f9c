//! Shared value types: low-level transitions and skill transitions (plain vectors; the
//! tensor batches built from them live in `mosaud-core`).

/// One low-level env step.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    pub observation: Vec<f32>,
    pub action: Vec<f32>,
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub next_observation: Vec<f32>,
}

/// One high-level step: a skill held for up to H env steps.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillTransition {
    /// s_t, length S.
    pub observation: Vec<f32>,
    /// The executed skill in tanh space, length Z.
    pub skill: Vec<f32>,
    /// Σ_k γ^k r_{t+k} over the steps actually run (fewer than H if the episode ended inside).
    pub reward: f32,
    /// 0 if the episode terminated inside the skill (no bootstrap), else 1.
    pub mask: f32,
    /// The episode ended (terminated or truncated) inside this skill.
    pub done: bool,
    /// s_{t+H} (or the last observation if the episode ended earlier), length S.
    pub next_observation: Vec<f32>,
}
