//! Assembling a substitute dataset (`kitchen-env.md` §14.6): scripted episodes for every plan
//! of the dataset, generated in parallel, relabelled for the dataset's task set, concatenated
//! in a fixed order.
//!
//! Every episode's seed is derived from the master seed, its plan folder, its index within
//! the plan and the attempt number, so the output is the same whatever the thread count, and
//! kitchen-partial and kitchen-mixed generated with one seed hold identical observations and
//! actions (only goal columns and rewards differ, as in the originals); kitchen-complete's
//! episodes are the first episodes of partial's microwave-kettle-switch-slide plan.
//!
//! Each kept episode's env noise seed ([`Episode::noise_seed`], the value given to
//! `KitchenEnv::reset`) goes into [`FileMeta::episode_noise_seeds`], so the file's episodes
//! can be replayed exactly (`kitchen-env.md` §14.7, [`crate::episode`]).

use crate::episode::{Episode, ScriptedKitchen, mask_from_bits};
use crate::plans::{COMPLETE_PLAN, DEMO_PLANS, Plan, allocate};
use mosaud_base::seed::derive_seed;
use mosaud_data::{ACTION_DIM, Dataset, FULL_OBS_DIM, FileMeta};
use mosaud_env::tasks::goal_vector;
use mosaud_env::{KitchenTask, TaskMask, TaskSetName};
use mujoco_rs::prelude::MjModel;
use rayon::prelude::*;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Generator id stored in the files.
pub const GENERATOR: &str = concat!("mosaud-scripted ", env!("CARGO_PKG_VERSION"));

/// How the last step of each episode is marked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndMarker {
    /// `terminals = 1`, no `timeouts` field: what the D4RL kitchen script writes.
    Terminal,
    /// `timeouts = 1` instead (and `terminals` all 0): ends that D4RL's `qlearning_dataset`
    /// treats as boundaries (`reference-algorithm.md` §3.1).
    Timeout,
}

#[derive(Debug, Clone)]
pub struct GenerateSpec {
    pub set: TaskSetName,
    /// Total episodes; `None` = the original's count (19 for complete, 613 otherwise).
    pub episodes: Option<usize>,
    pub seed: u64,
    pub end_marker: EndMarker,
    /// Attempts per episode before it is dropped (a failed attempt is regenerated with the
    /// next attempt's seed, as §14.7 asks).
    pub max_attempts: usize,
    /// Steps after which an attempt counts as failed.
    pub step_cap: usize,
}

impl GenerateSpec {
    pub fn new(set: TaskSetName, seed: u64) -> Self {
        Self { set, episodes: None, seed, end_marker: EndMarker::Terminal, max_attempts: 8, step_cap: 450 }
    }

    /// The plans of the dataset and the episodes of each.
    pub fn schedule(&self) -> Vec<(Plan, usize)> {
        match self.set {
            TaskSetName::Complete => vec![(COMPLETE_PLAN, self.episodes.unwrap_or(19))],
            TaskSetName::Partial | TaskSetName::Mixed => {
                let counts = allocate(&DEMO_PLANS, self.episodes.unwrap_or(613));
                DEMO_PLANS.iter().copied().zip(counts).filter(|&(_, n)| n > 0).collect()
            }
        }
    }
}

/// Per-plan outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReport {
    pub folder: &'static str,
    pub episodes: usize,
    pub attempts: usize,
    pub dropped: usize,
    pub mean_len: f64,
}

/// Quality and cost of a generation run.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationReport {
    pub plans: Vec<PlanReport>,
    /// (task, attempts, successes) over every attempt: a subtask is attempted when the plan
    /// reaches it, and succeeds when it becomes satisfied.
    pub subtasks: Vec<(KitchenTask, usize, usize)>,
    /// Attempts that ended in a diverged simulation.
    pub diverged: usize,
    /// For kept episodes of the complete plan: the first step with all four complete-targets
    /// satisfied at once.
    pub complete_plan_steps: Vec<usize>,
    /// Episodes whose rewards reach the number of targets (4).
    pub all_targets_episodes: usize,
    pub wall: Duration,
    /// Time inside `KitchenEnv::step`, summed over threads.
    pub physics: Duration,
    pub threads: usize,
}

impl GenerationReport {
    /// Wall time over the ideal parallel physics time (physics ÷ threads); 1.0 = no overhead.
    pub fn overhead_ratio(&self) -> f64 {
        self.wall.as_secs_f64() / (self.physics.as_secs_f64() / self.threads as f64).max(1e-9)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("cannot build the kitchen env for generation: {0}")]
    Env(String),
    #[error("relabelled dataset is invalid: {0}")]
    Invalid(#[from] mosaud_data::DatasetError),
    #[error("plan `{folder}` episode {index}: {detail}")]
    Episode { folder: &'static str, index: usize, detail: String },
    #[error(
        "kitchen-mixed must have no step with all of its four targets satisfied, but episode {episode} (plan `{folder}`) does at row {row}"
    )]
    MixedAllFour { folder: &'static str, episode: usize, row: usize },
}

struct Job {
    plan: Plan,
    index: usize,
}

struct JobResult {
    episode: Option<Episode>,
    attempts: usize,
    diverged: usize,
    subtasks: Vec<(KitchenTask, bool)>,
}

fn run_job(kitchen: &mut ScriptedKitchen, job: &Job, spec: &GenerateSpec) -> Result<JobResult, GenerateError> {
    let mut out = JobResult { episode: None, attempts: 0, diverged: 0, subtasks: vec![] };
    for attempt in 0..spec.max_attempts {
        out.attempts += 1;
        let seed = derive_seed(spec.seed, &format!("{}/{}/{attempt}", job.plan.folder, job.index));
        match kitchen.run(&job.plan.tasks, seed) {
            Ok(ep) => {
                for (k, &t) in ep.plan.iter().enumerate() {
                    let reached = k == 0 || ep.completed_at[k - 1].is_some();
                    if reached {
                        out.subtasks.push((t, ep.completed_at[k].is_some()));
                    }
                }
                if ep.succeeded() {
                    out.episode = Some(ep);
                    return Ok(out);
                }
            }
            Err(crate::EpisodeError::Env(mosaud_base::EnvError::Diverged { .. })) => out.diverged += 1,
            Err(e) => {
                return Err(GenerateError::Episode {
                    folder: job.plan.folder,
                    index: job.index,
                    detail: e.to_string(),
                });
            }
        }
    }
    Ok(out)
}

/// Generates the dataset; `progress` is called once per finished episode slot.
pub fn generate(
    spec: &GenerateSpec,
    model: Arc<MjModel>,
    progress: &(dyn Fn() + Sync),
) -> Result<(Dataset, FileMeta, GenerationReport), GenerateError> {
    let started = Instant::now();
    let schedule = spec.schedule();
    let jobs: Vec<Job> = schedule.iter().flat_map(|&(plan, n)| (0..n).map(move |index| Job { plan, index })).collect();
    let results: Vec<(Result<JobResult, GenerateError>, Duration)> = jobs
        .par_iter()
        .map_init(
            || ScriptedKitchen::new(model.clone(), spec.step_cap).map_err(|e| e.to_string()),
            |kitchen, job| {
                let r = match kitchen {
                    Ok(k) => {
                        let before = k.physics;
                        let r = run_job(k, job, spec);
                        (r, k.physics - before)
                    }
                    Err(e) => (Err(GenerateError::Env(e.clone())), Duration::ZERO),
                };
                progress();
                r
            },
        )
        .collect();

    let targets = TaskMask::from_tasks(spec.set.tasks());
    let goal: Vec<f32> = goal_vector(targets).iter().map(|&g| g as f32).collect();
    let (mut obs, mut act, mut rew, mut ends, mut plans_out, mut noise_seeds) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut report = GenerationReport {
        plans: vec![],
        subtasks: KitchenTask::ALL.iter().map(|&t| (t, 0, 0)).collect(),
        diverged: 0,
        complete_plan_steps: vec![],
        all_targets_episodes: 0,
        wall: Duration::ZERO,
        physics: Duration::ZERO,
        threads: rayon::current_num_threads(),
    };
    let mut results = results.into_iter();
    for &(plan, n) in &schedule {
        let mut pr = PlanReport { folder: plan.folder, episodes: 0, attempts: 0, dropped: 0, mean_len: 0.0 };
        let mut total_len = 0;
        for _ in 0..n {
            let (r, physics) = results.next().expect("one result per job");
            let r = r?;
            report.physics += physics;
            report.diverged += r.diverged;
            pr.attempts += r.attempts;
            for (t, ok) in r.subtasks {
                let s = &mut report.subtasks[t.index()];
                s.1 += 1;
                s.2 += usize::from(ok);
            }
            let Some(ep) = r.episode else {
                pr.dropped += 1;
                continue;
            };
            let episode_index = ends.len();
            let mut all_at = None;
            for (t, &bits) in ep.satisfied.iter().enumerate() {
                let hit = mask_from_bits(bits).intersection(targets);
                rew.push(hit.len() as f32);
                if hit == targets && all_at.is_none() {
                    all_at = Some(t + 1);
                    if spec.set == TaskSetName::Mixed {
                        return Err(GenerateError::MixedAllFour {
                            folder: plan.folder,
                            episode: episode_index,
                            row: rew.len() - 1,
                        });
                    }
                }
            }
            if all_at.is_some() {
                report.all_targets_episodes += 1;
            }
            if plan == COMPLETE_PLAN {
                let complete = TaskMask::from_tasks(TaskSetName::Complete.tasks());
                if let Some(t) = ep.satisfied.iter().position(|&b| mask_from_bits(b).intersection(complete) == complete)
                {
                    report.complete_plan_steps.push(t + 1);
                }
            }
            for row in ep.observations.chunks(FULL_OBS_DIM) {
                obs.extend_from_slice(&row[..FULL_OBS_DIM / 2]);
                obs.extend_from_slice(&goal);
            }
            act.extend_from_slice(&ep.actions);
            debug_assert_eq!(ep.actions.len(), ep.len() * ACTION_DIM);
            total_len += ep.len();
            ends.push(rew.len());
            plans_out.push(plan.label());
            noise_seeds.push(ep.noise_seed);
            pr.episodes += 1;
        }
        pr.mean_len = total_len as f64 / pr.episodes.max(1) as f64;
        report.plans.push(pr);
    }
    let n = rew.len();
    let mut last = vec![false; n];
    for &e in &ends {
        last[e - 1] = true;
    }
    let (terminals, timeouts) = match spec.end_marker {
        EndMarker::Terminal => (last, vec![false; n]),
        EndMarker::Timeout => (vec![false; n], last),
    };
    let dataset = Dataset::new(spec.set.name(), obs, act, rew, terminals, timeouts, ends)?;
    let meta = FileMeta {
        dataset_name: spec.set.name().into(),
        generator: GENERATOR.into(),
        seed: Some(spec.seed),
        episode_plans: plans_out,
        episode_noise_seeds: noise_seeds,
    };
    report.wall = started.elapsed();
    Ok((dataset, meta, report))
}
