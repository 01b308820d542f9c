//! `[online]`: the online loop's schedule (`reference-algorithm.md` §6, §7). Defaults are the
//! reference's kitchen values (the `paper` preset).

pub use crate::presets::OnlinePreset;
use mosaud_base::config::ResumeRules;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The online run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnlineConfig {
    /// Run folder: `config.toml`, `metrics.csv`, `eval.csv`, `checkpoint/`.
    #[serde(default = "d_out_dir")]
    pub out_dir: PathBuf,
    /// Master seed: the training env's noise, torch's generator and the batch sampler get
    /// streams derived from it; the eval env uses seed + 42.
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Env steps of the whole run (may change on resume, to extend it).
    #[serde(default = "d_max_env_steps")]
    pub max_env_steps: u64,
    /// Env steps of prior skills before SAC, RM (and dynamics) updates start.
    #[serde(default = "d_start_training")]
    pub start_training: u64,
    /// Env step from which the RND predictor is updated (the bonus is added from
    /// `start_training` on, from the untrained predictor).
    #[serde(default = "d_rnd_start")]
    pub rnd_start: u64,
    /// Transitions per SAC minibatch.
    #[serde(default = "d_batch_size")]
    pub batch_size: usize,
    /// Critic steps (minibatches) per update round.
    #[serde(default = "d_utd")]
    pub utd_ratio: usize,
    /// Update rounds per skill step.
    #[serde(default = "d_updates_per_step")]
    pub updates_per_step: usize,
    /// Share of offline (labelled, relabelled) rows in each minibatch.
    #[serde(default = "d_offline_ratio")]
    pub offline_ratio: f64,
    /// Online replay capacity, in skill transitions.
    #[serde(default = "d_replay_capacity")]
    pub replay_capacity: usize,
    /// Env steps between evaluations (env step 0 included).
    #[serde(default = "d_eval_interval")]
    pub eval_interval: u64,
    #[serde(default = "d_eval_episodes")]
    pub eval_episodes: usize,
    /// Threads for the evaluation episodes (may change on resume).
    #[serde(default = "d_eval_threads")]
    pub eval_threads: usize,
    /// Write a checkpoint at the first episode end after this many skill steps since the
    /// last one (may change on resume).
    #[serde(default = "d_checkpoint_every")]
    pub checkpoint_every: u64,
    /// Skill steps between rows of `metrics.csv` (may change on resume).
    #[serde(default = "d_log_every")]
    pub log_every: u64,
    /// Torch intra-op threads; 0: libtorch's default (may change on resume).
    #[serde(default)]
    pub threads: usize,
    /// `none` (SUPE: the actor picks every skill) or a planner's name (`cem`, `mppi`: MoSAUD), resolved
    /// by the caller (`mosaud_config::planners`), never by this loop.
    #[serde(default = "d_planner")]
    pub planner: String,
    /// Env step from which the planner picks the skills (the actor before it). The reference
    /// fixes it at 20,000 in the code; the paper's Algorithm 1 plans at every step.
    #[serde(default = "d_planner_start")]
    pub planner_start: u64,
    /// Who picks the skills: the SAC actor (the method), or the VAE prior throughout with no
    /// learning at all (the no-learning baseline).
    #[serde(default)]
    pub policy: HighLevelPolicy,
    /// Who picks the skills in evaluation: `actor` (its tanh(mean), the reference §12),
    /// `planner` (MoSAUD runs only, from `planner_start` on, the actor before; its output
    /// noise included, as in training) or `planner_noise_free` (the same without the output
    /// noise: [`Plan::centre`](mosaud_core::Plan), as TD-MPC2 evaluates).
    #[serde(default)]
    pub eval_policy: EvalPolicy,
    /// Every this many evaluations (the one at env step 0 included), record the first
    /// evaluation episode as a GIF into `videos/` and the TensorBoard event file
    /// (`mosaud-render`: needs EGL, see `cargo xtask doctor`); 0 = off. Training is the same
    /// either way (may change on resume). Left out of saved configs while 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub video_every: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// `online.eval_policy`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalPolicy {
    #[default]
    Actor,
    Planner,
    PlannerNoiseFree,
}

/// Which of a [`Plan`](mosaud_core::Plan)'s skills an evaluation executes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanOutput {
    /// `skill`: the output noise included, as training executes it.
    Sampled,
    /// `centre`: the decision without the output noise.
    NoiseFree,
}

impl EvalPolicy {
    /// The config spelling (`online.eval_policy = "…"`).
    pub fn name(self) -> &'static str {
        match self {
            EvalPolicy::Actor => "actor",
            EvalPolicy::Planner => "planner",
            EvalPolicy::PlannerNoiseFree => "planner_noise_free",
        }
    }

    /// The planner's output this policy executes; `None` for the actor.
    pub fn plan_output(self) -> Option<PlanOutput> {
        match self {
            EvalPolicy::Actor => None,
            EvalPolicy::Planner => Some(PlanOutput::Sampled),
            EvalPolicy::PlannerNoiseFree => Some(PlanOutput::NoiseFree),
        }
    }
}

/// `online.policy`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HighLevelPolicy {
    /// Prior skills before `start_training`, then the SAC actor; evaluation with its tanh(mean).
    #[default]
    Sac,
    /// Skills sampled from the VAE prior p(z | s) in every phase and in evaluation; no SAC,
    /// reward-model or RND updates (the baseline "skills from the prior only").
    Prior,
}

impl HighLevelPolicy {
    /// Whether this policy learns (SAC, r̂/m̂ and RND updates).
    pub fn learns(self) -> bool {
        self == HighLevelPolicy::Sac
    }
}

fn d_out_dir() -> PathBuf {
    PathBuf::from("runs/online")
}
fn d_seed() -> u64 {
    1
}
fn d_max_env_steps() -> u64 {
    300_000
}
fn d_start_training() -> u64 {
    5_000
}
fn d_rnd_start() -> u64 {
    10_000
}
fn d_batch_size() -> usize {
    256
}
fn d_utd() -> usize {
    20
}
fn d_updates_per_step() -> usize {
    4
}
fn d_offline_ratio() -> f64 {
    0.5
}
fn d_replay_capacity() -> usize {
    300_000
}
fn d_eval_interval() -> u64 {
    10_000
}
fn d_eval_episodes() -> usize {
    10
}
fn d_eval_threads() -> usize {
    2
}
fn d_checkpoint_every() -> u64 {
    1_000
}
fn d_log_every() -> u64 {
    100
}
fn d_planner() -> String {
    "none".into()
}
fn d_planner_start() -> u64 {
    20_000
}

impl Default for OnlineConfig {
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

impl ResumeRules for OnlineConfig {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str] =
        &["max_env_steps", "eval_threads", "checkpoint_every", "log_every", "threads", "out_dir", "video_every"];
}

/// A value out of range, naming the key.
#[derive(Debug, thiserror::Error)]
#[error("`online.{key}` = {value}: {why}")]
pub struct InvalidOnlineConfig {
    pub key: &'static str,
    pub value: String,
    pub why: String,
}

impl OnlineConfig {
    /// The planner output the evaluation at `env_step` executes: `online.eval_policy`'s, from
    /// `planner_start` on and only when an actor is trained; `None` when it plays the actor
    /// (or, for `online.policy = "prior"`, the prior).
    pub fn eval_plan_output(&self, env_step: u64) -> Option<PlanOutput> {
        self.eval_policy.plan_output().filter(|_| self.policy.learns() && env_step >= self.planner_start)
    }

    /// Offline and online rows of one round: `(batch · utd · ratio, the rest)`.
    pub fn round_rows(&self) -> (usize, usize) {
        let total = self.batch_size * self.utd_ratio;
        let offline = (total as f64 * self.offline_ratio).round() as usize;
        (offline, total - offline)
    }

    /// Checks ranges; names the key. `horizon` is the skill length H (env steps per skill).
    pub fn validate(&self, horizon: usize) -> Result<(), InvalidOnlineConfig> {
        let bad = |key, value: &dyn std::fmt::Display, why: String| {
            Err(InvalidOnlineConfig { key, value: value.to_string(), why })
        };
        let h = horizon as u64;
        if h == 0 {
            let why = "must be multiples of the skill horizon, and `skills.horizon` is 0 (it must be at least 1)";
            return bad("start_training / rnd_start / planner_start / eval_interval", &"…", why.into());
        }
        if self.batch_size == 0 || self.utd_ratio == 0 || self.updates_per_step == 0 {
            return bad("batch_size / utd_ratio / updates_per_step", &"0", "must be at least 1".into());
        }
        if !(0.0..1.0).contains(&self.offline_ratio) {
            return bad("offline_ratio", &self.offline_ratio, "must be in [0, 1)".into());
        }
        let (off, on) = self.round_rows();
        if self.offline_ratio > 0.0 && (off % self.utd_ratio != 0 || on % self.utd_ratio != 0 || off != on) {
            return bad(
                "offline_ratio",
                &self.offline_ratio,
                format!("the interleaved batches need equal offline and online halves (here {off} and {on}): use 0.5"),
            );
        }
        for (key, v) in [
            ("start_training", self.start_training),
            ("rnd_start", self.rnd_start),
            ("planner_start", self.planner_start),
            ("eval_interval", self.eval_interval),
        ] {
            if v % h != 0 {
                return bad(key, &v, format!("must be a multiple of the skill horizon {h}"));
            }
        }
        if self.eval_interval == 0 {
            return bad("eval_interval", &0, "must be at least one skill step".into());
        }
        if self.planner_start < self.start_training {
            return bad(
                "planner_start",
                &self.planner_start,
                format!(
                    "must not be before start_training ({}): the planner needs the learned models",
                    self.start_training
                ),
            );
        }
        if self.rnd_start < self.start_training {
            return bad(
                "rnd_start",
                &self.rnd_start,
                format!("must not be before start_training ({})", self.start_training),
            );
        }
        if self.replay_capacity == 0 || self.eval_episodes == 0 || self.checkpoint_every == 0 || self.log_every == 0 {
            return bad(
                "replay_capacity / eval_episodes / checkpoint_every / log_every",
                &"0",
                "must be at least 1".into(),
            );
        }
        if self.planner.trim().is_empty() {
            return bad("planner", &"\"\"", "name a planner (\"cem\") or \"none\" for SUPE".into());
        }
        if self.eval_policy.plan_output().is_some() && (self.planner == "none" || !self.policy.learns()) {
            return bad(
                "eval_policy",
                &format!("\"{}\"", self.eval_policy.name()),
                "needs a planner (`online.planner`) and `online.policy = \"sac\"`; use \"actor\"".into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_policy_names_are_the_config_spelling() {
        for p in [EvalPolicy::Actor, EvalPolicy::Planner, EvalPolicy::PlannerNoiseFree] {
            let v = toml::Value::try_from(std::collections::BTreeMap::from([("p", p)])).unwrap();
            assert_eq!(v["p"].as_str(), Some(p.name()));
        }
    }

    #[test]
    fn defaults_are_the_reference_and_presets_validate() {
        let c = OnlineConfig::default();
        assert_eq!((c.max_env_steps, c.start_training, c.rnd_start), (300_000, 5_000, 10_000));
        assert_eq!((c.batch_size, c.utd_ratio, c.updates_per_step, c.offline_ratio), (256, 20, 4, 0.5));
        assert_eq!(c.round_rows(), (2_560, 2_560));
        c.validate(4).unwrap();
        for p in [OnlinePreset::Smoke, OnlinePreset::Cpu, OnlinePreset::Paper] {
            let mut c = OnlineConfig::default();
            p.apply(&mut c);
            c.validate(4).unwrap_or_else(|e| panic!("{p:?}: {e}"));
        }
        let e = OnlineConfig { start_training: 5_001, ..c.clone() }.validate(4).unwrap_err().to_string();
        assert!(e.contains("online.start_training"), "{e}");
        let e = OnlineConfig { planner_start: 4_000, ..c.clone() }.validate(4).unwrap_err().to_string();
        assert!(e.contains("online.planner_start") && e.contains("start_training"), "{e}");
        let e = OnlineConfig { planner: " ".into(), ..c.clone() }.validate(4).unwrap_err().to_string();
        assert!(e.contains("online.planner"), "{e}");
        for eval_policy in [EvalPolicy::Planner, EvalPolicy::PlannerNoiseFree] {
            let e = OnlineConfig { eval_policy, ..c.clone() }.validate(4).unwrap_err().to_string();
            assert!(e.contains("online.eval_policy") && e.contains("online.planner"), "{e}");
        }
        let e = OnlineConfig::default().validate(0).unwrap_err().to_string();
        assert!(e.contains("`skills.horizon` is 0"), "{e}");
    }
}
