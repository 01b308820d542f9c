//! `mosaud train`: the online phase (SUPE) end to end. Generates the dataset and pretrains the
//! skills when they are missing, then trains online in `online.out_dir`, resuming a run that
//! is there.

use crate::progress_lines::ProgressLines;
use crate::stop_signals::StopSignals;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mosaud_config::{MosaudConfig, apply_sets};
use mosaud_env::{TaskSelection, load_shared_model};
use mosaud_online::{Finish, OnlinePreset, OnlineRun, Planning, Provenance, RunInputs, open_run_dir, train};
use mosaud_skills::{Preset, load_skill_model};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum TrainPreset {
    /// Every phase and three evaluations in well under a minute (pretraining: 30 steps;
    /// planners: 64 candidates).
    Smoke,
    /// About 45 minutes of online training on 2 CPU cores (pretraining: the cpu preset).
    Cpu,
    /// The reference: 300,000 env steps, UTD 20 × 4 rounds (pretraining: 1,000,000 steps).
    Paper,
}

#[derive(clap::Args)]
pub struct TrainArgs {
    /// Run configuration (`configs/<dataset>.toml`).
    #[arg(long)]
    pub config: PathBuf,
    /// Run size; it sets `[online]`'s schedule and, if the skills must be pretrained, the
    /// pretraining length. Without it the config's values are used.
    #[arg(long, value_enum)]
    pub preset: Option<TrainPreset>,
    /// Override any config key by its path, after the preset: `--set sac.tau=0.01
    /// --set online.seed=2`. Repeatable; an unknown key is refused by name. `--set
    /// precision=bf16` runs every network's matmuls on the CPU's AMX units (docs/precision.md).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// The config after the file, the preset and the `--set`s.
pub fn resolve(args: &TrainArgs) -> Result<MosaudConfig> {
    let mut cfg = MosaudConfig::load(&args.config)?;
    if let Some(p) = args.preset {
        let (online, pretrain) = match p {
            TrainPreset::Smoke => (OnlinePreset::Smoke, Preset::Smoke),
            TrainPreset::Cpu => (OnlinePreset::Cpu, Preset::Cpu),
            TrainPreset::Paper => (OnlinePreset::Paper, Preset::Reference),
        };
        online.apply(&mut cfg.online);
        pretrain.apply(&mut cfg.pretrain);
        if matches!(p, TrainPreset::Smoke) {
            crate::dynamics::smoke_schedule(&mut cfg);
            mosaud_config::smoke_planners(&mut cfg.planner);
        }
    }
    Ok(apply_sets(&cfg, &args.sets)?.with_component_precisions())
}

/// Generates `pretrain.dataset` when it is missing and names one of the generated datasets.
fn ensure_dataset(cfg: &MosaudConfig) -> Result<()> {
    let path = &cfg.pretrain.dataset;
    if path.as_os_str().is_empty() {
        bail!("`pretrain.dataset` is not set: name the dataset file in the config or with --set pretrain.dataset=…");
    }
    if path.exists() {
        return Ok(());
    }
    let TaskSelection::Named(set) = cfg.env.tasks else {
        bail!(
            "the dataset {} (`pretrain.dataset`) does not exist; generate it with `mosaud data generate`",
            path.display()
        );
    };
    eprintln!("{} is missing: generating the scripted {} dataset", path.display(), set.name());
    crate::data::generate_file(&mosaud_scripted::generate::GenerateSpec::new(set, 0), path, false)
}

/// What the online phase and the dynamics pretraining need from the offline half: the
/// frozen skill model, its checkpoint's fingerprint, the dataset and its labelled chunks.
pub struct PreparedSkills {
    pub vae: mosaud_skills::SkillVae,
    pub provenance: Provenance,
    pub dataset: mosaud_data::Dataset,
    /// Every labelled chunk (`mosaud_skills::labels_cached`).
    pub offline: mosaud_core::SkillBatch,
}

/// Generates the dataset and pretrains the skills when they are missing, then loads the skill
/// model and the (cached) labels of every chunk. `source` names the config in errors.
///
/// With `signals`, a SIGINT/SIGTERM during that pretraining stops it at its next checkpoint
/// step and ends the process (exit 130/143; the same command continues); without, a signal
/// keeps its default action and loses at most the steps since the last checkpoint.
pub fn prepare_skills(cfg: &MosaudConfig, source: &str, signals: Option<&StopSignals>) -> Result<PreparedSkills> {
    ensure_dataset(cfg)?;
    let skills_dir = cfg.pretrain.out_dir.join(mosaud_skills::trainer::CHECKPOINT_DIR);
    let pretrained = mosaud_skills::checkpoint::read_meta(&skills_dir)?.map_or(0, |m| m.step);
    if pretrained < cfg.pretrain.steps {
        eprintln!(
            "the skill checkpoint in {} has {pretrained} of {} pretraining steps: pretraining the skills first",
            skills_dir.display(),
            cfg.pretrain.steps
        );
        // A stop is reported by the pretraining itself ("pretraining stopped at step …").
        let (_, stopped) = crate::pretrain::pretrain_until(cfg, source, &|| signals.is_some_and(|s| s.requested()))?;
        if let Some(s) = signals.filter(|_| stopped) {
            std::process::exit(s.exit_code());
        }
    }
    // Before any torch work, so that libtorch's worker threads start with this mode.
    crate::subnormal_mode::set(cfg.pretrain.flush_subnormals, "`pretrain.flush_subnormals`");
    if cfg.online.threads > 0 {
        mosaud_core::torch_setup::set_torch_threads(cfg.online.threads);
    }
    let (vae, skill_meta) = load_skill_model(&skills_dir, tch::Device::Cpu)
        .with_context(|| format!("loading the skill checkpoint {}", skills_dir.display()))?;
    if !vae.config().same_model(&cfg.skills) {
        bail!(
            "the skill checkpoint {} was trained with another `[skills]` config than {source}; set `pretrain.out_dir` to a fresh folder to pretrain anew",
            skills_dir.display()
        );
    }
    let dataset = mosaud_data::read_dataset(&cfg.pretrain.dataset)
        .with_context(|| format!("reading `pretrain.dataset` = {}", cfg.pretrain.dataset.display()))?
        .dataset;
    let dataset_fp = mosaud_skills::fingerprint::dataset_fingerprint(&dataset);
    let matched = mosaud_skills::data_match::check_training_data(&skill_meta, &skills_dir, &dataset, &dataset_fp)
        .with_context(|| {
        format!(
            "`pretrain.dataset` = {} does not fit the skills in `pretrain.out_dir`; set `pretrain.out_dir` to a fresh folder to pretrain on it, or `pretrain.dataset` to the data the skills were trained on",
            cfg.pretrain.dataset.display()
        )
    })?;
    if matched == mosaud_skills::data_match::DataMatch::SameInputs {
        eprintln!(
            "the skills in {} were trained on `{}`, which has the same observations, actions and episodes as {} (other rewards or goals): using them",
            skills_dir.display(),
            skill_meta.dataset_name,
            cfg.pretrain.dataset.display()
        );
    }
    let provenance =
        Provenance { skills_weights_sha256: skill_meta.weights_sha256.clone(), dataset_fingerprint: dataset_fp };
    let (offline, _) =
        mosaud_skills::labels_cached(&vae, &skill_meta.weights_sha256, &dataset, &skills_dir.join("labels"))?;
    Ok(PreparedSkills { vae, provenance, dataset, offline })
}

/// What a MoSAUD run plans with: `planner` (`None` for SUPE) and the dynamics model D of
/// these skills (its offline checkpoint, pretrained now if missing, or fresh weights).
pub fn planning(
    cfg: &MosaudConfig,
    planner: Option<Box<dyn mosaud_online::CheckpointedPlanner>>,
    prepared: &PreparedSkills,
) -> Result<Option<Planning>> {
    let Some(planner) = planner else { return Ok(None) };
    Ok(Some(Planning {
        planner,
        dynamics: Box::new(crate::dynamics::run_dynamics(cfg, prepared)?),
        train_dynamics_online: cfg.dynamics.online,
        settings: mosaud_config::planning_settings(cfg),
        settings_may_change: mosaud_config::planning_settings_may_change(),
    }))
}

pub fn run(args: &TrainArgs) -> Result<()> {
    let cfg = resolve(args)?;
    let source = args.config.display().to_string();
    cfg.skills.validate().with_context(|| format!("config {source}"))?;
    cfg.sac.validate().with_context(|| format!("config {source}"))?;
    cfg.explore.validate().with_context(|| format!("config {source}"))?;
    cfg.online.validate(cfg.skills.horizon).with_context(|| format!("config {source}"))?;
    // MoSAUD: the planner `online.planner` names (checked before any long work) and the
    // dynamics model it plans with.
    let planner = mosaud_config::build_planner(&cfg).with_context(|| format!("config {source}"))?;
    // Installed before any long work: the skill pretraining that may come first stops at its
    // next checkpoint too. Online, a first signal stops at the next episode end.
    let signals = StopSignals::install()?;
    let prepared = prepare_skills(&cfg, &source, Some(&signals))?;
    let planning = planning(&cfg, planner, &prepared)?;
    let PreparedSkills { vae, provenance, offline, .. } = prepared;
    let model = load_shared_model().context("loading the kitchen model (run `cargo xtask setup`)")?;
    let run_dir = cfg.online.out_dir.clone();
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating the run folder {}", run_dir.display()))?;
    let mut run = OnlineRun::new(RunInputs {
        online: cfg.online.clone(),
        env: cfg.env.clone(),
        sac: cfg.sac.clone(),
        explore: cfg.explore.clone(),
        vae,
        offline,
        model,
        planning,
    })?;
    let (mut log, resumed) = open_run_dir(&mut run, &run_dir, &provenance)?;
    let resolved = toml::to_string(&cfg).expect("configs serialise");
    mosaud_core::atomic::atomic_write(&run_dir.join("config.toml"), resolved.as_bytes())?;
    if let Some(m) = &resumed {
        eprintln!("resuming {} at env step {} (skill step {})", run_dir.display(), m.env_step, m.skill_step);
    }
    let stop = Arc::new(AtomicBool::new(false));
    let finish = {
        let bar = progress_bar(cfg.online.max_env_steps, run.counters().env_step);
        let mut lines = ProgressLines::new(cfg.online.max_env_steps, run.counters().env_step, "env steps");
        let started = (std::time::Instant::now(), run.counters().env_step);
        let mut on_step = |p: &mosaud_online::Progress| {
            let signalled = signals.requested();
            if signalled && !stop.swap(true, Ordering::SeqCst) {
                bar.println("stop requested: finishing this episode, then writing a checkpoint");
            }
            bar.set_position(p.counters.env_step.min(p.max_env_steps));
            let sps = (p.counters.env_step - started.1) as f64 / started.0.elapsed().as_secs_f64().max(1e-9);
            let eval = p.last_eval_return.map_or("–".into(), |r| format!("{r:.2}"));
            lines.update(p.counters.env_step, || format!("last eval return {eval}"));
            bar.set_message(format!("{sps:.0} env steps/s, last eval return {eval}"));
        };
        let f = train(&mut run, &run_dir, &mut log, &provenance, &stop, &mut on_step);
        bar.finish();
        f?
    };
    report(&run_dir, finish, run.counters().env_step);
    match finish {
        Finish::Done => Ok(()),
        Finish::Stopped => std::process::exit(signals.exit_code()),
    }
}

fn progress_bar(total: u64, at: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise} < {eta_precise}] {wide_bar} {pos}/{len} env steps {msg}",
        )
        .expect("static template"),
    );
    bar.set_position(at);
    bar.reset_eta();
    bar
}

fn report(run_dir: &Path, finish: Finish, env_step: u64) {
    let what = match finish {
        Finish::Done => "finished",
        Finish::Stopped => "stopped (run the same command to continue)",
    };
    println!("online run {what} at env step {env_step}");
    println!("  evaluation curve: {}", run_dir.join(mosaud_online::log::EVAL_FILE).display());
    println!("  training metrics: {}", run_dir.join(mosaud_online::log::METRICS_FILE).display());
    println!(
        "  tensorboard:      tensorboard --logdir {}",
        run_dir.join(mosaud_online::log::TENSORBOARD_DIR).display()
    );
    println!("  checkpoint:       {}", run_dir.join(mosaud_online::train::CHECKPOINT_DIR).display());
}
