//! `mosaud pretrain`: offline skill pretraining (the SUPE/OPAL VAE) with a progress bar,
//! a metrics CSV, and resumable checkpoints in `pretrain.out_dir`. SIGINT/SIGTERM stop it at
//! the next checkpoint step (exit 130/143), where a resume continues bit for bit.

use crate::progress_lines::ProgressLines;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use mosaud_config::MosaudConfig;
use mosaud_skills::{Preset, Pretrainer};
use std::path::PathBuf;

/// Named run sizes (they override `pretrain.steps`, `batch_size`, `log_every`,
/// `checkpoint_every`).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum PresetArg {
    /// 30 steps of batch 32: seconds, to check the wiring.
    Smoke,
    /// 25,000 steps of batch 256: tens of minutes on 2 CPU cores (docs/skills.md has the
    /// measured wall time).
    Cpu,
    /// The reference: 1,000,000 steps of batch 256.
    Reference,
}

impl From<PresetArg> for Preset {
    fn from(p: PresetArg) -> Self {
        match p {
            PresetArg::Smoke => Preset::Smoke,
            PresetArg::Cpu => Preset::Cpu,
            PresetArg::Reference => Preset::Reference,
        }
    }
}

#[derive(clap::Args)]
pub struct PretrainArgs {
    /// Run configuration (`configs/<dataset>.toml`); its `[skills]` and `[pretrain]` apply.
    #[arg(long)]
    config: PathBuf,
    /// Run size preset; without it the config's values are used.
    #[arg(long, value_enum)]
    preset: Option<PresetArg>,
    /// Overrides `pretrain.dataset`.
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Overrides `pretrain.out_dir`.
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Overrides `pretrain.steps` (after the preset).
    #[arg(long)]
    steps: Option<u64>,
}

pub fn run(args: &PretrainArgs) -> Result<()> {
    let mut cfg = MosaudConfig::load(&args.config)?;
    let p = &mut cfg.pretrain;
    if let Some(preset) = args.preset {
        Preset::from(preset).apply(p);
    }
    if let Some(d) = &args.dataset {
        p.dataset = d.clone();
    }
    if let Some(o) = &args.out_dir {
        p.out_dir = o.clone();
    }
    if let Some(s) = args.steps {
        p.steps = s;
    }
    // A first SIGINT/SIGTERM asks for a stop at the next checkpoint step.
    let signals = crate::stop_signals::StopSignals::install()?;
    let (_, stopped) = pretrain_until(&cfg, &args.config.display().to_string(), &|| signals.requested())?;
    if stopped {
        std::process::exit(signals.exit_code());
    }
    Ok(())
}

/// Pretrains (or resumes pretraining) as `cfg` says, with a progress bar, and stops at the
/// first checkpoint step after `stop()` turns true; returns the checkpoint folder and whether
/// it stopped before `pretrain.steps`. `source` names where the config came from, for messages.
pub fn pretrain_until(cfg: &MosaudConfig, source: &str, stop: &dyn Fn() -> bool) -> Result<(PathBuf, bool)> {
    let ctx = |field: &str| format!("config {source}: {field}");
    cfg.skills.validate().map_err(anyhow::Error::from).with_context(|| ctx("[skills]"))?;
    cfg.pretrain.validate().map_err(anyhow::Error::from).with_context(|| ctx("[pretrain]"))?;
    anyhow::ensure!(
        !cfg.pretrain.dataset.as_os_str().is_empty(),
        "config {source}: `pretrain.dataset` is not set; give the dataset file there or with --dataset"
    );
    // Before any torch work, so that libtorch's worker threads start with this mode.
    crate::subnormal_mode::set(cfg.pretrain.flush_subnormals, "`pretrain.flush_subnormals`");
    if cfg.pretrain.threads > 0 {
        mosaud_core::torch_setup::set_torch_threads(cfg.pretrain.threads);
    }
    let loaded = mosaud_data::read_dataset(&cfg.pretrain.dataset)
        .with_context(|| format!("reading the dataset of `pretrain.dataset` = {}", cfg.pretrain.dataset.display()))?;
    let ds = loaded.dataset;
    tracing::info!(dataset = %cfg.pretrain.dataset.display(), rows = ds.len(), episodes = ds.episode_ends.len(), "dataset loaded");

    // One writer per pretraining folder (held until the pretraining returns).
    let _lock = mosaud_core::dir_lock::DirLock::acquire(&cfg.pretrain.out_dir, "mosaud pretrain")?;
    let mut run = Pretrainer::open(&ds, &cfg.skills, &cfg.pretrain)?;
    let (n_train, n_val) = run.chunk_counts();
    tracing::info!(
        train_chunks = n_train,
        val_chunks = n_val,
        start_step = run.step(),
        steps = cfg.pretrain.steps,
        threads = tch::get_num_threads(),
        out_dir = %cfg.pretrain.out_dir.display(),
        "pretraining"
    );
    let bar = ProgressBar::new(cfg.pretrain.steps);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise} < {eta_precise}] {wide_bar} {pos}/{len} {per_sec} {msg}",
        )
        .expect("static template"),
    );
    bar.set_position(run.step());
    bar.reset_eta();
    let mut lines = ProgressLines::new(cfg.pretrain.steps, run.step(), "steps");
    let mut last_val = String::from("no validation yet");
    // Run from checkpoint step to checkpoint step (the same steps, rows and checkpoints as
    // one call), so that a stop lands where a resume is exact: the RNG streams are reseeded
    // from (seed, step) only at multiples of `checkpoint_every`.
    let every = cfg.pretrain.checkpoint_every;
    let mut last = None;
    let mut stopped = false;
    while run.step() < cfg.pretrain.steps {
        if stop() {
            // On stderr whether or not the bar is drawn, so that a grid step's log says so.
            bar.suspend(|| eprintln!("pretraining stopped at step {} (run the same command to continue)", run.step()));
            stopped = true;
            break;
        }
        let next = (run.step() / every + 1) * every;
        let rows = run.run(Some(next), &mut |step, row| {
            bar.set_position(step);
            if let Some(r) = row {
                last_val = format!("val nll {:.3} kl {:.3}", r.val_nll, r.val_kl);
                bar.set_message(last_val.clone());
            }
            lines.update(step, || last_val.clone());
            if stop() && !step.is_multiple_of(every) {
                bar.set_message("stop requested: finishing up to the next checkpoint");
            }
        });
        last = rows.inspect_err(|_| bar.abandon())?.pop().or(last);
    }
    bar.finish();
    if let Some(r) = last.filter(|_| !stopped) {
        tracing::info!(step = r.step, val_nll = r.val_nll, val_kl = r.val_kl, "pretraining done");
    }
    let dir = cfg.pretrain.out_dir.join(mosaud_skills::trainer::CHECKPOINT_DIR);
    println!("{}", dir.display());
    Ok((dir, stopped))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_skills::synthetic::{SyntheticSpec, synthetic_dataset, within_kitchen_ranges};

    #[test]
    fn smoke_preset_trains_from_a_file_and_resumes_as_a_no_op() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("synthetic.hdf5");
        let ds = within_kitchen_ranges(&synthetic_dataset(&SyntheticSpec {
            episodes: 6,
            episode_len: 40,
            ..Default::default()
        }));
        mosaud_data::write_d4rl(&data, &ds, &Default::default(), &Default::default()).unwrap();
        let config = dir.path().join("run.toml");
        let out = dir.path().join("out");
        std::fs::write(&config, format!("[pretrain]\ndataset = {:?}\nout_dir = {:?}\nval_fraction = 0.2\n", data, out))
            .unwrap();
        let args = PretrainArgs {
            config: config.clone(),
            preset: Some(PresetArg::Smoke),
            dataset: None,
            out_dir: None,
            steps: None,
        };
        run(&args).unwrap();
        let meta = mosaud_skills::checkpoint::read_meta(&out.join("checkpoint")).unwrap().unwrap();
        assert_eq!(meta.step, 30);
        // A second run finds the finished checkpoint and has nothing left to do.
        run(&args).unwrap();
        let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 4, "header, step 0, steps 10, 20, 30");

        let e = run(&PretrainArgs { dataset: Some(dir.path().join("missing.hdf5")), ..args }).unwrap_err();
        assert!(format!("{e:#}").contains("missing.hdf5"), "{e:#}");
    }
}
