//! `mosaud skills …`: labelling offline data with a pretrained skill model, and the skill
//! benchmark.

use crate::config::MosaudConfig;
use anyhow::{Context, Result};
use mosaud_skills::cost::train_step_flops;
use mosaud_skills::device::parse_device;
use mosaud_skills::synthetic::{synthetic_dataset, SyntheticSpec};
use mosaud_skills::{label_dataset, labels_cached, load_skill_model, PretrainConfig, Pretrainer, SkillsConfig};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct SkillsArgs {
    #[command(subcommand)]
    command: SkillsCommand,
}

#[derive(clap::Subcommand)]
enum SkillsCommand {
    /// Label every valid chunk of a dataset with tanh(posterior mean), H-step discounted
    /// reward, mask and s_{t+H}; cached beside the checkpoint, keyed by its fingerprint.
    Label(LabelArgs),
    /// Time pretraining steps and labelling on synthetic kitchen-shaped data.
    Bench(BenchArgs),
    /// Skill-replay check: encode each H-step chunk of demo episodes to its posterior mean
    /// and run the skill decoder closed-loop in the kitchen from the demo's start state,
    /// one skill per H steps; report which of the demo's own task completions reappear.
    ///
    /// Start of each episode: when the dataset stores each episode's env noise seed (files
    /// from `mosaud data generate`), the env is reset with the demo's own seed, which
    /// recreates its start state and observation noise exactly (no `set_state`; the first
    /// observation is checked against the demo's). Otherwise, or with --fresh-noise, the env
    /// is reset with --seed + e and `set_state` to the demo's first recorded (noisy) qpos at
    /// zero velocity. The output names the mode used.
    Replay(ReplayArgs),
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// Checkpoint folder written by `mosaud pretrain`.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Dataset file with the demos (D4RL or Minari HDF5).
    #[arg(long)]
    dataset: PathBuf,
    /// Replay the first N episodes.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Sample decoder actions (as the reference's evaluation does) instead of taking the mean.
    #[arg(long)]
    sample: bool,
    /// Baseline: replay the demo's recorded actions open-loop instead of the skills. With the
    /// demos' noise seeds this reproduces every recorded observation bit for bit (checked and
    /// reported), so every completion; with --fresh-noise it shows how far a different noise
    /// draw and the zero-velocity start state alone make the demo drift.
    #[arg(long)]
    demo_actions: bool,
    /// Ignore the dataset's per-episode noise seeds: reset with --seed + e (fresh observation
    /// noise, unlike the demo's) and `set_state` to the demo's first recorded qpos at zero
    /// velocity (the only mode for files without noise seeds, e.g. D4RL's).
    #[arg(long)]
    fresh_noise: bool,
    /// Pass each skill through the online agent's tanh space first: clip(tanh(posterior
    /// mean), ±(1 − 1e-5)), decoded through atanh, so posterior means beyond ±6.1 are
    /// clipped (what the online phase can express). Default: the raw posterior mean.
    #[arg(long)]
    tanh_space: bool,
    /// Seed of torch's sampling (--sample), and with fresh noise of the env's observation
    /// noise (episode e uses seed + e).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write a CSV with one row per replayed step: episode, step, then the replay's and
    /// the demo's qpos (30 each, `replay_qN`, `demo_qN`) after that step, to see where and in
    /// which joint a replay drifts. Written atomically when the replay ends.
    #[arg(long, value_name = "CSV")]
    trace: Option<PathBuf>,
}

#[derive(clap::Args)]
struct LabelArgs {
    /// Checkpoint folder written by `mosaud pretrain` (`<out_dir>/checkpoint`).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Dataset file (D4RL or Minari HDF5).
    #[arg(long)]
    dataset: PathBuf,
    /// Cache folder; default `<checkpoint>/labels`.
    #[arg(long)]
    cache_dir: Option<PathBuf>,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Keep subnormal floats (no flush-to-zero; see `pretrain.flush_subnormals`).
    #[arg(long)]
    keep_subnormals: bool,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Take `[skills]` from this config (default: the reference architecture).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Chunks per batch.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Timed training steps.
    #[arg(long, default_value_t = 20)]
    steps: u64,
    /// Untimed steps first (allocator and thread-pool warm-up).
    #[arg(long, default_value_t = 3)]
    warmup: u64,
    /// Torch intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Rows of synthetic data to label (0 skips the labelling benchmark).
    #[arg(long, default_value_t = 65_536)]
    label_rows: usize,
    /// Chunks per labelling forward pass (default: the config's `skills.labels.block_size`).
    #[arg(long)]
    label_block: Option<usize>,
    /// Peak sgemm throughput of this machine in GFLOP/s, for the fraction-of-floor figure.
    #[arg(long, default_value_t = 300.0)]
    peak_gflops: f64,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Train on this dataset file instead of synthetic kitchen-shaped data.
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Start from this checkpoint's weights and Adam moments (a `mosaud pretrain` checkpoint
    /// folder with the same `[skills]`) instead of fresh ones: trained values hold the
    /// subnormals that fresh weights lack, so this shows the cost `--keep-subnormals` adds.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Keep subnormal floats (no flush-to-zero), to time the difference against the default.
    #[arg(long)]
    keep_subnormals: bool,
}

pub fn run(args: &SkillsArgs) -> Result<()> {
    match &args.command {
        SkillsCommand::Label(a) => label(a),
        SkillsCommand::Bench(a) => bench(a),
        SkillsCommand::Replay(a) => replay(a),
    }
}

fn label(args: &LabelArgs) -> Result<()> {
    let device = parse_device(&args.device).map_err(|m| anyhow::anyhow!("--device: {m}"))?;
    crate::subnormal_mode::set(!args.keep_subnormals, "flush-to-zero (default; --keep-subnormals turns it off)");
    let (vae, meta) = load_skill_model(&args.checkpoint, device)?;
    let ds = mosaud_data::read_dataset(&args.dataset).with_context(|| format!("--dataset {}", args.dataset.display()))?.dataset;
    let cache = args.cache_dir.clone().unwrap_or_else(|| args.checkpoint.join("labels"));
    let t0 = Instant::now();
    let (labels, cached) = labels_cached(&vae, &meta.weights_sha256, &ds, &cache)?;
    let secs = t0.elapsed().as_secs_f64();
    tracing::info!(rows = labels.len(), cached, seconds = secs, rows_per_s = labels.len() as f64 / secs, cache = %cache.display(), "labels ready");
    Ok(())
}

/// `qpos` of a dataset row: the first 30 observation entries (robot 9 + objects 21).
fn row_qpos(ds: &mosaud_data::Dataset, row: usize) -> Vec<f64> {
    ds.observation(row)[..mosaud_env::layout::NQ].iter().map(|&x| f64::from(x)).collect()
}

/// The first index where two observations differ in their bits (f32 `==` would call
/// 0.0 and −0.0 equal).
fn first_bit_difference(a: &[f32], b: &[f32]) -> Option<usize> {
    a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits())
}

fn replay(args: &ReplayArgs) -> Result<()> {
    use mosaud_core::tanh_space::from_tanh;
    use mosaud_core::{Env, SkillModel};
    use mosaud_env::{KitchenConfig, KitchenEnv, KitchenTask, RewardMode, TaskMask, TaskSelection};
    use tch::{Device, Tensor};

    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    let (vae, _) = load_skill_model(&args.checkpoint, Device::Cpu)?;
    let file = mosaud_data::read_dataset(&args.dataset).with_context(|| format!("--dataset {}", args.dataset.display()))?;
    let (ds, noise_seeds) = (file.dataset, file.meta.episode_noise_seeds);
    // The demos' own noise seeds, unless asked for fresh noise or the file has none.
    let own_noise = !args.fresh_noise && !noise_seeds.is_empty();
    let h = vae.horizon();
    let episodes: Vec<_> = ds.episodes().into_iter().take(args.episodes).collect();
    anyhow::ensure!(!episodes.is_empty(), "--dataset {}: no episodes", args.dataset.display());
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
    let data = mosaud_skills::chunks::ChunkData::new(&ds, vae.observation_dim(), h, Device::Cpu);
    mosaud_core::seed::seed_torch(mosaud_core::seed::derive_seed(args.seed, "skills/replay"));
    let (mut demo_n, mut hit_n) = ([0usize; 7], [0usize; 7]);
    // With --demo-actions: replayed observations after row 0, and those not bit-identical.
    let (mut compared, mut mismatched) = (0usize, 0usize);
    let nq = mosaud_env::layout::NQ;
    let mut trace = String::new();
    if args.trace.is_some() {
        let cols: Vec<String> = ["replay", "demo"].iter().flat_map(|w| (0..nq).map(move |q| format!("{w}_q{q}"))).collect();
        trace += &format!("episode,step,{}\n", cols.join(","));
    }
    for (e, span) in episodes.iter().enumerate() {
        let start_tasks = TaskMask::satisfied_by(&row_qpos(&ds, span.start));
        let demo = span.clone().fold(TaskMask::default(), |m, i| m.union(TaskMask::satisfied_by(&row_qpos(&ds, i)))).difference(start_tasks);
        let starts: Vec<usize> = (span.start..span.end).step_by(h).filter(|&s| s + h <= span.end).collect();
        let (o, a) = data.gather(&starts);
        // The encoder's posterior mean per chunk, raw or (--tanh-space) as the online agent
        // sees it.
        let skills = if args.tanh_space { from_tanh(&vae.label(&o, &a)) } else { tch::no_grad(|| vae.posterior(&o, &a).0) };
        let mut obs = if own_noise {
            // The demo's own reset: same start state, same noise stream. No `set_state`, which
            // would draw a fresh observation (and shift the noise stream).
            let obs = env.reset(noise_seeds[e])?;
            let recorded = &ds.observation(span.start)[..obs.len()];
            if let Some(i) = first_bit_difference(&obs, recorded) {
                anyhow::bail!(
                    "--dataset {}: episode {e} (rows {}..{}): resetting the env with the episode's stored noise seed {} does not give its first recorded observation (entry {i}: {} in the env, {} recorded); the file was not recorded by this env's configuration: use --fresh-noise",
                    args.dataset.display(),
                    span.start,
                    span.end,
                    noise_seeds[e],
                    obs[i],
                    recorded[i]
                );
            }
            obs
        } else {
            env.reset(args.seed.wrapping_add(e as u64))?;
            // The recorded (noisy) qpos as the start state; demos start at rest, so qvel = 0.
            env.set_state(&row_qpos(&ds, span.start), &[0.0; mosaud_env::layout::NV])?
        };
        let init = env.satisfied();
        let mut seen = TaskMask::default();
        'skills: for (k, &start) in starts.iter().enumerate() {
            let skill = skills.get(k as i64).unsqueeze(0);
            for j in 0..h {
                let action: Vec<f32> = if args.demo_actions {
                    ds.action(start + j).to_vec()
                } else {
                    let s = Tensor::from_slice(&obs[..vae.observation_dim()]).unsqueeze(0);
                    Vec::try_from(vae.act_latent(&s, &skill, !args.sample).squeeze_dim(0))?
                };
                let step = env.step(&action)?;
                seen = seen.union(step.info.satisfied);
                let done = step.done();
                obs = step.observation;
                let row = start + j + 1;
                if args.trace.is_some() {
                    // The demo's row after the same step, or its last row once it has ended.
                    let demo_row = &ds.observation(row.min(span.end - 1))[..nq];
                    let vals: Vec<String> = obs[..nq].iter().chain(demo_row).map(|x| x.to_string()).collect();
                    trace += &format!("{e},{},{}\n", row - span.start, vals.join(","));
                }
                if args.demo_actions && row < span.end {
                    compared += 1;
                    let recorded = &ds.observation(row)[..obs.len()];
                    mismatched += usize::from(first_bit_difference(&obs, recorded).is_some());
                }
                if done {
                    break 'skills;
                }
            }
        }
        let reproduced = seen.difference(init).intersection(demo);
        tracing::info!(episode = e, demo_tasks = demo.len(), reproduced = reproduced.len(), "replayed");
        for (t, task) in KitchenTask::ALL.iter().enumerate() {
            demo_n[t] += usize::from(demo.contains(*task));
            hit_n[t] += usize::from(reproduced.contains(*task));
        }
    }
    let what = match (args.demo_actions, args.sample) {
        (true, _) => "the demos' own actions, open loop",
        (false, true) => "sampled decoder actions",
        (false, false) => "mean decoder actions",
    };
    let skill_kind = match (args.demo_actions, args.tanh_space) {
        (true, _) => "",
        (false, true) => ", skills through tanh space (clipped at ±(1 − 1e-5))",
        (false, false) => ", skills = raw posterior means",
    };
    println!("skill replay: {} episodes of {}, {what}{skill_kind}", episodes.len(), args.dataset.display());
    if own_noise {
        println!("start: the demos' own noise seeds (reset with each episode's stored seed, no set_state; first observations equal the demos')");
    } else {
        let why = if noise_seeds.is_empty() { "the dataset stores no noise seeds" } else { "--fresh-noise" };
        println!("start: fresh noise ({why}): reset with seed {} + e, set_state to the demo's first recorded qpos at zero velocity", args.seed);
    }
    if args.demo_actions {
        println!("observations equal to the demo's, bit for bit: {}/{compared} steps", compared - mismatched);
    }
    println!("{:<15} {:>6} {:>11} {:>9}", "task", "demos", "reproduced", "fraction");
    for (t, task) in KitchenTask::ALL.iter().enumerate() {
        if demo_n[t] > 0 {
            println!("{:<15} {:>6} {:>11} {:>9.2}", task.name(), demo_n[t], hit_n[t], hit_n[t] as f64 / demo_n[t] as f64);
        }
    }
    let (d, r): (usize, usize) = (demo_n.iter().sum(), hit_n.iter().sum());
    println!("{:<15} {:>6} {:>11} {:>9.2}", "all", d, r, if d > 0 { r as f64 / d as f64 } else { f64::NAN });
    if let Some(path) = &args.trace {
        mosaud_core::checkpoint::atomic_write(path, trace.as_bytes()).with_context(|| format!("--trace {}", path.display()))?;
        println!("trace: {}", path.display());
    }
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn bench(args: &BenchArgs) -> Result<()> {
    anyhow::ensure!(args.steps > 0 && args.batch > 0, "--steps and --batch must be at least 1");
    crate::subnormal_mode::set(!args.keep_subnormals, "flush-to-zero (default; --keep-subnormals turns it off)");
    mosaud_core::seed::set_torch_threads(args.threads);
    let mut skills: SkillsConfig = match &args.config {
        Some(p) => MosaudConfig::load(p)?.skills,
        None => SkillsConfig::default(),
    };
    if let Some(b) = args.label_block {
        skills.labels.block_size = b;
    }
    skills.validate()?;
    // Enough distinct chunks for batches without replacement.
    let episodes = (args.batch * 2 / 200 + 2).max(4);
    let ds = match &args.dataset {
        Some(p) => mosaud_data::read_dataset(p).with_context(|| format!("--dataset {}", p.display()))?.dataset,
        None => synthetic_dataset(&SyntheticSpec { episodes, episode_len: 280, ..Default::default() }),
    };
    let out_dir = std::env::temp_dir().join(format!("mosaud-skills-bench-{}", std::process::id()));
    let cfg = PretrainConfig {
        out_dir: out_dir.clone(),
        steps: u64::MAX,
        batch_size: args.batch,
        val_fraction: 0.0,
        checkpoint_every: u64::MAX,
        log_every: u64::MAX,
        device: args.device.clone(),
        ..Default::default()
    };
    let mut run = Pretrainer::open(&ds, &skills, &cfg)?;
    if let Some(c) = &args.checkpoint {
        run.warm_start(c).with_context(|| format!("--checkpoint {}", c.display()))?;
    }
    for fused in [true, false] {
        run.set_fused_gru(fused);
        for _ in 0..args.warmup {
            run.train_step();
        }
    }
    // Fused GRU (what training uses) and plain autograd (the baseline), interleaved step by
    // step so that machine noise hits both alike.
    let (mut ms, mut ms_autograd) = (Vec::new(), Vec::new());
    for _ in 0..args.steps {
        for (fused, out) in [(true, &mut ms), (false, &mut ms_autograd)] {
            run.set_fused_gru(fused);
            let t = Instant::now();
            run.train_step();
            out.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    run.set_fused_gru(true);
    // Phases on one fixed batch: forward (with the autograd graph), forward + backward.
    let data = mosaud_skills::chunks::ChunkData::new(&ds, skills.obs_dim, skills.horizon, run.vae().device());
    // A fixed batch of valid chunk starts of whichever dataset is in use, spread over it.
    let valid = mosaud_skills::chunks::chunk_starts(&mosaud_skills::chunks::segments(&ds, &skills.chunks), skills.horizon, false);
    let starts: Vec<usize> = valid.iter().step_by((valid.len() / args.batch).max(1)).take(args.batch).copied().collect();
    let (obs, actions) = data.gather(&starts);
    let time_ms = |f: &mut dyn FnMut()| {
        let mut v: Vec<f64> = (0..args.steps.min(10))
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v[0]
    };
    let fwd = time_ms(&mut || {
        let _ = run.vae().loss(&obs, &actions);
    });
    let fwd_bwd = time_ms(&mut || {
        let _ = run.vae().loss_backward(&obs, &actions);
    });
    let fwd_bwd_autograd = time_ms(&mut || {
        run.vae().loss(&obs, &actions).loss.backward();
    });
    // The optimiser alone, on a copy of the model with gradients in place.
    let adam_ms = {
        let vae = mosaud_skills::SkillVae::new(&skills, run.vae().device());
        let mut opt = mosaud_nn::Adam::new(vae.var_store(), PretrainConfig::default().adam);
        vae.loss(&obs, &actions).loss.backward();
        time_ms(&mut || opt.step())
    };
    let mean = ms.iter().sum::<f64>() / ms.len() as f64;
    let med = median(&mut ms);
    let med_autograd = median(&mut ms_autograd);
    // On a shared machine the minimum is the best estimate of the uncontended cost.
    let best = ms[0];
    let flops = train_step_flops(&skills, args.batch);
    let floor_ms = flops / (args.peak_gflops * 1e9) * 1e3;
    let weights = args.checkpoint.as_ref().map_or("fresh weights".to_string(), |c| format!("weights and Adam moments of {}", c.display()));
    let subnormals = if args.keep_subnormals { "subnormals kept" } else { "subnormals flushed" };
    println!("pretrain step: batch {}, {} threads, device {}, {weights}, {subnormals}", args.batch, tch::get_num_threads(), args.device);
    println!("  min {best:.1} / median {med:.1} / mean {mean:.1} ms/step over {} steps ({:.2} steps/s at the median)", args.steps, 1e3 / med);
    println!(
        "  {:.2} GFLOP/step (analytic); floor at {} GFLOP/s = {floor_ms:.1} ms; min is {:.2}× the floor ({:.0} GFLOP/s), median {:.2}×",
        flops / 1e9,
        args.peak_gflops,
        best / floor_ms,
        flops / 1e6 / best,
        med / floor_ms
    );
    println!("  phases (min): forward {fwd:.1} ms (autograd), forward+backward {fwd_bwd:.1} ms (fused GRU) vs {fwd_bwd_autograd:.1} ms (autograd), rest of the step (sampling, zero_grad, Adam) ≈ {:.1} ms, of which Adam alone {adam_ms:.1} ms", best - fwd_bwd);
    println!(
        "  baseline, plain autograd GRU, interleaved: min {:.1} / median {med_autograd:.1} ms/step; fused / autograd median ratio {:.3}",
        ms_autograd[0],
        med / med_autograd
    );
    if args.label_rows > 0 {
        let episodes = args.label_rows.div_ceil(280).max(1);
        let ds = synthetic_dataset(&SyntheticSpec { episodes, episode_len: 280, ..Default::default() });
        let vae = run.vae();
        let _ = label_dataset(vae, &synthetic_dataset(&SyntheticSpec { episodes: 2, episode_len: 280, ..Default::default() }));
        let t = Instant::now();
        let labels = label_dataset(vae, &ds);
        let secs = t.elapsed().as_secs_f64();
        println!("labelling: {} chunks in {secs:.2} s → {:.0} rows/s (block {})", labels.len(), labels.len() as f64 / secs, skills.labels.block_size);
    }
    let _ = std::fs::remove_dir_all(&out_dir);
    Ok(())
}
