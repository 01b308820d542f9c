//! Loading a trained run for a look at it (`mosaud render agent`, `mosaud eval`): its resolved
//! `config.toml` and latest checkpoint, with the skills, dataset and dynamics it was trained
//! with. Nothing is trained, the run folder is not written and its lock is not taken, so a
//! finished run can be looked at while other runs train (the skills' label cache beside the
//! skill checkpoint is written if it is missing, as `mosaud train` would).

use anyhow::{Context, Result, bail};
use mosaud_online::{OnlineRun, RunInputs, RunMeta};
use std::path::Path;

/// The run in `run_dir` at its latest checkpoint, and that checkpoint's meta. `step`: the env
/// step the caller expects the checkpoint at (a run keeps its latest one only); `threads`:
/// torch's intra-op threads (`None`: the run's `online.threads`).
pub fn load(run_dir: &Path, step: Option<u64>, threads: Option<usize>) -> Result<(OnlineRun, RunMeta)> {
    let config = run_dir.join("config.toml");
    let mut cfg = mosaud_config::MosaudConfig::load(&config)
        .with_context(|| format!("{} (is --run a folder of `mosaud train`?)", config.display()))?
        .with_component_precisions();
    if let Some(t) = threads {
        cfg.online.threads = t;
    }
    let ckpt = run_dir.join(mosaud_online::train::CHECKPOINT_DIR);
    let meta_path = ckpt.join(mosaud_online::checkpoint::META_FILE);
    let bytes =
        std::fs::read(&meta_path).with_context(|| format!("{} (is --run a trained run?)", meta_path.display()))?;
    let meta: RunMeta = serde_json::from_slice(&bytes).with_context(|| meta_path.display().to_string())?;
    if let Some(k) = step.filter(|&k| k != meta.env_step) {
        bail!("--step {k}: {} keeps its latest checkpoint only, at env step {}", run_dir.display(), meta.env_step);
    }
    // Everything the run was made of must be there already: looking trains nothing.
    let skills_dir = cfg.pretrain.out_dir.join(mosaud_skills::trainer::CHECKPOINT_DIR);
    let pretrained = mosaud_skills::checkpoint::read_meta(&skills_dir)?.map_or(0, |m| m.step);
    if pretrained < cfg.pretrain.steps || !cfg.pretrain.dataset.exists() {
        bail!(
            "the run's skill checkpoint {} or dataset {} is missing",
            skills_dir.display(),
            cfg.pretrain.dataset.display()
        );
    }
    let planner = mosaud_config::build_planner(&cfg)?;
    let prepared = crate::train::prepare_skills(&cfg, &config.display().to_string(), None)?;
    // D's offline checkpoint must be complete too, or `planning` would pretrain it.
    let d_dir = crate::dynamics::dynamics_dir(&cfg);
    if planner.is_some() && cfg.dynamics.offline {
        mosaud_dynamics::read_meta(&d_dir, &prepared.provenance.skills_weights_sha256)
            .with_context(|| format!("the run's offline dynamics checkpoint {}", d_dir.display()))?;
    }
    let planning = crate::train::planning(&cfg, planner, &prepared)?;
    let crate::train::PreparedSkills { vae, provenance, offline, .. } = prepared;
    let model = mosaud_env::load_shared_model().context("loading the kitchen model (run `cargo xtask setup`)")?;
    let (online, env, sac, explore) = (cfg.online.clone(), cfg.env.clone(), cfg.sac.clone(), cfg.explore.clone());
    let mut run = OnlineRun::new(RunInputs { online, env, sac, explore, vae, offline, model, planning })?;
    run.resume(&ckpt, &provenance)?.context("the run has no checkpoint")?;
    Ok((run, meta))
}
