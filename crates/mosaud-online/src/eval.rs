//! The evaluation protocol (`reference-algorithm.md` §12): episodes on the D4RL eval env
//! (the run's `[env]` with [`RewardMode::Online`]: 1 per first completion of a target task,
//! the episode ends when all are done), a deterministic high level and a sampled decoder.
//!
//! The policy of one episode: every H = `vae.horizon()` env steps the high level picks the
//! skill `ã = tanh(μ(s))` (tanh space, [`ActorCopy::mode`] at `obs[..S]`; for the no-learning
//! baseline, [`evaluate_prior`], a sample `ã = to_tanh(μ_p + σ_p·ε)` of the VAE prior); each env step takes
//! the decoder's **sampled** action `a = clip(μ_a + exp(log σ_a)·ε, −1, 1)` with
//! `(μ_a, log σ_a) = decode(obs[..S_vae], from_tanh(ã))`.
//!
//! RNG ownership: ε comes from one [`Xoshiro256`] per episode, seeded by
//! `derive_seed(episode_seed, "eval/decoder")` (the prior's by `"eval/prior"`), drawn in action order, one
//! [`RandomStream::normal`] per action entry per step. The env's reset noise comes from the
//! same episode seed. Nothing is drawn from torch's RNG, neither in the episodes nor in
//! building the per-thread network copies, so an evaluation leaves the training run's torch
//! stream alone, and its results depend only on the seeds and the weights: identical for any
//! thread count (episodes run in parallel with [`mosaud_env::evaluate`], one worker per
//! thread owning deep copies of the actor and the decoder).
//!
//! The return sums each step's reward once: unlike the reference's sliding reward window
//! (§11's eval edge case), a completion is never counted twice, so it is exactly the number
//! of target tasks completed (0..=4).

use mosaud_base::EnvError;
use mosaud_base::rng::{RandomStream, Xoshiro256};
use mosaud_base::seed::derive_seed;
use mosaud_core::Metrics;
use mosaud_core::kitchen_dims::{ACTION_DIM, AGENT_OBS_DIM};
use mosaud_core::tanh_space::{from_tanh, to_tanh};
use mosaud_env::{EpisodePolicy, EpisodeResult, EvalOptions, KitchenConfig, KitchenTask, RewardMode};
use mosaud_sac::{ActorCopy, FrozenGaussianMlp};
use mosaud_skills::SkillVae;
use mujoco_rs::prelude::MjModel;
use std::sync::{Arc, Mutex};
use tch::Tensor;

/// The reference's eval env seed is the run seed + 42.
pub const EVAL_SEED_OFFSET: u64 = 42;

/// The seeds of one evaluation's episodes: `derive_seed(run_seed + 42,
/// "eval/round{round}/episode{k}")` for k < `episodes`, distinct per round and episode (the
/// reference seeds its eval env once with seed + 42 and runs its episodes in sequence; a
/// seed per episode is what lets them run in parallel).
pub fn eval_seeds(run_seed: u64, round: u64, episodes: usize) -> Vec<u64> {
    let base = run_seed.wrapping_add(EVAL_SEED_OFFSET);
    (0..episodes).map(|k| derive_seed(base, &format!("eval/round{round}/episode{k}"))).collect()
}

/// The eval env: the run's `[env]` config with D4RL eval semantics ([`RewardMode::Online`]);
/// tasks, observation noise, time limit and substeps stay the run's.
pub fn eval_env_config(run_env: &KitchenConfig) -> KitchenConfig {
    KitchenConfig { reward_mode: RewardMode::Online, ..run_env.clone() }
}

/// The results of one evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOutcome {
    /// The caller's index of this evaluation (the `round` of [`eval_seeds`]);
    /// [`evaluate_policy`] leaves it 0 for the caller to set.
    pub round: u64,
    /// `evaluation/return`: mean episode return = mean number of target tasks completed.
    pub mean_return: f64,
    /// One per seed, in seed order.
    pub episodes: Vec<EpisodeResult>,
    /// High-level decisions (skills picked) per episode, in seed order: ⌈steps / H⌉.
    pub skill_decisions: Vec<usize>,
    /// Each target task (in the config's order) with the fraction of episodes completing it.
    pub task_rates: Vec<(KitchenTask, f64)>,
}

impl EvalOutcome {
    /// `evaluation/return`, `evaluation/return_std` (population), `evaluation/episode_length`
    /// (mean env steps), `evaluation/all_tasks_rate` and `evaluation/<task>_rate` per target
    /// task (spaces in task names become `_`, e.g. `evaluation/light_switch_rate`).
    pub fn metrics(&self) -> Metrics {
        let mut m = Metrics::new();
        let n = self.episodes.len().max(1) as f64;
        let var = self.episodes.iter().map(|e| (e.episode_return - self.mean_return).powi(2)).sum::<f64>() / n;
        m.insert("evaluation/return", self.mean_return);
        m.insert("evaluation/return_std", var.sqrt());
        m.insert("evaluation/episode_length", self.episodes.iter().map(|e| e.steps as f64).sum::<f64>() / n);
        let all = self.episodes.iter().filter(|e| self.task_rates.iter().all(|(t, _)| e.completed.contains(*t)));
        m.insert("evaluation/all_tasks_rate", all.count() as f64 / n);
        for (task, rate) in &self.task_rates {
            m.insert(format!("evaluation/{}_rate", task.name().replace(' ', "_")), *rate);
        }
        m
    }
}

/// (seed, high-level decisions) of each finished episode, filled as episodes end.
pub(crate) type DecisionLog = Arc<Mutex<Vec<(u64, usize)>>>;

/// The high level of an evaluation (each worker thread deep-copies it).
#[derive(Debug, Clone)]
pub(crate) enum HighLevel {
    /// The SAC actor's tanh(mean).
    Actor(ActorCopy),
    /// A sample of the VAE prior p(z | s).
    Prior(FrozenGaussianMlp),
}

/// One evaluation thread's policy: its own deep copies of the high level and the decoder.
pub(crate) struct Worker {
    pub(crate) high: HighLevel,
    pub(crate) decoder: FrozenGaussianMlp,
    pub(crate) horizon: usize,
    pub(crate) high_obs: usize,
    pub(crate) decoder_obs: usize,
    pub(crate) log: DecisionLog,
}

/// The state of one episode: the step, the current skill and the noise streams.
pub(crate) struct Episode {
    seed: u64,
    rng: Xoshiro256,
    prior_rng: Xoshiro256,
    t: usize,
    /// The current skill as a raw latent `from_tanh(ã)`, `[1, Z]`.
    latent: Tensor,
    decisions: usize,
    log: DecisionLog,
}

impl Drop for Episode {
    fn drop(&mut self) {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).push((self.seed, self.decisions));
    }
}

/// The decoder's sampled action `clip(μ_a + exp(log σ_a)·ε, −1, 1)` for `obs [1, S_vae]` and the
/// raw latent `[1, Z]`, one `rng.normal()` per action entry.
pub(crate) fn decoder_action(
    decoder: &FrozenGaussianMlp,
    obs: Tensor,
    latent: &Tensor,
    rng: &mut Xoshiro256,
) -> Vec<f32> {
    let (mean, log_std) = decoder.forward(&Tensor::cat(&[obs, latent.shallow_clone()], -1));
    let mean = Vec::<f32>::try_from(mean.reshape([-1])).expect("float [1, A]");
    let log_std = Vec::<f32>::try_from(log_std.reshape([-1])).expect("float [1, A]");
    let noise = mean.iter().zip(&log_std).map(|(&m, &ls)| f64::from(m) + f64::from(ls).exp() * rng.normal());
    noise.map(|a| a.clamp(-1.0, 1.0) as f32).collect()
}

pub(crate) fn row(obs: &[f32], dim: usize) -> Tensor {
    Tensor::from_slice(&obs[..dim]).unsqueeze(0)
}

impl EpisodePolicy for Worker {
    type Episode = Episode;

    fn begin(&mut self, seed: u64) -> Episode {
        Episode {
            seed,
            rng: Xoshiro256::seed_from_u64(derive_seed(seed, "eval/decoder")),
            prior_rng: Xoshiro256::seed_from_u64(derive_seed(seed, "eval/prior")),
            t: 0,
            latent: Tensor::new(),
            decisions: 0,
            log: self.log.clone(),
        }
    }

    fn act(&mut self, ep: &mut Episode, obs: &[f32]) -> Vec<f32> {
        tch::no_grad(|| {
            if ep.t.is_multiple_of(self.horizon) {
                let s = row(obs, self.high_obs);
                let skill = match &self.high {
                    HighLevel::Actor(actor) => actor.mode(&s),
                    HighLevel::Prior(prior) => {
                        let (mean, log_std) = prior.forward(&s);
                        let (mean, log_std) = (
                            Vec::<f32>::try_from(mean.reshape([-1])).expect("float [1, Z]"),
                            Vec::<f32>::try_from(log_std.reshape([-1])).expect("float [1, Z]"),
                        );
                        let z: Vec<f32> = mean
                            .iter()
                            .zip(&log_std)
                            .map(|(&m, &ls)| (f64::from(m) + f64::from(ls).exp() * ep.prior_rng.normal()) as f32)
                            .collect();
                        to_tanh(&Tensor::from_slice(&z).unsqueeze(0))
                    }
                };
                ep.latent = from_tanh(&skill);
                ep.decisions += 1;
            }
            ep.t += 1;
            decoder_action(&self.decoder, row(obs, self.decoder_obs), &ep.latent, &mut ep.rng)
        })
    }
}

/// Runs one evaluation: an episode per seed on the eval env of `run_env` ([`eval_env_config`]
/// is applied here), with the policy of the module docs, on `threads` threads (0 = one per
/// core; capped at the number of episodes; 1 = serially on the calling thread).
///
/// `actor`: `s [B, S]` → `[B, Z]` (tanh space); `vae`: the frozen skill model, whose decoder
/// and horizon H are used. Shapes are checked against the kitchen's observation (30) and
/// action (9) sizes and each other; a mismatch is an [`EnvError::Config`]. Results are in
/// seed order and identical for every thread count; `round` is left 0.
pub fn evaluate_policy(
    model: &Arc<MjModel>,
    run_env: &KitchenConfig,
    actor: &ActorCopy,
    vae: &SkillVae,
    seeds: &[u64],
    threads: usize,
) -> Result<EvalOutcome, EnvError> {
    let vc = vae.config();
    check_sizes(&[
        ("SAC obs_dim", actor.obs_dim(), "at most the agent observation size", actor.obs_dim() <= AGENT_OBS_DIM),
        ("SAC skill_dim", actor.skill_dim(), "equal to the skills skill_dim", actor.skill_dim() == vc.skill_dim),
    ])?;
    evaluate_with(model, run_env, HighLevel::Actor(actor.clone()), actor.obs_dim(), vae, seeds, threads)
}

/// The first failed `(what, value, rule, holds)` as an [`EnvError::Config`].
fn check_sizes(checks: &[(&str, usize, &str, bool)]) -> Result<(), EnvError> {
    match checks.iter().find(|c| !c.3) {
        Some((what, value, rule, _)) => Err(EnvError::Config(format!("evaluation: {what} = {value} must be {rule}"))),
        None => Ok(()),
    }
}

/// [`evaluate_policy`] with skills sampled from the VAE's prior instead of an actor: the
/// no-learning baseline (`online.policy = "prior"`).
pub fn evaluate_prior(
    model: &Arc<MjModel>,
    run_env: &KitchenConfig,
    vae: &SkillVae,
    seeds: &[u64],
    threads: usize,
) -> Result<EvalOutcome, EnvError> {
    let vc = vae.config();
    let prior = FrozenGaussianMlp::from_named(&vae.named_tensors(), "prior.", (vc.log_std_min, vc.log_std_max))
        .map_err(|e| EnvError::Config(format!("evaluation: {e}")))?;
    evaluate_with(model, run_env, HighLevel::Prior(prior), vc.obs_dim, vae, seeds, threads)
}

/// What every evaluation needs of the skill model and the run's env: the checked decoder and
/// the eval env config.
pub(crate) struct EvalSetup {
    pub decoder: FrozenGaussianMlp,
    pub env: KitchenConfig,
    pub horizon: usize,
    pub decoder_obs: usize,
}

impl EvalSetup {
    pub(crate) fn new(run_env: &KitchenConfig, vae: &SkillVae) -> Result<Self, EnvError> {
        let vc = vae.config();
        check_sizes(&[
            ("skills obs_dim", vc.obs_dim, "at most the agent observation size", vc.obs_dim <= AGENT_OBS_DIM),
            ("skills action_dim", vc.action_dim, "equal to the kitchen action size", vc.action_dim == ACTION_DIM),
            ("skills horizon", vc.horizon, "at least 1", vc.horizon >= 1),
        ])?;
        let decoder = FrozenGaussianMlp::from_named(&vae.named_tensors(), "decoder.", (vc.log_std_min, vc.log_std_max))
            .map_err(|e| EnvError::Config(format!("evaluation: {e}")))?;
        Ok(Self { decoder, env: eval_env_config(run_env), horizon: vc.horizon, decoder_obs: vc.obs_dim })
    }

    /// The outcome of `episodes` (in seed order) with their decision counts.
    pub(crate) fn outcome(&self, episodes: Vec<EpisodeResult>, skill_decisions: Vec<usize>) -> EvalOutcome {
        let n = episodes.len().max(1) as f64;
        let task_rates = self
            .env
            .tasks
            .tasks()
            .into_iter()
            .map(|t| (t, episodes.iter().filter(|e| e.completed.contains(t)).count() as f64 / n))
            .collect();
        EvalOutcome {
            round: 0,
            mean_return: mosaud_env::eval::mean_return(&episodes),
            episodes,
            skill_decisions,
            task_rates,
        }
    }
}

fn evaluate_with(
    model: &Arc<MjModel>,
    run_env: &KitchenConfig,
    high: HighLevel,
    high_obs: usize,
    vae: &SkillVae,
    seeds: &[u64],
    threads: usize,
) -> Result<EvalOutcome, EnvError> {
    let setup = EvalSetup::new(run_env, vae)?;
    let log: DecisionLog = Arc::default();
    let make_worker = || Worker {
        high: high.clone(),
        decoder: setup.decoder.clone(),
        horizon: setup.horizon,
        high_obs,
        decoder_obs: setup.decoder_obs,
        log: log.clone(),
    };
    let episodes = mosaud_env::evaluate(model, &setup.env, seeds, EvalOptions { threads }, make_worker)?;
    // An episode depends only on its seed, so a repeated seed has one decision count.
    let decided = log.lock().unwrap_or_else(|p| p.into_inner()).clone();
    let skill_decisions =
        episodes.iter().map(|e| decided.iter().find(|(s, _)| *s == e.seed).map_or(0, |&(_, n)| n)).collect();
    Ok(setup.outcome(episodes, skill_decisions))
}
