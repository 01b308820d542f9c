//! [`KitchenEnv`]: FrankaKitchen with D4RL kitchen semantics on the gymnasium-robotics MJCF.
//!
//! One env step (`kitchen-env.md` §2, §5, §7, §8):
//! 1. `ctrl = clip(q̃ + 0.08 · 2·clip(a, ±1), pos_bound)` from the robot qpos `q̃` of the most
//!    recent noisy observation ([`crate::control`]);
//! 2. `substeps` (40) `mj_step` calls of 0.002 s with that ctrl held;
//! 3. a fresh noisy 60-d observation (robot qpos, object qpos, goal block);
//! 4. task checks on the noisy observation, reward by [`crate::RewardMode`]
//!    (online: newly completed targets, terminate when all are done; training/dataset: targets
//!    satisfied now, never terminate), truncation at `max_episode_steps`.
//!
//! Reset puts the fixed D4RL `init_qpos` with zero velocity into freshly reset `MjData`
//! (`mj_resetData`, so no solver warm start leaks between episodes: same seed → same episode
//! bit for bit, whatever ran before; D4RL's `set_state` keeps the warm start, which only
//! changes where the 100-iteration Newton solver starts).

use crate::config::KitchenConfig;
use crate::control::servo_targets;
use crate::layout::{ACTION_DIM, AGENT_OBS_DIM, FULL_OBS_DIM, INIT_QPOS, N_ROBOT, NQ, NV, OBS_NOISE_AMP};
use crate::model::{check_kitchen_sizes, load_shared_model};
use crate::tasks::{TaskMask, goal_vector};
use mosaud_base::env::validate_action;
use mosaud_base::rng::{RandomStream, Xoshiro256};
use mosaud_base::{Env, EnvError, Step};
use mujoco_rs::mujoco_c::mjtWarning;
use mujoco_rs::prelude::{MjData, MjModel};
use std::sync::Arc;

/// Per-step task report (the `Info` of [`KitchenEnv`]'s [`Step`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct KitchenInfo {
    /// Env steps taken in this episode, this one included (1 on the first step).
    pub step: usize,
    /// All seven tasks (targets or not) within 0.3 of their own goal on this noisy observation.
    pub satisfied: TaskMask,
    /// Target tasks satisfied for the first time in this episode at this step.
    pub newly_completed: TaskMask,
    /// Target tasks completed so far in this episode (first-time satisfaction, any mode).
    pub completed: TaskMask,
}

impl KitchenInfo {
    /// Number of target tasks completed so far in this episode.
    pub fn completion_count(&self) -> usize {
        self.completed.len()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Created, never reset.
    Fresh,
    Running,
    /// Terminated, truncated or diverged; `step` refuses until `reset`.
    Over,
}

/// Warnings after which MuJoCo has reset the state itself (`mj_checkPos/Vel/Acc`): the
/// episode cannot go on.
const DIVERGENCE_WARNINGS: [(mjtWarning, &str); 3] = [
    (mjtWarning::mjWARN_BADQPOS, "MuJoCo found NaN/inf/huge qpos and reset the state"),
    (mjtWarning::mjWARN_BADQVEL, "MuJoCo found NaN/inf/huge qvel and reset the state"),
    (mjtWarning::mjWARN_BADQACC, "MuJoCo found NaN/inf/huge qacc and reset the state"),
];
const N_WARNINGS: usize = mjtWarning::mjNWARNING as usize;

/// The D4RL kitchen over one `MjData`; the `MjModel` is shared (`Arc`) between envs/threads.
pub struct KitchenEnv {
    data: MjData<Arc<MjModel>>,
    config: KitchenConfig,
    targets: TaskMask,
    goal: [f64; NQ],
    /// `substeps · timestep`: D4RL's `step_duration` used by the velocity controller.
    control_dt: f64,
    ctrlrange: [[f64; 2]; N_ROBOT],
    rng: Xoshiro256,
    /// Latest full observation in f64 (robot qpos, object qpos, goal).
    obs: [f64; FULL_OBS_DIM],
    completed: TaskMask,
    steps: usize,
    phase: Phase,
    /// Warning counters already reported in this episode.
    warnings_seen: [i32; N_WARNINGS],
}

impl std::fmt::Debug for KitchenEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KitchenEnv")
            .field("config", &self.config)
            .field("steps", &self.steps)
            .field("completed", &self.completed)
            .finish_non_exhaustive()
    }
}

impl KitchenEnv {
    /// Loads the model from the verified asset folder and builds an env. Prefer
    /// [`KitchenEnv::with_model`] when several envs are needed (loading takes ~0.4 s).
    pub fn new(config: KitchenConfig) -> Result<Self, EnvError> {
        Self::with_model(load_shared_model()?, config)
    }

    /// Builds an env over an already loaded kitchen model.
    pub fn with_model(model: Arc<MjModel>, config: KitchenConfig) -> Result<Self, EnvError> {
        let targets = config.validate()?;
        check_kitchen_sizes(&model)?;
        let control_dt = config.substeps as f64 * model.ffi().opt.timestep;
        let mut ctrlrange = [[f64::NEG_INFINITY, f64::INFINITY]; N_ROBOT];
        for (i, r) in model.actuator_ctrlrange().iter().enumerate() {
            if model.actuator_ctrllimited()[i] {
                ctrlrange[i] = *r;
            }
        }
        let data = MjData::try_new(model).map_err(|e| EnvError::Simulator(format!("allocating MjData: {e}")))?;
        Ok(Self {
            data,
            goal: goal_vector(targets),
            targets,
            control_dt,
            ctrlrange,
            rng: Xoshiro256::seed_from_u64(0),
            obs: [0.0; FULL_OBS_DIM],
            completed: TaskMask::EMPTY,
            steps: 0,
            phase: Phase::Fresh,
            warnings_seen: [0; N_WARNINGS],
            config,
        })
    }

    pub fn config(&self) -> &KitchenConfig {
        &self.config
    }

    /// The target tasks.
    pub fn targets(&self) -> TaskMask {
        self.targets
    }

    /// The shared model (a cheap `Arc` clone), e.g. to build more envs over it.
    pub fn model(&self) -> Arc<MjModel> {
        self.data.model_clone()
    }

    /// The simulator state (privileged: true qpos, site poses, Jacobians, qfrc_bias) for
    /// scripted controllers. The agent must only see observations.
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    /// The latest full 60-d observation (noisy robot qpos, noisy object qpos, goal block),
    /// as stored in D4RL datasets.
    pub fn full_observation(&self) -> &[f64; FULL_OBS_DIM] {
        &self.obs
    }

    /// [`KitchenEnv::full_observation`] as f32 (the dtype of the dataset files).
    pub fn full_observation_f32(&self) -> Vec<f32> {
        self.obs.iter().map(|&x| x as f32).collect()
    }

    /// The latest agent observation: `obs[..30]` (goal masked, as `MaskKitchenGoal`).
    pub fn agent_observation(&self) -> Vec<f32> {
        self.obs[..AGENT_OBS_DIM].iter().map(|&x| x as f32).collect()
    }

    /// All seven tasks satisfied on the latest (noisy) observation, the same check `step`
    /// reports in [`KitchenInfo::satisfied`] (e.g. right after `reset` or `set_state`).
    pub fn satisfied(&self) -> TaskMask {
        TaskMask::satisfied_by(&self.obs[..NQ])
    }

    /// Env steps taken in the current episode.
    pub fn elapsed_steps(&self) -> usize {
        self.steps
    }

    /// Target tasks completed so far in this episode.
    pub fn completed(&self) -> TaskMask {
        self.completed
    }

    /// Sets the physical state mid-episode (e.g. a demo's first record, D4RL `parse_demos.py`
    /// playback) and returns the fresh noisy agent observation. Requires a prior `reset`.
    /// Task completion bookkeeping is untouched.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f32>, EnvError> {
        if self.phase != Phase::Running {
            return Err(EnvError::EpisodeOver);
        }
        let bad = |what: &str, len: usize, want: usize| {
            EnvError::Config(format!("set_state: {what} has {len} entries, expected {want}"))
        };
        if qpos.len() != NQ {
            return Err(bad("qpos", qpos.len(), NQ));
        }
        if qvel.len() != NV {
            return Err(bad("qvel", qvel.len(), NV));
        }
        if let Some(i) = qpos.iter().chain(qvel).position(|v| !v.is_finite()) {
            return Err(EnvError::Config(format!("set_state: entry {i} of [qpos, qvel] is not finite")));
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.observe();
        Ok(self.agent_observation())
    }

    /// Draws the noisy observation of the current state into `self.obs`.
    fn observe(&mut self) {
        let qpos = self.data.qpos();
        self.obs[..NQ].copy_from_slice(qpos);
        if self.config.observation_noise {
            for (x, amp) in self.obs[..NQ].iter_mut().zip(OBS_NOISE_AMP) {
                *x += amp * self.rng.next_signed();
            }
        }
        self.obs[NQ..].copy_from_slice(&self.goal);
    }

    /// Reports new MuJoCo warnings and detects a diverged state (see [`DIVERGENCE_WARNINGS`]).
    fn check_simulation(&mut self) -> Result<(), String> {
        let warnings = self.data.warning();
        let mut diverged = None;
        for (i, w) in warnings.iter().enumerate() {
            if w.number > self.warnings_seen[i] {
                tracing::warn!(
                    target: "mosaud_env",
                    warning = i,
                    count = w.number,
                    lastinfo = w.lastinfo,
                    step = self.steps,
                    "MuJoCo warning {i} raised during kitchen step {}",
                    self.steps
                );
                self.warnings_seen[i] = w.number;
            }
        }
        for (kind, what) in DIVERGENCE_WARNINGS {
            let w = &warnings[kind as usize];
            if w.number > 0 {
                diverged = Some(format!("{what} (index {})", w.lastinfo));
            }
        }
        if diverged.is_none()
            && let Some(i) = self.data.qpos().iter().position(|v| !v.is_finite())
        {
            diverged = Some(format!("qpos[{i}] is {}", self.data.qpos()[i]));
        }
        diverged.map_or(Ok(()), Err)
    }
}

impl Env for KitchenEnv {
    type Info = KitchenInfo;

    /// 30: noisy robot qpos (9) + noisy object qpos (21).
    fn observation_dim(&self) -> usize {
        AGENT_OBS_DIM
    }

    fn action_dim(&self) -> usize {
        ACTION_DIM
    }

    fn max_episode_steps(&self) -> usize {
        self.config.max_episode_steps
    }

    /// Fixed init state, zero velocity, env RNG reseeded with `seed` (only the noise differs).
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.rng = Xoshiro256::seed_from_u64(seed);
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(&INIT_QPOS);
        self.data.forward();
        self.completed = TaskMask::EMPTY;
        self.steps = 0;
        self.warnings_seen = [0; N_WARNINGS];
        self.phase = Phase::Running;
        self.observe();
        Ok(self.agent_observation())
    }

    /// One 0.08 s step. `terminated`: online mode and every target task completed.
    /// `truncated`: the step count reached `max_episode_steps` without termination (when
    /// both happen on the same step only `terminated` is set, as gym's TimeLimit does).
    fn step(&mut self, action: &[f32]) -> Result<Step<KitchenInfo>, EnvError> {
        if self.phase != Phase::Running {
            return Err(EnvError::EpisodeOver);
        }
        validate_action(action, ACTION_DIM)?;
        let mut ctrl = [0.0; N_ROBOT];
        servo_targets(action, &self.obs[..N_ROBOT], self.control_dt, &self.ctrlrange, &mut ctrl);
        self.data.ctrl_mut().copy_from_slice(&ctrl);
        for _ in 0..self.config.substeps {
            self.data.step();
        }
        self.steps += 1;
        if let Err(detail) = self.check_simulation() {
            self.phase = Phase::Over;
            tracing::warn!(target: "mosaud_env", step = self.steps, "kitchen episode ended: {detail}");
            return Err(EnvError::Diverged { step: self.steps, detail });
        }
        self.observe();

        let satisfied = self.satisfied();
        let satisfied_targets = satisfied.intersection(self.targets);
        let newly_completed = satisfied_targets.difference(self.completed);
        self.completed = self.completed.union(newly_completed);
        let (reward, terminated) = if self.config.reward_mode.removes_completed_tasks() {
            (newly_completed.len() as f32, self.completed == self.targets)
        } else {
            (satisfied_targets.len() as f32, false)
        };
        let truncated = !terminated && self.steps >= self.config.max_episode_steps;
        if terminated || truncated {
            self.phase = Phase::Over;
        }
        Ok(Step {
            observation: self.agent_observation(),
            reward,
            terminated,
            truncated,
            info: KitchenInfo { step: self.steps, satisfied, newly_completed, completed: self.completed },
        })
    }
}
