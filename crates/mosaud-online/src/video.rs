//! Videos of evaluation episodes (`online.video_every`, `mosaud render agent`): an
//! evaluation episode run again with the evaluation's own policy, its states recorded as
//! [`Shot`]s for `mosaud-render`.
//!
//! An evaluation episode depends only on its seed and the weights ([`crate::eval`]), so the
//! episode run again here is the evaluated one, step for step; it runs on its own env and
//! draws nothing from torch (the actor and prior paths), and a planner episode reseeds torch
//! and resets the planner afterwards exactly as [`crate::eval_planner::evaluate_planner`] left
//! them, so recording changes nothing in the training run.

use crate::config::{EvalPolicy, PlanOutput};
use crate::eval::{DecisionLog, EvalSetup, HighLevel, Worker, decoder_action, eval_seeds, row};
use crate::eval_planner::{executed_latent, reseed_after_eval};
use crate::run::OnlineRun;
use mosaud_base::EnvError;
use mosaud_base::rng::Xoshiro256;
use mosaud_base::seed::derive_seed;
use mosaud_core::torch_setup::seed_torch;
use mosaud_core::{Planner, PlanningModels};
use mosaud_env::{EpisodePolicy, EpisodeResult, KitchenConfig, KitchenEnv, run_episode_observed};
use mosaud_render::{Recorder, Shot};
use mosaud_sac::{ActorCopy, FrozenGaussianMlp};
use mosaud_skills::SkillVae;
use mujoco_rs::prelude::MjModel;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tch::Tensor;

/// Folder of the run's evaluation videos.
pub const VIDEO_DIR: &str = "videos";

/// One recorded episode.
#[derive(Debug, Clone)]
pub struct RecordedEpisode {
    pub result: EpisodeResult,
    /// The state after the reset and after every step (`steps + 1` shots).
    pub shots: Vec<Shot>,
}

fn recorder(setup: &EvalSetup, seed: u64) -> Recorder {
    Recorder::new(format!("eval seed {seed}"), setup.env.tasks.tasks(), Some(setup.horizon))
}

/// Episode `seed` of [`crate::eval::evaluate_policy`] (`actor`: `Some`) or
/// [`crate::eval::evaluate_prior`] (`None`), recorded.
pub fn record_policy_episode(
    model: &Arc<MjModel>,
    run_env: &KitchenConfig,
    actor: Option<&ActorCopy>,
    vae: &SkillVae,
    seed: u64,
) -> Result<RecordedEpisode, EnvError> {
    let setup = EvalSetup::new(run_env, vae)?;
    let vc = vae.config();
    let (high, high_obs) = match actor {
        Some(a) => (HighLevel::Actor(a.clone()), a.obs_dim()),
        None => {
            let prior = FrozenGaussianMlp::from_named(&vae.named_tensors(), "prior.", (vc.log_std_min, vc.log_std_max))
                .map_err(|e| EnvError::Config(format!("evaluation: {e}")))?;
            (HighLevel::Prior(prior), vc.obs_dim)
        }
    };
    let log = DecisionLog::default();
    let mut worker = Worker {
        high,
        decoder: setup.decoder.clone(),
        horizon: setup.horizon,
        high_obs,
        decoder_obs: setup.decoder_obs,
        log,
    };
    let mut env = KitchenEnv::with_model(model.clone(), setup.env.clone())?;
    let mut rec = recorder(&setup, seed);
    let mut episode = worker.begin(seed);
    let result = run_episode_observed(&mut env, seed, |obs| worker.act(&mut episode, obs), |e, s| rec.observe(e, s))?;
    Ok(RecordedEpisode { result, shots: rec.shots })
}

/// Episode `seed` of [`crate::eval_planner::evaluate_planner`], recorded; leaves the planner
/// reset (as the evaluation does). Torch's generator is left seeded for the episode: reseed
/// it afterwards when training goes on.
#[allow(clippy::too_many_arguments)] // as evaluate_planner's, and the seed
pub fn record_planner_episode(
    model: &Arc<MjModel>,
    run_env: &KitchenConfig,
    planner: &mut dyn Planner,
    models: &PlanningModels<'_>,
    output: PlanOutput,
    high_obs: usize,
    vae: &SkillVae,
    seed: u64,
) -> Result<RecordedEpisode, EnvError> {
    let setup = EvalSetup::new(run_env, vae)?;
    let mut env = KitchenEnv::with_model(model.clone(), setup.env.clone())?;
    let mut rec = recorder(&setup, seed);
    seed_torch(derive_seed(seed, "eval/planner"));
    planner.reset();
    let mut rng = Xoshiro256::seed_from_u64(derive_seed(seed, "eval/decoder"));
    let (mut t, mut latent) = (0usize, Tensor::new());
    let policy = |obs: &[f32]| {
        tch::no_grad(|| {
            if t.is_multiple_of(setup.horizon) {
                let plan = planner.plan(&row(obs, high_obs).squeeze_dim(0), models);
                latent = executed_latent(&plan, output);
            }
            t += 1;
            decoder_action(&setup.decoder, row(obs, setup.decoder_obs), &latent, &mut rng)
        })
    };
    let result = run_episode_observed(&mut env, seed, policy, |e, s| rec.observe(e, s));
    planner.reset();
    Ok(RecordedEpisode { result: result?, shots: rec.shots })
}

impl OnlineRun {
    /// Records the first `episodes` episodes of the evaluation at env step `env_step` (its
    /// seeds; the current weights). `policy`: `None` picks the high level as that evaluation
    /// does; `Some(planner or planner_noise_free)` the planner (a MoSAUD run only),
    /// `Some(actor)` the actor (the prior for `online.policy = "prior"`). Training continues
    /// unchanged afterwards.
    pub fn record_evaluation(
        &mut self,
        env_step: u64,
        episodes: usize,
        policy: Option<EvalPolicy>,
    ) -> Result<Vec<RecordedEpisode>, EnvError> {
        let c = self.cfg.clone();
        let seeds = eval_seeds(c.seed, env_step / c.eval_interval, episodes);
        let planned = policy.map_or(c.eval_plan_output(env_step), EvalPolicy::plan_output);
        let mut out = Vec::with_capacity(seeds.len());
        match (&mut self.planning, planned) {
            (Some(p), Some(output)) if c.policy.learns() => {
                let models = crate::planning::planning_models(p.dynamics.as_ref(), &self.explore, &self.agent);
                let obs_dim = self.agent.config().obs_dim;
                for &seed in &seeds {
                    let (model, env) = (&self.model, &self.env_config);
                    out.push(record_planner_episode(
                        model,
                        env,
                        p.planner.as_mut(),
                        &models,
                        output,
                        obs_dim,
                        &self.vae,
                        seed,
                    )?);
                }
                reseed_after_eval(c.seed, env_step);
            }
            (_, Some(_)) => {
                return Err(EnvError::Config(
                    "this run has no planner (`online.planner = \"none\"` or `online.policy = \"prior\"`): record the actor's episodes instead".into(),
                ));
            }
            _ => {
                let actor = c.policy.learns().then(|| self.agent.actor_copy());
                for &seed in &seeds {
                    out.push(record_policy_episode(&self.model, &self.env_config, actor.as_ref(), &self.vae, seed)?);
                }
            }
        }
        Ok(out)
    }
}

/// Where the video of the evaluation at `env_step` goes: `videos/eval-<env step>.gif`.
pub fn video_path(run_dir: &Path, env_step: u64) -> PathBuf {
    run_dir.join(VIDEO_DIR).join(format!("eval-{env_step:09}.gif"))
}
