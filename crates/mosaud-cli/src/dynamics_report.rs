//! `mosaud dynamics report`: how accurate D is over the 1..K skill steps the planner rolls it
//! (K = 5, `reference-algorithm.md` §9.2) on the held-out episodes of the dynamics
//! pretraining split: D chained open loop along consecutive labelled chunks against the
//! recorded states, per kitchen state group, beside the copy-the-state baseline; and, where
//! the simulator state of the rows can be recreated, against executing the same skills with
//! the skill decoder in `KitchenEnv` from that state. Numbers: `mosaud_dynamics::report`;
//! picture and tables: `mosaud_plot::dynamics_errors`.
//!
//! **Simulator state.** No dataset file stores qvel: D4RL's, Minari's and ours keep only the
//! noisy qpos as the observation. Files of `mosaud data generate` store each episode's env
//! noise seed, and replaying its recorded actions from `reset(seed)` reproduces its recorded
//! observations bit for bit (`kitchen-env.md` §14.7), so that replay recreates the full state
//! (qpos, qvel) of every row; it is checked bit for bit here, and the `env` columns start
//! from it with `KitchenEnv::set_state` (a fresh noisy observation, decoder mean actions).
//! For files without seeds (D4RL, Minari) the columns are absent and the report says why.

use crate::train::{PreparedSkills, TrainArgs, prepare_skills, resolve};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mosaud_core::checkpoint::sha256_file;
use mosaud_core::kitchen_dims::AGENT_OBS_DIM;
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::tanh_space::from_tanh;
use mosaud_core::{Env, SkillModel};
use mosaud_dynamics::{
    DynamicsConfig, GroupedMse, KITCHEN_GROUPS, KStepErrors, OfflinePretrainConfig, ResidualDynamics,
};
use mosaud_dynamics::{Rollout, build_chains, load_checkpoint, rollout, split_by_episode};
use mosaud_env::{KitchenEnv, execute_skill};
use mosaud_online::checkpoint::{FORMAT, META_FILE, RunMeta};
use mosaud_plot::{Dash, ErrorPanel, ErrorSeries, ErrorSpec, draw_errors, error_tables};
use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use tch::{Device, Tensor};

mod env_replay;
mod variants;

use env_replay::{EnvColumns, Held, env_columns};
use variants::{Variant, load_variants, sources};

const EXAMPLES: &str = "\
Examples:
  # the offline D of the cpu preset (runs/kitchen-complete/pretrain/dynamics)
  mosaud dynamics report --config configs/kitchen-complete.toml --preset cpu --out-png plots/dyn.png --out-table plots/dyn.md

  # offline-only, online-only and both: a pretrain folder and two online MoSAUD run folders
  mosaud dynamics report --config configs/kitchen-complete.toml --preset cpu \\
      --checkpoint offline=runs/kitchen-complete/pretrain/dynamics \\
      --checkpoint online-only=runs/mosaud-online-only --checkpoint both=runs/mosaud-both --out-png plots/dyn.png";

#[derive(clap::Args)]
#[command(after_help = EXAMPLES)]
pub struct ReportArgs {
    #[command(flatten)]
    train: TrainArgs,
    /// A dynamics model, `LABEL=PATH`: PATH is a dynamics pretrain folder (`<pretrain.out_dir>/dynamics`) or an
    /// online MoSAUD run folder (`<online.out_dir>`; its newest checkpoint's D). Repeatable; default:
    /// `offline=<pretrain.out_dir>/dynamics`.
    #[arg(long = "checkpoint", value_name = "LABEL=PATH")]
    checkpoints: Vec<String>,
    /// Another dataset file than `pretrain.dataset` (the split rule and the skill labels are applied to it).
    #[arg(long, value_name = "FILE")]
    dataset: Option<PathBuf>,
    /// The longest open-loop prediction, in skill steps.
    #[arg(long, default_value_t = 5)]
    max_k: usize,
    /// Write the plot (one log-scale panel per state group) to this PNG.
    #[arg(long, value_name = "FILE.png")]
    out_png: Option<PathBuf>,
    /// Also write the tables to this markdown file (they are always printed).
    #[arg(long, value_name = "FILE.md")]
    out_table: Option<PathBuf>,
    /// Every episode, not only those the dynamics pretraining held out.
    #[arg(long)]
    all_episodes: bool,
    /// The env columns execute from every N-th start row of each episode (default: H, the skill horizon).
    #[arg(long, value_name = "N")]
    env_every: Option<usize>,
    /// Leave out the env columns.
    #[arg(long)]
    no_env: bool,
    /// Seed of the env's observation noise in the env columns.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The series (the copy baseline, each model; then the env's drift from the demo and each
/// model against the env), one panel per state group, and the row counts; no title.
fn spec(models: &[Variant], recorded: &[Vec<KStepErrors>], executed: &[Vec<KStepErrors>], dims: usize) -> ErrorSpec {
    let mut series = vec![ErrorSeries { label: "copy state".into(), colour: None, dash: Dash::Dotted }];
    let mut columns: Vec<Vec<&GroupedMse>> = vec![recorded[0].iter().map(|e| &e.copy).collect()];
    for (i, v) in models.iter().enumerate() {
        series.push(ErrorSeries { label: v.label.clone(), colour: Some(i), dash: Dash::Solid });
        columns.push(recorded[i].iter().map(|e| &e.model).collect());
    }
    let mut counts = vec![("windows".to_string(), recorded[0].iter().map(|e| e.copy.n).collect())];
    if !executed.is_empty() {
        series.push(ErrorSeries { label: "env vs recorded".into(), colour: None, dash: Dash::Dashed });
        columns.push(executed[0].iter().map(|e| e.recorded.as_ref().expect("against executed states")).collect());
        for (i, v) in models.iter().enumerate() {
            series.push(ErrorSeries { label: format!("env: {}", v.label), colour: Some(i), dash: Dash::Dashed });
            columns.push(executed[i].iter().map(|e| &e.model).collect());
        }
        counts.push(("env windows".into(), executed[0].iter().map(|e| e.model.n).collect()));
    }
    let mut groups = vec![(format!("all {dims} dims"), None)];
    if dims == AGENT_OBS_DIM {
        groups.extend(
            KITCHEN_GROUPS.iter().enumerate().map(|(i, g)| (format!("{} ({})", g.name, g.indices.len()), Some(i))),
        );
    }
    let panels: Vec<ErrorPanel> = groups
        .into_iter()
        .map(|(title, g)| {
            let at = |e: &GroupedMse| g.map_or(e.mse, |i| e.groups[i].1);
            ErrorPanel { title, values: columns.iter().map(|c| c.iter().map(|e| at(e)).collect()).collect() }
        })
        .collect();
    ErrorSpec { title: String::new(), y_label: String::new(), series, panels, counts }
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let mut cfg = resolve(&args.train)?;
    let source = args.train.config.display().to_string();
    if args.max_k == 0 {
        bail!("--max-k must be at least 1");
    }
    if let Some(d) = &args.dataset {
        cfg.pretrain.dataset = d.clone();
    }
    let sources = sources(args, &crate::dynamics::dynamics_dir(&cfg))?;
    let skills_dir = cfg.pretrain.out_dir.join(mosaud_skills::trainer::CHECKPOINT_DIR);
    let Some(skill_meta) = mosaud_skills::checkpoint::read_meta(&skills_dir)? else {
        bail!("no skill checkpoint in {}: pretrain the skills (and D) with this config first", skills_dir.display());
    };
    if !cfg.pretrain.dataset.is_file() {
        bail!("the dataset {} does not exist (`pretrain.dataset` or --dataset)", cfg.pretrain.dataset.display());
    }
    // Report on the skills as they are: never pretrain them further here.
    cfg.pretrain.steps = cfg.pretrain.steps.min(skill_meta.step);
    let prepared = prepare_skills(&cfg, &source, None)?;
    let models = load_variants(sources, &prepared)?;
    let (ds, h) = (&prepared.dataset, prepared.vae.horizon());
    let starts = mosaud_skills::labels::label_starts(ds, prepared.vae.config());
    let all = ds.episodes();
    let episode_of: Vec<usize> = starts.iter().map(|&r| all.partition_point(|e| e.end <= r)).collect();
    let split = models.iter().find_map(|v| v.split.clone()).unwrap_or_else(|| cfg.dynamics.pretrain.clone());
    let episodes: Vec<usize> = if args.all_episodes {
        (0..all.len()).collect()
    } else {
        let (_, val) = split_by_episode(&episode_of, split.val_fraction, split.seed)?;
        let mut e: Vec<usize> = val.iter().map(|&i| episode_of[i]).collect();
        e.dedup();
        e
    };
    let ranges: Vec<Range<usize>> = episodes.iter().map(|&e| all[e].clone()).collect();
    let chains = build_chains(&starts, &ranges, h);
    if chains.is_empty() {
        bail!("the {} episodes used hold no labelled chunk", episodes.len());
    }
    let rolls: Vec<Rollout> =
        models.iter().map(|v| rollout(&v.model, &prepared.offline, &chains, args.max_k)).collect();
    let held = Held { prepared: &prepared, starts: &starts, episodes: &episodes, ranges: &ranges, chains: &chains };
    let env = env_columns(args, &cfg.pretrain.dataset, &held, &rolls[0])?;
    let recorded: Vec<Vec<KStepErrors>> = rolls.iter().map(Rollout::against_recorded).collect();
    let executed: Vec<Vec<KStepErrors>> = match &env {
        EnvColumns::Present { targets, .. } => rolls.iter().map(|r| r.against(targets)).collect(),
        EnvColumns::Absent(_) => Vec::new(),
    };

    let dims = prepared.vae.observation_dim();
    let data = cfg.pretrain.dataset.file_stem().map_or(ds.name.clone(), |s| s.to_string_lossy().into_owned());
    let spec = ErrorSpec {
        title: format!("{data}: k-step open-loop error of D"),
        y_label: "MSE (log scale)".into(),
        ..spec(&models, &recorded, &executed, dims)
    };

    let mut text = format!(
        "## k-step open-loop error of D on {data}\n\n{} episodes ({}) of {}: {}; H = {h} env steps per skill; MSE over rows and dims.\n\n- `copy state`: ŝ_k = s_t (no change).\n",
        episodes.len(),
        if args.all_episodes {
            "all".to_string()
        } else {
            format!("held out by the split val_fraction = {}, seed = {}", split.val_fraction, split.seed)
        },
        cfg.pretrain.dataset.display(),
        format_args!(
            "{} start windows, D chained along the labelled skills of consecutive chunks",
            recorded[0][0].copy.n
        ),
    );
    for v in &models {
        text.push_str(&format!("- `{}`: {}\n", v.label, v.origin));
    }
    if models.iter().any(|v| v.split.is_none()) {
        text.push_str("- models from online runs (with `dynamics.online`) trained on every chunk of the dataset too (the offline half of their batches): the episodes are held out of the offline pretraining only.\n");
    }
    match &env {
        EnvColumns::Present { windows, failed, every, .. } => text.push_str(&format!(
            "- `env …`: the same skills executed in KitchenEnv with the decoder's mean actions from the simulator state at rows 0, {every}, {}, … of each episode ({windows} windows, {failed} cut short by the env), recreated by replaying each episode from its noise seed; `env vs recorded` is the execution's drift from the demo, `env: <model>` D against the execution.\n",
            2 * every
        )),
        EnvColumns::Absent(why) => text.push_str(&format!("- no `env` columns: {why}.\n")),
    }
    text.push('\n');
    text.push_str(&error_tables(&spec)?);
    print!("{text}");
    if let Some(path) = &args.out_table {
        mosaud_core::atomic::atomic_write(path, text.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    if let Some(path) = &args.out_png {
        draw_errors(path, &spec)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
