//! `mosaud render`: headless videos (GIF, or MP4 through ffmpeg) of a dataset episode, a
//! skill replay beside its demo, and evaluation episodes of a trained run. The drawing is
//! `mosaud-render`'s, the episodes come from `mosaud-data`, `mosaud-skill-replay` and
//! `mosaud-online`; this file only wires flags to them.

use anyhow::{Context, Result, bail};
use mosaud_data::Dataset;
use mosaud_online::EvalPolicy;
use mosaud_render::{RenderOptions, Shot, VideoSummary, shots_from_states, thin, write_video};
use mosaud_skill_replay::{ActionSource, ReplayOptions, replay_skills};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RenderArgs {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// An episode of a dataset file, replayed from its recorded (noisy) states.
    Dataset(DatasetArgs),
    /// The skill replay of a demo (`mosaud skills replay`) beside the demo itself.
    Replay(ReplayArgs),
    /// Evaluation episodes of a trained online run (its latest checkpoint; the seeds of the
    /// evaluation at that env step).
    Agent(AgentArgs),
}

#[derive(clap::Args)]
struct VideoArgs {
    /// Output file: `.gif`, or `.mp4` when `ffmpeg` is on PATH. Default: named after the input.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Frame width in pixels (of each panel).
    #[arg(long, default_value_t = 480)]
    width: u32,
    /// Frame height in pixels.
    #[arg(long, default_value_t = 360)]
    height: u32,
    /// Camera: `tasks` (the arm and the four targets), or the kitchen's `left_cap`, `right_cap`.
    #[arg(long, default_value = mosaud_render::camera::DEFAULT_CAMERA)]
    camera: String,
    /// Draw every K-th env step only (each frame lasting K steps): a K times smaller file.
    #[arg(long, default_value_t = 1, value_name = "K")]
    every: usize,
    /// The kitchen model's own quality (8× multisampling, shadows, reflections), about 25
    /// times slower in software than the default.
    #[arg(long)]
    full_quality: bool,
}

#[derive(clap::Args)]
struct DatasetArgs {
    /// Dataset file (D4RL or Minari HDF5).
    file: PathBuf,
    /// Episode index (from 0).
    #[arg(long, default_value_t = 0)]
    episode: usize,
    #[command(flatten)]
    video: VideoArgs,
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// Skill checkpoint folder written by `mosaud pretrain`.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Dataset file with the demos.
    #[arg(long)]
    dataset: PathBuf,
    /// Episode index (from 0).
    #[arg(long, default_value_t = 0)]
    episode: usize,
    /// Sample the decoder's actions instead of taking their mean.
    #[arg(long)]
    sample: bool,
    /// Start from the demo's first recorded state with fresh noise (seed --seed) instead of
    /// the demo's own noise seed (as `mosaud skills replay --fresh-noise`).
    #[arg(long)]
    fresh_noise: bool,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The replay after the demo instead of beside it.
    #[arg(long)]
    sequence: bool,
    #[command(flatten)]
    video: VideoArgs,
}

#[derive(clap::Args)]
struct AgentArgs {
    /// Run folder of `mosaud train` (holding `config.toml` and `checkpoint/`).
    #[arg(long)]
    run: PathBuf,
    /// Env step of the checkpoint to load; a run keeps its latest one only, so this just
    /// checks that it is the one wanted.
    #[arg(long)]
    step: Option<u64>,
    /// Evaluation episodes, one after the other.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Let the planner pick the skills (MoSAUD runs) instead of the actor.
    #[arg(long)]
    planner: bool,
    /// Draw only the best of the --episodes run: the highest return, then the earliest last
    /// completion.
    #[arg(long)]
    best: bool,
    #[command(flatten)]
    video: VideoArgs,
}

pub fn run(args: &RenderArgs) -> Result<()> {
    match &args.what {
        What::Dataset(a) => dataset(a),
        What::Replay(a) => replay(a),
        What::Agent(a) => agent(a),
    }
}

impl VideoArgs {
    fn options(&self) -> RenderOptions {
        let (width, height, camera) = (self.width, self.height, self.camera.clone());
        RenderOptions { width, height, camera, full_quality: self.full_quality }
    }

    /// Draws the panels into `--out` (or `default`) and reports the file.
    fn write(&self, default: PathBuf, panels: Vec<Vec<Shot>>) -> Result<()> {
        anyhow::ensure!(self.every >= 1, "--every must be at least 1");
        let out = self.out.clone().unwrap_or(default);
        let panels: Vec<Vec<Shot>> = panels.into_iter().map(|p| thin(p, self.every)).collect();
        let started = std::time::Instant::now();
        let VideoSummary { path, frames, bytes } = write_video(&out, &self.options(), &panels, self.every)?;
        let secs = started.elapsed().as_secs_f64();
        println!(
            "wrote {}: {frames} frames, {:.1} MB, rendered in {secs:.1} s ({:.1} frames/s)",
            path.display(),
            bytes as f64 / 1e6,
            frames as f64 * panels.len() as f64 / secs.max(1e-9)
        );
        Ok(())
    }
}

fn stem(path: &Path) -> String {
    path.file_stem().map_or("video".into(), |s| s.to_string_lossy().into_owned())
}

fn dataset(a: &DatasetArgs) -> Result<()> {
    let file = mosaud_data::read_dataset(&a.file).with_context(|| a.file.display().to_string())?;
    let states = mosaud_render::dataset_states(&file.dataset, a.episode)?;
    let shots = shots_from_states(&format!("{} · episode {}", stem(&a.file), a.episode), &states, None);
    a.video.write(PathBuf::from(format!("{}-episode{}.gif", stem(&a.file), a.episode)), vec![shots])
}

/// Episode `e` of `ds` as a dataset of its own.
fn one_episode(ds: &Dataset, e: usize) -> Result<Dataset> {
    let episodes = ds.episodes();
    let Some(r) = episodes.get(e).cloned() else {
        bail!("--episode {e}: the dataset has {} episodes (numbered from 0)", episodes.len());
    };
    let (o, n) = (mosaud_data::FULL_OBS_DIM, mosaud_data::ACTION_DIM);
    Ok(Dataset::new(
        ds.name.clone(),
        ds.observations[r.start * o..r.end * o].to_vec(),
        ds.actions[r.start * n..r.end * n].to_vec(),
        ds.rewards[r.clone()].to_vec(),
        ds.terminals[r.clone()].to_vec(),
        if ds.timeouts.is_empty() { vec![] } else { ds.timeouts[r.clone()].to_vec() },
        vec![r.len()],
    )?)
}

fn replay(a: &ReplayArgs) -> Result<()> {
    let (vae, _) = mosaud_skills::load_skill_model(&a.checkpoint, tch::Device::Cpu)?;
    let file = mosaud_data::read_dataset(&a.dataset).with_context(|| a.dataset.display().to_string())?;
    let demo = one_episode(&file.dataset, a.episode)?;
    let seeds: Vec<u64> = file.meta.episode_noise_seeds.get(a.episode).copied().into_iter().collect();
    let opts = ReplayOptions {
        episodes: 1,
        actions: if a.sample { ActionSource::DecoderSample } else { ActionSource::DecoderMean },
        fresh_noise: a.fresh_noise,
        seed: a.seed,
        trace: true,
        ..ReplayOptions::default()
    };
    let report = replay_skills(&vae, &demo, &seeds, &opts).with_context(|| a.dataset.display().to_string())?;
    let demo_states = mosaud_render::dataset_states(&demo, 0)?;
    // The replay starts where the demo starts; the trace holds the states after each step.
    let trace = report.trace.unwrap_or_default();
    let replay_states: Vec<Vec<f64>> = std::iter::once(demo_states[0].clone())
        .chain(trace.iter().map(|r| r.replay_qpos.iter().map(|&x| f64::from(x)).collect()))
        .collect();
    let h = Some(vae.config().horizon);
    let demo_shots = shots_from_states(&format!("demo {}", a.episode), &demo_states, None);
    let replay_shots = shots_from_states(&format!("skill replay ({})", opts.describe_actions()), &replay_states, h);
    println!("{}", report.start.describe());
    let panels = if a.sequence { vec![[demo_shots, replay_shots].concat()] } else { vec![demo_shots, replay_shots] };
    a.video.write(PathBuf::from(format!("replay-{}-episode{}.gif", stem(&a.dataset), a.episode)), panels)
}

fn agent(a: &AgentArgs) -> Result<()> {
    anyhow::ensure!(a.episodes >= 1, "--episodes must be at least 1");
    let (mut run, meta) = crate::trained_run::load(&a.run, a.step, None)?;
    let policy = if a.planner { EvalPolicy::Planner } else { EvalPolicy::Actor };
    let mut episodes = run.record_evaluation(meta.env_step, a.episodes, Some(policy))?;
    for e in &episodes {
        let done: Vec<String> = e
            .result
            .completed
            .iter()
            .map(|t| format!("{} ({})", t.name(), e.result.completed_at(t).unwrap_or(0)))
            .collect();
        println!(
            "seed {}: return {}, {} steps, completed: {}",
            e.result.seed,
            e.result.episode_return,
            e.result.steps,
            done.join(", ")
        );
    }
    if a.best {
        let last_done =
            |e: &mosaud_online::video::RecordedEpisode| e.result.completion_step.iter().flatten().max().copied();
        let key = |e: &mosaud_online::video::RecordedEpisode| (-e.result.episode_return, last_done(e).unwrap_or(0));
        let keep = (0..episodes.len())
            .min_by(|&i, &j| {
                let (a, b) = (key(&episodes[i]), key(&episodes[j]));
                a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
            })
            .unwrap_or(0);
        println!("drawing seed {} (return {})", episodes[keep].result.seed, episodes[keep].result.episode_return);
        episodes = vec![episodes.swap_remove(keep)];
    }
    let shots: Vec<Shot> = episodes.into_iter().flat_map(|e| e.shots).collect();
    let default = a.run.join(mosaud_online::video::VIDEO_DIR).join(format!("agent-{:09}.gif", meta.env_step));
    a.video.write(default, vec![shots])
}
