//! What a replay runs: the actions, the skill space and the start of each episode.

/// Where each low-level action comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionSource {
    /// The skill decoder's mean action (the default).
    #[default]
    DecoderMean,
    /// An action sampled from the skill decoder (as the reference's evaluation does), drawn
    /// from torch's generator seeded from [`ReplayOptions::seed`].
    DecoderSample,
    /// The demo's recorded actions, open loop: the baseline. With the demos' noise seeds this
    /// reproduces every recorded observation bit for bit (checked and reported).
    Demo,
}

/// Which skill the decoder is given for a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SkillSpace {
    /// The encoder's raw posterior mean (the default).
    #[default]
    Raw,
    /// The online agent's view: clip(tanh(posterior mean), ±(1 − 1e-5)) decoded through
    /// atanh, so posterior means beyond ±6.1 are clipped (what the online phase can express).
    Tanh,
}

/// A replay's settings; each field mirrors a flag of `mosaud skills replay`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayOptions {
    /// Replay the first this many episodes (`--episodes`); at least 1.
    pub episodes: usize,
    /// `--sample`, `--demo-actions`.
    pub actions: ActionSource,
    /// `--tanh-space`.
    pub skill_space: SkillSpace,
    /// Ignore the dataset's per-episode noise seeds (`--fresh-noise`): reset with
    /// `seed + e` and `set_state` to the demo's first recorded qpos at zero velocity.
    pub fresh_noise: bool,
    /// Seed of torch's sampling, and with fresh noise of the env's observation noise
    /// (episode e uses `seed + e`) (`--seed`).
    pub seed: u64,
    /// Record the replay's and the demo's qpos after every step (`--trace`).
    pub trace: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            episodes: 10,
            actions: ActionSource::default(),
            skill_space: SkillSpace::default(),
            fresh_noise: false,
            seed: 0,
            trace: false,
        }
    }
}

impl ReplayOptions {
    /// The actions, in words (e.g. "mean decoder actions").
    pub fn describe_actions(&self) -> &'static str {
        match self.actions {
            ActionSource::Demo => "the demos' own actions, open loop",
            ActionSource::DecoderSample => "sampled decoder actions",
            ActionSource::DecoderMean => "mean decoder actions",
        }
    }

    /// The skills given to the decoder, in words; `None` when the demo's actions are replayed.
    pub fn describe_skills(&self) -> Option<&'static str> {
        match (self.actions, self.skill_space) {
            (ActionSource::Demo, _) => None,
            (_, SkillSpace::Tanh) => Some("skills through tanh space (clipped at ±(1 − 1e-5))"),
            (_, SkillSpace::Raw) => Some("skills = raw posterior means"),
        }
    }
}
