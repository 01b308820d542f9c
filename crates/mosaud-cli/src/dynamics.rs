//! `mosaud dynamics pretrain`: the skill dynamics model D trained offline on the labelled
//! chunks (s₀, ã, s_H) of the run's dataset, with whole episodes held out and early stopping;
//! the checkpoint goes beside the skill checkpoint whose labels it learned from. Parses the
//! flags; the work is `mosaud-dynamics`'s.

use crate::train::{PreparedSkills, TrainArgs, TrainPreset, prepare_skills, resolve};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use mosaud_dynamics::{ResidualDynamics, pretrain_offline, save_checkpoint, split_batch};
use std::path::PathBuf;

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
}

/// Where the offline dynamics checkpoint of a config lives.
pub fn dynamics_dir(cfg: &mosaud_config::MosaudConfig) -> PathBuf {
    cfg.pretrain.out_dir.join("dynamics")
}

pub fn run(args: &DynamicsArgs) -> Result<()> {
    match &args.command {
        DynamicsCommand::Pretrain(a) => pretrain(a),
    }
}

fn pretrain(args: &TrainArgs) -> Result<()> {
    let mut cfg = resolve(args)?;
    if matches!(args.preset, Some(TrainPreset::Smoke)) {
        // Enough steps for two validation measurements in a few seconds.
        let p = &mut cfg.dynamics.pretrain;
        (p.max_steps, p.eval_every, p.batch_size) = (40, 20, 32);
    }
    let source = args.config.display().to_string();
    cfg.dynamics.validate().with_context(|| format!("config {source}"))?;
    let PreparedSkills { vae, provenance, dataset, offline } = prepare_skills(&cfg, &source)?;
    // The episode of every labelled chunk (row i of the labels starts at `starts[i]`).
    let starts = mosaud_skills::labels::label_starts(&dataset, vae.config());
    let episodes = dataset.episodes();
    let episode_of: Vec<usize> = starts
        .iter()
        .map(|&row| episodes.iter().position(|e| e.contains(&row)).expect("a chunk starts inside an episode"))
        .collect();
    if episode_of.len() != offline.len() {
        bail!("the cached labels ({}) do not match the dataset's chunks ({})", offline.len(), episode_of.len());
    }
    let p = &cfg.dynamics.pretrain;
    let (train, val) = split_batch(&offline, &episode_of, p.val_fraction, p.seed)?;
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
    let report = pretrain_offline(&mut model, &train, &val, p, &mut |e| {
        bar.set_position(e.step as u64);
        bar.set_message(format!("held-out MSE {:.3e} (best {:.3e})", e.val_mse, e.best_val_mse));
    })?;
    bar.finish();
    let dir = dynamics_dir(&cfg);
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
    Ok(())
}
