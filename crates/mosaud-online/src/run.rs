//! The online loop, one skill step at a time in the reference's order
//! (`reference-algorithm.md` §7.1–§7.3). Read [`OnlineRun::skill_step`] top to bottom.

use crate::config::OnlineConfig;
use crate::eval::{EvalOutcome, eval_seeds, evaluate_policy, evaluate_prior};
use crate::eval_planner::{evaluate_planner, reseed_after_eval};
use crate::planning::Planning;
use crate::replay::ReplayBuffer;
use mosaud_base::seed::derive_seed;
use mosaud_core::tanh_space::from_tanh;
use mosaud_core::torch_setup::seed_torch;
use mosaud_core::{Env, EnvError, Metrics, NoveltyBonus, SkillBatch, SkillModel, SkillPolicy};
use mosaud_env::{KitchenConfig, KitchenEnv, RewardMode, execute_skill};
use mosaud_explore::{Explore, ExploreConfig};
use mosaud_sac::{SacAgent, SacConfig};
use mosaud_skills::SkillVae;
use mujoco_rs::prelude::MjModel;
use std::sync::Arc;
use std::time::Instant;
use tch::{Device, Tensor};

/// Discount of the skill reward R = Σ_k γ^k r_k inside a skill (§7.2 step 2).
const SKILL_GAMMA: f64 = 0.99;

/// What the loop needs from outside: configs, the frozen skill model and its labels.
pub struct RunInputs {
    pub online: OnlineConfig,
    /// `[env]`; the training env uses [`RewardMode::Training`], the eval env
    /// [`RewardMode::Online`], whatever this says.
    pub env: KitchenConfig,
    pub sac: SacConfig,
    pub explore: ExploreConfig,
    pub vae: SkillVae,
    /// Every labelled offline chunk (`mosaud_skills::labels_cached`).
    pub offline: SkillBatch,
    pub model: Arc<MjModel>,
    /// The planner and dynamics model; `None` exactly when `online.planner = "none"` (SUPE).
    pub planning: Option<Planning>,
}

/// Where the run is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Env steps done (i of §7).
    pub env_step: u64,
    pub skill_step: u64,
    /// Training episodes started.
    pub episode: u64,
}

/// What one skill step reports.
#[derive(Debug, Default)]
pub struct StepReport {
    /// Training metrics of this step's updates (empty before `start_training`).
    pub training: Metrics,
    /// `episode/return` and `episode/length` when an episode ended in this step.
    pub episode: Option<Metrics>,
    pub eval: Option<EvalOutcome>,
    /// The env step `i` the evaluation was taken at (the step's start).
    pub eval_env_step: u64,
    /// The evaluation's first episode, recorded (`online.video_every`).
    pub video: Option<crate::video::RecordedEpisode>,
    /// Wall time of this step's parts (`perf/*_s`; not deterministic, so kept out of
    /// `metrics.csv`).
    pub perf: Metrics,
}

/// The online run's whole state.
pub struct OnlineRun {
    pub(crate) cfg: OnlineConfig,
    /// `[env]` as given (the eval env is derived from it by [`evaluate_policy`]).
    pub(crate) env_config: KitchenConfig,
    pub(crate) model: Arc<MjModel>,
    pub(crate) env: KitchenEnv,
    pub(crate) vae: SkillVae,
    pub(crate) offline: SkillBatch,
    pub(crate) agent: SacAgent,
    pub(crate) explore: Explore,
    pub(crate) replay: ReplayBuffer,
    pub(crate) planning: Option<Planning>,
    pub(crate) counters: Counters,
    /// The observation the next skill starts from; `None` between episodes.
    obs: Option<Vec<f32>>,
    episode_return: f64,
    episode_length: u64,
}

impl OnlineRun {
    /// Fresh models from the run's seed (SAC first, then r̂/m̂ and RND).
    pub fn new(inputs: RunInputs) -> Result<Self, EnvError> {
        let RunInputs { online, env, sac, explore, vae, offline, model, planning } = inputs;
        if (online.planner == "none") != planning.is_none() {
            return Err(EnvError::Config(format!(
                "`online.planner` = {:?} needs {} planner and dynamics model",
                online.planner,
                if planning.is_none() { "a" } else { "no" }
            )));
        }
        let train_env = KitchenConfig { reward_mode: RewardMode::Training, ..env.clone() };
        seed_torch(derive_seed(online.seed, "online/init"));
        let agent = SacAgent::new(&sac, Device::Cpu);
        let explore = mosaud_explore::build(&explore, Device::Cpu).map_err(|e| EnvError::Config(e.to_string()))?;
        let replay = ReplayBuffer::new(online.replay_capacity, sac.obs_dim, sac.skill_dim, Device::Cpu);
        Ok(Self {
            env: KitchenEnv::with_model(model.clone(), train_env)?,
            cfg: online,
            env_config: env,
            model,
            vae,
            offline,
            agent,
            explore,
            replay,
            planning,
            counters: Counters::default(),
            obs: None,
            episode_return: 0.0,
            episode_length: 0,
        })
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    pub(crate) fn set_counters(&mut self, c: Counters) {
        self.counters = c;
        self.obs = None;
    }

    /// `[env]` as the run was given it.
    pub fn train_env_config(&self) -> KitchenConfig {
        self.env_config.clone()
    }

    pub fn config(&self) -> &OnlineConfig {
        &self.cfg
    }

    pub fn agent(&self) -> &SacAgent {
        &self.agent
    }

    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// Between episodes: where a checkpoint can be taken and resumed exactly.
    pub fn at_episode_boundary(&self) -> bool {
        self.obs.is_none()
    }

    /// The run has done its last skill step (i > max_env_steps).
    pub fn finished(&self) -> bool {
        self.counters.env_step > self.cfg.max_env_steps
    }

    /// One skill step (§7.2).
    pub fn skill_step(&mut self) -> Result<StepReport, EnvError> {
        let c = self.cfg.clone();
        let i = self.counters.env_step;
        let mut report = StepReport::default();

        // 0. A new episode: torch's generator restarts from (seed, episode), so a run resumed
        //    at an episode boundary draws exactly what the uninterrupted run drew.
        let obs = match self.obs.take() {
            Some(obs) => obs,
            None => {
                seed_torch(derive_seed(c.seed, "online/torch") ^ self.counters.episode);
                let seed = derive_seed(c.seed, "env/train").wrapping_add(self.counters.episode);
                self.counters.episode += 1;
                (self.episode_return, self.episode_length) = (0.0, 0);
                if let Some(p) = &mut self.planning {
                    p.planner.reset();
                }
                self.env.reset(seed)?
            }
        };

        let mut clock = Instant::now();
        let mut lap = |report: &mut StepReport, name: &str| {
            report.perf.insert(format!("perf/{name}_s"), clock.elapsed().as_secs_f64());
            clock = Instant::now();
        };

        // 1. Choose the skill: the VAE prior before `start_training` (and always for the
        //    no-learning baseline), then the SAC actor, then the planner from `planner_start`.
        let s = Tensor::from_slice(&obs).unsqueeze(0);
        let learning = c.policy.learns() && i >= c.start_training;
        let planning_now = learning && self.planning.is_some() && i >= c.planner_start;
        let skill = match &mut self.planning {
            Some(p) if planning_now => {
                let models = crate::planning::planning_models(p.dynamics.as_ref(), &self.explore, &self.agent);
                let plan = p.planner.plan(&s.squeeze_dim(0), &models);
                report.training.extend(plan.metrics);
                plan.skill.unsqueeze(0)
            }
            _ if learning => self.agent.sample(&s),
            _ => self.vae.prior_skill(&s, false),
        };
        let skill: Vec<f32> = Vec::try_from(skill.squeeze_dim(0)).expect("f32 skill");
        if planning_now {
            lap(&mut report, "plan");
        }

        // 2–4. Execute it (sampled decoder actions, re-conditioned each step) and store it.
        let vae = &self.vae;
        let outcome = execute_skill(&mut self.env, &obs, &skill, vae.horizon(), SKILL_GAMMA, |o, _| {
            let (o, z) = (Tensor::from_slice(o).unsqueeze(0), from_tanh(&Tensor::from_slice(&skill).unsqueeze(0)));
            Vec::try_from(vae.act_latent(&o, &z, false).squeeze_dim(0)).expect("f32 action")
        })?;
        self.replay.push(&outcome.transition);
        self.counters.env_step += outcome.steps.len() as u64;
        self.counters.skill_step += 1;
        self.episode_return += outcome.undiscounted_reward();
        self.episode_length += outcome.steps.len() as u64;
        lap(&mut report, "act_and_env");

        // 5. SAC rounds on interleaved offline/online batches.
        // 6. The RM on the last round's bonus-free online half.
        let mut combined = None;
        if learning {
            let (metrics, last_online, last_combined) = self.sac_rounds();
            report.training.extend(metrics);
            lap(&mut report, "sac");
            report.training.extend(self.reward_model_update(&last_online));
            lap(&mut report, "rm");
            combined = Some(last_combined);
        }
        // 7. RND on the newest transition.
        if c.policy.learns() && i >= c.rnd_start {
            report.training.extend(self.explore.novelty.update(&self.replay.newest()));
            lap(&mut report, "rnd");
        }
        // 8. Evaluate.
        if i.is_multiple_of(c.eval_interval) {
            report.eval = Some(self.evaluate(i)?);
            report.eval_env_step = i;
            lap(&mut report, "eval");
            if c.video_every > 0 && (i / c.eval_interval).is_multiple_of(c.video_every) {
                report.video = self.record_evaluation(i, 1, None)?.pop();
                lap(&mut report, "video_episode");
            }
        }
        // 9. The dynamics model on the last round's combined batch (target s_{t+H}).
        if let (Some(p), Some(batch)) = (self.planning.as_mut().filter(|p| p.train_dynamics_online), &combined) {
            report.training.extend(p.dynamics.update(batch));
            lap(&mut report, "dynamics");
        }
        // 10. Episode end (truncation at 280 steps in the kitchen): reset at the next step.
        if outcome.transition.done {
            let mut m = Metrics::new();
            m.insert("episode/return", self.episode_return);
            m.insert("episode/length", self.episode_length as f64);
            report.episode = Some(m);
        } else {
            self.obs = Some(outcome.transition.next_observation);
        }
        Ok(report)
    }

    /// §12: the deterministic actor (or, for the baseline, the sampled prior; or, with
    /// `eval_policy = "planner"` or `"planner_noise_free"` from `planner_start`, the
    /// planner) over sampled decoder actions on the eval env.
    fn evaluate(&mut self, i: u64) -> Result<EvalOutcome, EnvError> {
        let c = &self.cfg;
        let round = i / c.eval_interval;
        let seeds = eval_seeds(c.seed, round, c.eval_episodes);
        let mut outcome = match (&mut self.planning, c.eval_plan_output(i)) {
            (Some(p), Some(output)) => {
                let models = crate::planning::planning_models(p.dynamics.as_ref(), &self.explore, &self.agent);
                let obs_dim = self.agent.config().obs_dim;
                let (model, env) = (&self.model, &self.env_config);
                let o = evaluate_planner(model, env, p.planner.as_mut(), &models, output, obs_dim, &self.vae, &seeds)?;
                reseed_after_eval(c.seed, i);
                o
            }
            _ if c.policy.learns() => evaluate_policy(
                &self.model,
                &self.env_config,
                &self.agent.actor_copy(),
                &self.vae,
                &seeds,
                c.eval_threads,
            )?,
            _ => evaluate_prior(&self.model, &self.env_config, &self.vae, &seeds, c.eval_threads)?,
        };
        outcome.round = round;
        Ok(outcome)
    }
}
