//! `mosaud dynamics pretrain`: the skill dynamics model D trained offline on the labelled
//! chunks (s₀, ã, s_H) of the run's dataset, with whole episodes held out and early stopping;
//! the checkpoint goes beside the skill checkpoint whose labels it learned from. Parses the
//! flags; the work is `mosaud-dynamics`'s.

use crate::progress_lines::ProgressLines;
use crate::train::{PreparedSkills, TrainArgs, prepare_skills, resolve};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use mosaud_base::config::forbidden_changes;
use mosaud_base::seed::derive_seed;
use mosaud_config::MosaudConfig;
use mosaud_core::torch_setup::seed_torch;
use mosaud_dynamics::{
    DynamicsCheckpointError, DynamicsConfig, ResidualDynamics, load_checkpoint_into, pretrain_offline, read_meta,
    save_checkpoint, split_batch,
};
use std::path::PathBuf;

use crate::dynamics_report as report;

#[derive(Args)]
pub struct DynamicsArgs {
    #[command(subcommand)]
    command: DynamicsCommand,
}

#[derive(Subcommand)]
enum DynamicsCommand {
    /// Pretrain D offline (`[dynamics.pretrain]`) on the labelled chunks of
    /// `pretrain.dataset`; generates the data and pretrains the skills first when they are
    /// missing. Writes `<pretrain.out_dir>/dynamics/` (atomically; the fingerprint of the skill
    /// checkpoint is recorded). Example:
    /// `mosaud dynamics pretrain --config configs/kitchen-complete.toml --preset cpu`
    Pretrain(TrainArgs),
    /// The k-step open-loop prediction error of D (k = 1..5 skill steps) on the held-out
    /// episodes, per state group, beside the copy-the-state baseline and, where the dataset's
    /// simulator states can be recreated, against executing the skills in KitchenEnv; for
    /// one or more models (offline pretrain folders, online MoSAUD run folders). Prints
    /// markdown tables; `--out-png` draws them. Example:
    /// `mosaud dynamics report --config configs/kitchen-complete.toml --preset cpu --out-png dyn.png`
    Report(report::ReportArgs),
}

/// Where the offline dynamics checkpoint of a config lives.
pub fn dynamics_dir(cfg: &MosaudConfig) -> PathBuf {
    cfg.pretrain.out_dir.join("dynamics")
}

pub fn run(args: &DynamicsArgs) -> Result<()> {
    match &args.command {
        DynamicsCommand::Pretrain(a) => pretrain(a),
        DynamicsCommand::Report(a) => report::run(a),
    }
}

fn pretrain(args: &TrainArgs) -> Result<()> {
    let cfg = resolve(args)?;
    let source = args.config.display().to_string();
    cfg.dynamics.validate().with_context(|| format!("config {source}"))?;
    let prepared = prepare_skills(&cfg, &source, None)?;
    pretrain_offline_dynamics(&cfg, &prepared)?;
    Ok(())
}

/// The smoke preset's offline schedule (`--preset smoke` of `train` and `dynamics
/// pretrain`): two validation measurements in a few seconds.
pub fn smoke_schedule(cfg: &mut MosaudConfig) {
    let p = &mut cfg.dynamics.pretrain;
    (p.max_steps, p.eval_every, p.batch_size) = (40, 20, 32);
}

/// Trains D on the labelled chunks of `prepared` (whole episodes held out) and writes
/// [`dynamics_dir`]; returns the trained model.
pub fn pretrain_offline_dynamics(cfg: &MosaudConfig, prepared: &PreparedSkills) -> Result<ResidualDynamics> {
    let PreparedSkills { vae, provenance, dataset, offline } = prepared;
    let dir = dynamics_dir(cfg);
    let _lock = mosaud_core::dir_lock::DirLock::acquire(&dir, "mosaud dynamics pretrain")?;
    // The episode of every labelled chunk (row i of the labels starts at `starts[i]`).
    let starts = mosaud_skills::labels::label_starts(dataset, vae.config());
    let episodes = dataset.episodes();
    let episode_of: Vec<usize> = starts
        .iter()
        .map(|&row| episodes.iter().position(|e| e.contains(&row)).expect("a chunk starts inside an episode"))
        .collect();
    if episode_of.len() != offline.len() {
        bail!("the cached labels ({}) do not match the dataset's chunks ({})", offline.len(), episode_of.len());
    }
    let p = &cfg.dynamics.pretrain;
    let (train, val) = split_batch(offline, &episode_of, p.val_fraction, p.seed)?;
    // Torch draws the initial weights and the dropout masks: seeded, so a rerun repeats.
    seed_torch(derive_seed(p.seed, "dynamics/pretrain/torch"));
    let mut model = ResidualDynamics::new(&cfg.dynamics, tch::Device::Cpu)?;
    eprintln!(
        "dynamics pretraining: {} training and {} held-out chunks, at most {} steps",
        train.len(),
        val.len(),
        p.max_steps
    );
    let bar = ProgressBar::new(p.max_steps as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise} < {eta_precise}] {wide_bar} {pos}/{len} steps {msg}",
        )
        .expect("static template"),
    );
    let mut lines = ProgressLines::new(p.max_steps as u64, 0, "steps");
    let report = pretrain_offline(&mut model, &train, &val, p, &mut |e| {
        let msg = format!("held-out MSE {:.3e} (best {:.3e})", e.val_mse, e.best_val_mse);
        bar.set_position(e.step as u64);
        lines.update(e.step as u64, || msg.clone());
        bar.set_message(msg);
    })?;
    bar.finish();
    save_checkpoint(&dir, &model, &report, &provenance.skills_weights_sha256)?;
    println!(
        "dynamics: held-out MSE {:.4e} at step {} (copy-the-state baseline {:.4e}, untrained {:.4e}){}",
        report.best_val_mse,
        report.best_step,
        report.copy_baseline_mse,
        report.initial_val_mse,
        if report.stopped_early { ", stopped early" } else { "" }
    );
    println!("  checkpoint: {}", dir.display());
    Ok(model)
}

/// D for a MoSAUD run: with `dynamics.offline`, the offline checkpoint of these skills
/// (pretrained now if it is missing); otherwise fresh weights from the run's seed.
pub fn run_dynamics(cfg: &MosaudConfig, prepared: &PreparedSkills) -> Result<ResidualDynamics> {
    if !cfg.dynamics.offline {
        seed_torch(derive_seed(cfg.online.seed, "online/dynamics"));
        return Ok(ResidualDynamics::new(&cfg.dynamics, tch::Device::Cpu)?);
    }
    let dir = dynamics_dir(cfg);
    let sha = &prepared.provenance.skills_weights_sha256;
    let meta = match read_meta(&dir, sha) {
        Ok(meta) => meta,
        Err(DynamicsCheckpointError::Missing { .. }) => {
            eprintln!("no offline dynamics checkpoint in {}: pretraining D first", dir.display());
            pretrain_offline_dynamics(cfg, prepared)?;
            read_meta(&dir, sha)?
        }
        Err(e) => return Err(e.into()),
    };
    // The online switch may differ; anything else means D was pretrained for another config.
    let saved = DynamicsConfig { online: cfg.dynamics.online, ..meta.config.clone() };
    let changed = forbidden_changes(&saved, &cfg.dynamics);
    if !changed.is_empty() {
        bail!(
            "the offline dynamics checkpoint {} was pretrained with other settings ({}); run `mosaud dynamics pretrain` with this config, or delete that folder",
            dir.display(),
            changed.iter().map(|k| format!("`dynamics.{k}`")).collect::<Vec<_>>().join(", ")
        );
    }
    let mut model = ResidualDynamics::new(&cfg.dynamics, tch::Device::Cpu)?;
    load_checkpoint_into(&dir, sha, &mut model)?;
    Ok(model)
}
