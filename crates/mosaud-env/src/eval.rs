//! Evaluation episodes spread over threads (`reference-algorithm.md` §12).
//!
//! Design: one shared `Arc<MjModel>` (MuJoCo only reads the model while stepping; mujoco-rs
//! marks `MjModel` `Sync`), one [`KitchenEnv`] (one `MjData`) per worker thread, workers pull
//! episode indices from a shared counter. Each episode depends only on its seed and on the
//! policy made for it by `make_policy(seed)`, so results are identical to serial evaluation
//! whatever the thread count or scheduling, and come back in seed order.

use crate::config::KitchenConfig;
use crate::kitchen::KitchenEnv;
use crate::tasks::{KitchenTask, TaskMask};
use mosaud_core::{Env, EnvError};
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

/// Runs one episode of `env` from `seed` with a per-step `policy` until it ends.
pub fn run_episode<P>(env: &mut KitchenEnv, seed: u64, mut policy: P) -> Result<EpisodeResult, EnvError>
where
    P: FnMut(&[f32]) -> Vec<f32>,
{
    let mut obs = env.reset(seed)?;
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
/// `make_policy(seed)` builds the (possibly stateful, e.g. [`crate::skill::skill_policy`])
/// per-step policy of that episode; it is called on the worker thread. Results are in the
/// order of `seeds`. The first error (e.g. a diverged episode) is returned.
pub fn evaluate<F, P>(
    model: &Arc<MjModel>,
    config: &KitchenConfig,
    seeds: &[u64],
    options: EvalOptions,
    make_policy: F,
) -> Result<Vec<EpisodeResult>, EnvError>
where
    F: Fn(u64) -> P + Sync,
    P: FnMut(&[f32]) -> Vec<f32>,
{
    config.validate()?;
    let wanted = match options.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let threads = wanted.clamp(1, seeds.len().max(1));
    if threads == 1 {
        let mut env = KitchenEnv::with_model(model.clone(), config.clone())?;
        return seeds.iter().map(|&s| run_episode(&mut env, s, make_policy(s))).collect();
    }
    // Environments are built here, on the calling thread, so a failure is reported directly
    // and each worker owns exactly one `MjData`.
    let envs = (0..threads)
        .map(|_| KitchenEnv::with_model(model.clone(), config.clone()))
        .collect::<Result<Vec<_>, _>>()?;
    let slots: Vec<Mutex<Option<Result<EpisodeResult, EnvError>>>> =
        seeds.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("kitchen-eval-{i}"))
        .build()
        .map_err(|e| EnvError::Config(format!("cannot start {threads} evaluation threads: {e}")))?;
    let (slots_ref, next_ref, make_policy) = (&slots, &next, &make_policy);
    pool.scope(|scope| {
        for mut env in envs {
            scope.spawn(move |_| loop {
                let i = next_ref.fetch_add(1, Ordering::Relaxed);
                let Some(&seed) = seeds.get(i) else { break };
                let r = run_episode(&mut env, seed, make_policy(seed));
                *slots_ref[i].lock().unwrap() = Some(r);
            });
        }
    });
    let mut out = Vec::with_capacity(seeds.len());
    for slot in slots {
        match slot.into_inner().unwrap() {
            Some(r) => out.push(r?),
            // Unreachable: the scope joins every worker and workers drain the whole counter.
            None => return Err(EnvError::Simulator("an evaluation episode was not run".into())),
        }
    }
    Ok(out)
}
