//! Running one scripted episode: a plan of subtasks executed in order in a [`KitchenEnv`],
//! recording what a dataset stores (the 60-d noisy observation before each action, the
//! action) plus, per row, which tasks were satisfied after the action.
//!
//! **Exact replay** (`kitchen-env.md` §14.7). The recording env is a [`KitchenEnv`] with
//! [`generator_env_config`] (default observation noise and 40 substeps), reset once per
//! episode with [`Episode::noise_seed`] and never `set_state`; the controller only reads the
//! simulator (`KitchenEnv::data`) and the observation, and the recorded action is the f32
//! vector actually stepped (after the diversity noise and the ±0.999 clamp). So a fresh env
//! with that config, `reset(noise_seed)` and the recorded actions reproduces the recorded
//! observations bit for bit (test `replay_from_the_noise_seed_reproduces_the_observations`).
//! Only the goal block (columns 30..60) and the rewards depend on the task set, which the
//! dataset relabels; the dynamics and the noise stream do not.

use crate::arm::{ArmCommand, ArmModel, arm_action};
use crate::phase::Phase;
use crate::scene::{Scene, SceneIds};
use crate::style::Style;
use crate::subtasks::{self, Ctx};
use mosaud_base::seed::derive_seed;
use mosaud_base::{Env, EnvError};
use mosaud_env::{KitchenConfig, KitchenEnv, KitchenTask, RewardMode, TaskMask, TaskSetName};
use mujoco_rs::prelude::MjModel;
use std::sync::Arc;

/// A recorded episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    pub plan: Vec<KitchenTask>,
    /// The seed given to `KitchenEnv::reset` for this episode ([`env_noise_seed`] of the
    /// episode seed): it fixes the observation-noise stream, hence, with the actions, the
    /// whole recorded trajectory.
    pub noise_seed: u64,
    /// `[T, 60]`: noisy observation before action t (goal block of the env's own task set;
    /// relabelled per dataset later).
    pub observations: Vec<f32>,
    /// `[T, 9]`, each in ±0.999.
    pub actions: Vec<f32>,
    /// `[T]`: bits of [`TaskMask`], every task satisfied on the noisy observation after action t.
    pub satisfied: Vec<u8>,
    /// For each plan entry, the step (1-based count of actions) at which it was first
    /// satisfied after its subtask began; `None` = never, or no longer satisfied when its
    /// subtask's phases ended (the controller did not leave it done).
    pub completed_at: Vec<Option<usize>>,
}

impl Episode {
    pub fn len(&self) -> usize {
        self.satisfied.len()
    }

    pub fn is_empty(&self) -> bool {
        self.satisfied.is_empty()
    }

    /// Every planned subtask was done, in plan order (`kitchen-env.md` §14.7).
    pub fn succeeded(&self) -> bool {
        self.completed_at.iter().all(Option::is_some)
    }
}

/// The [`TaskMask`] with the given [`TaskMask::bits`].
pub fn mask_from_bits(bits: u8) -> TaskMask {
    let tasks: Vec<KitchenTask> = KitchenTask::ALL.into_iter().filter(|t| bits & (1 << t.index()) != 0).collect();
    TaskMask::from_tasks(&tasks)
}

/// Why an episode could not be recorded.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error("plan entry `{0}` has no scripted controller")]
    NoController(KitchenTask),
    #[error(transparent)]
    Env(#[from] EnvError),
}

/// The config of the env that records episodes: kitchen-partial's goal block, dataset reward
/// mode (no task removal, no early termination), `step_cap + 1` steps before truncation, and
/// the defaults for everything that shapes the trajectory (observation noise on, 40
/// substeps). A replay env must match it in noise and substeps and must not end the episode
/// early (e.g. no online reward mode); tasks and the time limit beyond the episode's length
/// do not change observations 0..30.
pub fn generator_env_config(step_cap: usize) -> KitchenConfig {
    KitchenConfig {
        reward_mode: RewardMode::Dataset,
        max_episode_steps: step_cap + 1,
        ..KitchenConfig::named(TaskSetName::Partial)
    }
}

/// The env noise seed of an episode seed: what [`ScriptedKitchen::run`] passes to
/// `KitchenEnv::reset`.
pub fn env_noise_seed(episode_seed: u64) -> u64 {
    derive_seed(episode_seed, "scripted/env-noise")
}

/// A kitchen env with the controller state that survives across episodes.
pub struct ScriptedKitchen {
    env: KitchenEnv,
    ids: SceneIds,
    arm: ArmModel,
    /// Longest episode before it is cut (a failed one).
    pub step_cap: usize,
    /// Wall time spent inside `KitchenEnv::step` (physics), summed over episodes.
    pub physics: std::time::Duration,
}

impl ScriptedKitchen {
    pub fn new(model: Arc<MjModel>, step_cap: usize) -> Result<Self, EnvError> {
        let config = generator_env_config(step_cap);
        let ids = SceneIds::resolve(&model)?;
        let arm = ArmModel::new(&model);
        Ok(Self { env: KitchenEnv::with_model(model, config)?, ids, arm, step_cap, physics: std::time::Duration::ZERO })
    }

    fn scene(&self) -> Scene {
        Scene::read(self.env.data(), &self.ids)
    }

    /// Records one episode of `plan` (stops early once a subtask fails or the cap is hit).
    /// The env noise and the controller's style come from `seed` through named streams.
    pub fn run(&mut self, plan: &[KitchenTask], seed: u64) -> Result<Episode, EpisodeError> {
        if let Some(&t) = plan.iter().find(|t| !subtasks::SCRIPTED.contains(t)) {
            return Err(EpisodeError::NoController(t));
        }
        let noise_seed = env_noise_seed(seed);
        self.env.reset(noise_seed)?;
        let mut style = Style::new(derive_seed(seed, "scripted/style"));
        let mut ep = Episode {
            plan: plan.to_vec(),
            noise_seed,
            observations: vec![],
            actions: vec![],
            satisfied: vec![],
            completed_at: vec![None; plan.len()],
        };
        let r0 = self.scene().ee_rot;
        for (k, &task) in plan.iter().enumerate() {
            let start = self.scene();
            let mut ctx = Ctx { start: &start, r0, style: &mut style };
            let phases = subtasks::phases(task, &mut ctx).expect("checked above");
            for phase in &phases {
                self.run_phase(phase, r0, &mut style, &mut ep, Some((k, task)))?;
                if ep.len() >= self.step_cap {
                    return Ok(ep);
                }
            }
            let now = ep.satisfied.last().map(|&b| mask_from_bits(b)).unwrap_or_default();
            if !now.contains(task) {
                ep.completed_at[k] = None;
            }
            if ep.completed_at[k].is_none() {
                return Ok(ep);
            }
            let pause = style.pause_steps();
            if pause > 0 && k + 1 < plan.len() {
                let hold = self.scene().ee_pos;
                let g = self.scene().qpos[7];
                self.run_phase(
                    &Phase::fixed("pause", pause, hold).gripper(g).vmax(0.1),
                    r0,
                    &mut style,
                    &mut ep,
                    Some((k, task)),
                )?;
            }
        }
        Ok(ep)
    }

    fn run_phase(
        &mut self,
        phase: &Phase,
        r0: nalgebra::Matrix3<f64>,
        style: &mut Style,
        ep: &mut Episode,
        current: Option<(usize, KitchenTask)>,
    ) -> Result<(), EpisodeError> {
        let start = self.scene();
        let mut steps = 0;
        loop {
            let scene = self.scene();
            if phase.finished(&scene, &start, steps) || ep.len() >= self.step_cap {
                tracing::debug!(
                    target: "mosaud_scripted",
                    "{} ended after {steps} steps: ee {:.3?} target {:.3?} kettle {:.3?} qpos[17..23] {:.3?} rot err {:.3} arm q {:.2?} hinge handle {:.3?}",
                    phase.name,
                    scene.ee_pos.as_slice(),
                    (phase.target)(&scene, &start).as_slice(),
                    scene.kettle_pos.as_slice(),
                    &scene.qpos[17..23],
                    crate::arm::rotation_error(&phase.rotation(&scene, r0), &scene.ee_rot).norm(),
                    &scene.qpos[..7],
                    scene.hinge_sites[1].as_slice()
                );
                return Ok(());
            }
            let cmd = ArmCommand {
                target: (phase.target)(&scene, &start),
                rot: phase.rotation(&scene, r0),
                kp: style.kp,
                vmax: phase.vmax,
                gripper: phase.gripper,
            };
            let obs = self.env.full_observation();
            let mut a = arm_action(self.env.data(), &self.ids, &self.arm, &scene, &cmd, &obs[..9]);
            for x in &mut a {
                *x = (*x + style.noise_sigma * style.normal()).clamp(-0.999, 0.999);
            }
            // Recorded and stepped: the same f32 values (exact replay needs nothing else).
            let action: Vec<f32> = a.iter().map(|&x| x as f32).collect();
            ep.observations.extend(obs.iter().map(|&x| x as f32));
            ep.actions.extend_from_slice(&action);
            let t0 = std::time::Instant::now();
            let step = self.env.step(&action);
            self.physics += t0.elapsed();
            let step = step?;
            ep.satisfied.push(step.info.satisfied.bits());
            if let Some((k, task)) = current
                && ep.completed_at[k].is_none()
                && step.info.satisfied.contains(task)
            {
                ep.completed_at[k] = Some(ep.len());
            }
            steps += 1;
        }
    }
}
