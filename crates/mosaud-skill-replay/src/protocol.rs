//! The replay protocol: per episode, encode its chunks, start the env as the demo started,
//! and execute one skill per H steps with [`mosaud_env::execute_skill`].

use crate::options::{ActionSource, ReplayOptions, SkillSpace};
use crate::report::{BitComparison, FreshNoiseReason, ReplayReport, StartMode, TaskCount, TraceRow};
use mosaud_core::tanh_space::from_tanh;
use mosaud_core::{Env, EnvError, SkillModel};
use mosaud_data::Dataset;
use mosaud_env::layout::{NQ, NV};
use mosaud_env::{KitchenConfig, KitchenEnv, KitchenTask, RewardMode, TaskMask, TaskSelection, execute_skill};
use mosaud_skills::SkillVae;
use mosaud_skills::chunks::ChunkData;
use std::ops::Range;
use tch::{Device, Tensor};

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("no episodes asked for: `ReplayOptions::episodes` (`--episodes`) must be at least 1")]
    NoEpisodesAsked,
    #[error("dataset `{0}` holds no episodes. Fix: give a dataset file with demos")]
    NoEpisodes(String),
    #[error(
        "episode {episode} (rows {}..{}): resetting the env with the episode's stored noise seed {seed} does \
         not give its first recorded observation (entry {entry}: {env} in the env, {recorded} recorded); the \
         file was not recorded by this env's configuration: use --fresh-noise",
        rows.start,
        rows.end
    )]
    NoiseSeedMismatch { episode: usize, rows: Range<usize>, seed: u64, entry: usize, env: f32, recorded: f32 },
    #[error(transparent)]
    Env(#[from] EnvError),
}

/// `qpos` of a dataset row: the first 30 observation entries (robot 9 + objects 21).
fn row_qpos(ds: &Dataset, row: usize) -> Vec<f64> {
    ds.observation(row)[..NQ].iter().map(|&x| f64::from(x)).collect()
}

/// The first index where two observations differ in their bits (f32 `==` would call
/// 0.0 and −0.0 equal).
fn first_bit_difference(a: &[f32], b: &[f32]) -> Option<usize> {
    a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits())
}

/// Replays the first `opts.episodes` episodes of `ds` with the skills of `vae` (on the CPU).
/// `noise_seeds`: the file's per-episode env noise seeds (empty when it stores none).
pub fn replay_skills(
    vae: &SkillVae,
    ds: &Dataset,
    noise_seeds: &[u64],
    opts: &ReplayOptions,
) -> Result<ReplayReport, ReplayError> {
    if opts.episodes == 0 {
        return Err(ReplayError::NoEpisodesAsked);
    }
    // The demos' own noise seeds, unless asked for fresh noise or the file has none.
    let start = match (opts.fresh_noise, noise_seeds.is_empty()) {
        (false, false) => StartMode::DemoNoiseSeeds,
        (true, _) => StartMode::FreshNoise { reason: FreshNoiseReason::Asked, seed: opts.seed },
        (false, true) => StartMode::FreshNoise { reason: FreshNoiseReason::NoSeedsInFile, seed: opts.seed },
    };
    let h = vae.horizon();
    let episodes: Vec<Range<usize>> = ds.episodes().into_iter().take(opts.episodes).collect();
    if episodes.is_empty() {
        return Err(ReplayError::NoEpisodes(ds.name.clone()));
    }
    let longest = episodes.iter().map(|r| r.len()).max().unwrap_or(0);
    // Every task a target, so `satisfied` covers all seven; no early end, no 280 cap (demos
    // can be longer).
    let config = KitchenConfig {
        tasks: TaskSelection::List(KitchenTask::ALL.to_vec()),
        reward_mode: RewardMode::Dataset,
        max_episode_steps: longest + h,
        ..Default::default()
    };
    let mut env = KitchenEnv::new(config)?;
    let data = ChunkData::new(ds, vae.observation_dim(), h, Device::Cpu);
    mosaud_core::torch_setup::seed_torch(mosaud_core::seed::derive_seed(opts.seed, "skills/replay"));
    let (mut demo_n, mut hit_n) = ([0usize; 7], [0usize; 7]);
    let mut bits = BitComparison { compared: 0, equal: 0 };
    let mut trace = Vec::new();
    for (e, span) in episodes.iter().enumerate() {
        let start_tasks = TaskMask::satisfied_by(&row_qpos(ds, span.start));
        let demo = span
            .clone()
            .fold(TaskMask::default(), |m, i| m.union(TaskMask::satisfied_by(&row_qpos(ds, i))))
            .difference(start_tasks);
        let starts: Vec<usize> = (span.start..span.end).step_by(h).filter(|&s| s + h <= span.end).collect();
        let (o, a) = data.gather(&starts);
        // The encoder's posterior mean per chunk, raw or as the online agent sees it.
        let skills = match opts.skill_space {
            SkillSpace::Tanh => from_tanh(&vae.label(&o, &a)),
            SkillSpace::Raw => tch::no_grad(|| vae.posterior(&o, &a).0),
        };
        let mut obs = match start {
            StartMode::DemoNoiseSeeds => {
                // The demo's own reset: same start state, same noise stream. No `set_state`,
                // which would draw a fresh observation (and shift the noise stream).
                let obs = env.reset(noise_seeds[e])?;
                let recorded = &ds.observation(span.start)[..obs.len()];
                if let Some(i) = first_bit_difference(&obs, recorded) {
                    let rows = span.clone();
                    return Err(ReplayError::NoiseSeedMismatch {
                        episode: e,
                        rows,
                        seed: noise_seeds[e],
                        entry: i,
                        env: obs[i],
                        recorded: recorded[i],
                    });
                }
                obs
            }
            StartMode::FreshNoise { .. } => {
                env.reset(opts.seed.wrapping_add(e as u64))?;
                // The recorded (noisy) qpos as the start state; demos start at rest, so qvel = 0.
                env.set_state(&row_qpos(ds, span.start), &[0.0; NV])?
            }
        };
        let init = env.satisfied();
        let mut seen = TaskMask::default();
        for (k, &start) in starts.iter().enumerate() {
            let skill = Vec::<f32>::try_from(skills.get(k as i64)).expect("skills are f32");
            let mut i = 0;
            let policy = |s: &[f32], z: &[f32]| {
                let action = match opts.actions {
                    ActionSource::Demo => ds.action(start + i).to_vec(),
                    ActionSource::DecoderMean | ActionSource::DecoderSample => {
                        let s = Tensor::from_slice(&s[..vae.observation_dim()]).unsqueeze(0);
                        let z = Tensor::from_slice(z).unsqueeze(0);
                        let deterministic = opts.actions == ActionSource::DecoderMean;
                        Vec::try_from(vae.act_latent(&s, &z, deterministic).squeeze_dim(0))
                            .expect("decoder actions are f32")
                    }
                };
                i += 1;
                action
            };
            let outcome = execute_skill(&mut env, &obs, &skill, h, 1.0, policy)?;
            for (j, step) in outcome.steps.iter().enumerate() {
                seen = seen.union(step.info.satisfied);
                let row = start + j + 1;
                if opts.trace {
                    // The demo's row after the same step, or its last row once it has ended.
                    let demo_row = &ds.observation(row.min(span.end - 1))[..NQ];
                    trace.push(TraceRow {
                        episode: e,
                        step: row - span.start,
                        replay_qpos: step.observation[..NQ].to_vec(),
                        demo_qpos: demo_row.to_vec(),
                    });
                }
                if opts.actions == ActionSource::Demo && row < span.end {
                    bits.compared += 1;
                    let recorded = &ds.observation(row)[..step.observation.len()];
                    bits.equal += usize::from(first_bit_difference(&step.observation, recorded).is_none());
                }
            }
            let last = outcome.steps.last().expect("execute_skill runs at least one step");
            if last.done() {
                break;
            }
            obs = last.observation.clone();
        }
        let reproduced = seen.difference(init).intersection(demo);
        tracing::info!(episode = e, demo_tasks = demo.len(), reproduced = reproduced.len(), "replayed");
        for (t, task) in KitchenTask::ALL.iter().enumerate() {
            demo_n[t] += usize::from(demo.contains(*task));
            hit_n[t] += usize::from(reproduced.contains(*task));
        }
    }
    let tasks = KitchenTask::ALL
        .iter()
        .enumerate()
        .map(|(t, &task)| TaskCount { task, demos: demo_n[t], reproduced: hit_n[t] })
        .collect();
    Ok(ReplayReport {
        episodes: episodes.len(),
        start,
        tasks,
        bit_comparison: (opts.actions == ActionSource::Demo).then_some(bits),
        trace: opts.trace.then_some(trace),
    })
}
