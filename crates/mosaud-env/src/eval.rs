//! Evaluation episodes spread over threads (`reference-algorithm.md` §12).
//!
//! Design: one shared `Arc<MjModel>` (MuJoCo only reads the model while stepping; mujoco-rs
//! marks `MjModel` `Sync`), one [`KitchenEnv`] (one `MjData`) and one *policy worker* per
//! thread, workers pull episode indices from a shared counter. A worker is built on the
//! calling thread and moved to its thread, so it only has to be `Send`: a worker can own its
//! own copy of a tch network (tensors are `Send` but not `Sync`), and no model is shared
//! between threads. Each episode depends only on its seed and on the policy the worker makes
//! for it, so results are identical to serial evaluation whatever the thread count or
//! scheduling, and come back in seed order.

use crate::config::KitchenConfig;
use crate::kitchen::{KitchenEnv, KitchenInfo};
use crate::tasks::{KitchenTask, TaskMask};
use mosaud_base::{Env, EnvError, Step};
use mujoco_rs::prelude::MjModel;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// How to spread the episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalOptions {
    /// Worker threads, capped at the number of episodes. 1 = serial on the calling thread;
    /// 0 = one per available core.
    pub threads: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self { threads: 1 }
    }
}

/// One evaluation episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// The seed it was reset with.
    pub seed: u64,
    /// Sum of rewards (in online mode: number of target tasks completed).
    pub episode_return: f64,
    /// Env steps run.
    pub steps: usize,
    /// Target tasks completed.
    pub completed: TaskMask,
    /// Step (1-based) at which each task of [`KitchenTask::ALL`] was first completed.
    pub completion_step: [Option<usize>; 7],
    pub terminated: bool,
    pub truncated: bool,
    /// The agent observation after the last step.
    pub final_observation: Vec<f32>,
}

impl EpisodeResult {
    /// Completion step of one task, if it was completed.
    pub fn completed_at(&self, task: KitchenTask) -> Option<usize> {
        self.completion_step[task.index()]
    }
}

/// Mean episode return: the reference's `evaluation/return` (mean number of completed tasks
/// in online mode). 0 for no episodes.
pub fn mean_return(results: &[EpisodeResult]) -> f64 {
    if results.is_empty() {
        return 0.0;
    }
    results.iter().map(|r| r.episode_return).sum::<f64>() / results.len() as f64
}

/// The policy side of one evaluation thread: it starts each episode it is given and acts in
/// it. It is built on the calling thread and moved to its worker thread, so it only has to be
/// `Send`: it may own its own copy of a tch network (tensors are `Send` but not `Sync`).
///
/// Any `FnMut(u64) -> P + Send` closure is one, where `P: FnMut(&[f32]) -> Vec<f32>` is the
/// per-step policy of the episode with that seed (possibly stateful, e.g.
/// [`crate::skill::skill_policy`]); a struct that owns a model implements it directly.
pub trait EpisodePolicy: Send {
    /// Per-episode state (e.g. the current skill and the step within it).
    type Episode;
    /// Starts the episode that is reset with `seed`.
    fn begin(&mut self, seed: u64) -> Self::Episode;
    /// The action for agent observation `obs`.
    fn act(&mut self, episode: &mut Self::Episode, obs: &[f32]) -> Vec<f32>;
}

impl<W, P> EpisodePolicy for W
where
    W: FnMut(u64) -> P + Send,
    P: FnMut(&[f32]) -> Vec<f32>,
{
    type Episode = P;
    fn begin(&mut self, seed: u64) -> P {
        self(seed)
    }
    fn act(&mut self, episode: &mut P, obs: &[f32]) -> Vec<f32> {
        episode(obs)
    }
}

/// Runs `worker`'s episode `seed` in `env`.
fn run_worker_episode<W: EpisodePolicy>(
    env: &mut KitchenEnv,
    seed: u64,
    worker: &mut W,
) -> Result<EpisodeResult, EnvError> {
    let mut episode = worker.begin(seed);
    run_episode(env, seed, |obs| worker.act(&mut episode, obs))
}

/// Runs one episode of `env` from `seed` with a per-step `policy` until it ends.
pub fn run_episode<P>(env: &mut KitchenEnv, seed: u64, policy: P) -> Result<EpisodeResult, EnvError>
where
    P: FnMut(&[f32]) -> Vec<f32>,
{
    run_episode_observed(env, seed, policy, |_, _| {})
}

/// [`run_episode`] that shows `observe` the env (read only) after the reset (`None`) and after
/// every step (`Some(step)`), e.g. to record the states of a video. The episode is the same
/// with any observer.
pub fn run_episode_observed<P, O>(
    env: &mut KitchenEnv,
    seed: u64,
    mut policy: P,
    mut observe: O,
) -> Result<EpisodeResult, EnvError>
where
    P: FnMut(&[f32]) -> Vec<f32>,
    O: FnMut(&KitchenEnv, Option<&Step<KitchenInfo>>),
{
    let mut obs = env.reset(seed)?;
    observe(env, None);
    let mut result = EpisodeResult {
        seed,
        episode_return: 0.0,
        steps: 0,
        completed: TaskMask::EMPTY,
        completion_step: [None; 7],
        terminated: false,
        truncated: false,
        final_observation: Vec::new(),
    };
    loop {
        let action = policy(&obs);
        let step = env.step(&action)?;
        observe(env, Some(&step));
        result.episode_return += f64::from(step.reward);
        result.steps = step.info.step;
        for t in step.info.newly_completed.iter() {
            result.completion_step[t.index()] = Some(step.info.step);
        }
        result.completed = step.info.completed;
        if step.done() {
            result.terminated = step.terminated;
            result.truncated = step.truncated;
            result.final_observation = step.observation;
            return Ok(result);
        }
        obs = step.observation;
    }
}

/// Evaluates one episode per seed with `config` over `model`, on `options.threads` threads.
///
/// `make_worker()` is called on the calling thread once per thread used (at most one per
/// episode), and the [`EpisodePolicy`] it returns moves to that thread and runs the episodes
/// the thread takes. For results independent of the thread count, an episode must depend
/// only on its seed and the workers' (identical) models. Results are in the order of
/// `seeds`. The first error (e.g. a diverged episode) is returned.
pub fn evaluate<M, W>(
    model: &Arc<MjModel>,
    config: &KitchenConfig,
    seeds: &[u64],
    options: EvalOptions,
    mut make_worker: M,
) -> Result<Vec<EpisodeResult>, EnvError>
where
    M: FnMut() -> W,
    W: EpisodePolicy,
{
    config.validate()?;
    let wanted = match options.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let threads = wanted.clamp(1, seeds.len().max(1));
    if threads == 1 {
        let mut env = KitchenEnv::with_model(model.clone(), config.clone())?;
        let mut worker = make_worker();
        return seeds.iter().map(|&s| run_worker_episode(&mut env, s, &mut worker)).collect();
    }
    // Environments and workers are built here, on the calling thread, so a failure is
    // reported directly and each thread owns exactly one `MjData` and one worker.
    let mut jobs = Vec::with_capacity(threads);
    for _ in 0..threads {
        jobs.push((KitchenEnv::with_model(model.clone(), config.clone())?, make_worker()));
    }
    let slots: Vec<Mutex<Option<Result<EpisodeResult, EnvError>>>> = seeds.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let (slots_ref, next_ref) = (&slots, &next);
    std::thread::scope(|scope| {
        for (i, (mut env, mut worker)) in jobs.into_iter().enumerate() {
            let spawned =
                std::thread::Builder::new().name(format!("kitchen-eval-{i}")).spawn_scoped(scope, move || {
                    loop {
                        let k = next_ref.fetch_add(1, Ordering::Relaxed);
                        let Some(&seed) = seeds.get(k) else { break };
                        let r = run_worker_episode(&mut env, seed, &mut worker);
                        *slots_ref[k].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                    }
                });
            // A thread that cannot start leaves its share to the others.
            drop(spawned);
        }
    });
    let mut out = Vec::with_capacity(seeds.len());
    for slot in slots {
        match slot.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some(r) => out.push(r?),
            // Only if no worker thread could be started at all.
            None => {
                return Err(EnvError::Simulator(format!(
                    "evaluation: no worker thread could run the episodes ({threads} asked)"
                )));
            }
        }
    }
    Ok(out)
}
