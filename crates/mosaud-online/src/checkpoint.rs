//! The online run's checkpoint, taken between episodes: `checkpoint/state-<skill step>.safetensors`
//! (the SAC agent, r̂/m̂, RND, the replay buffer) and `checkpoint/checkpoint.json` (counters,
//! every config, and the fingerprints of the skill model and the data it ran on). Both are
//! written atomically and the JSON last, so an interruption at any moment leaves the previous
//! checkpoint whole.

use crate::config::OnlineConfig;
use crate::run::{Counters, OnlineRun};
use mosaud_base::config::{ResumeRules, changed_fields, forbidden_changes};
use mosaud_core::CheckpointError;
use mosaud_core::atomic::atomic_write;
use mosaud_core::checkpoint::sha256_file;
use mosaud_core::state::{Checkpointable, StateReader, read_state, write_state};
use mosaud_env::KitchenConfig;
use mosaud_explore::ExploreConfig;
use mosaud_sac::SacConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Version tag of the layout.
pub const FORMAT: &str = "mosaud-online/1";
pub const META_FILE: &str = "checkpoint.json";

/// What the run was built from, beyond its configs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// SHA-256 of the skill checkpoint's weights file (its fingerprint).
    pub skills_weights_sha256: String,
    /// Fingerprint of the offline dataset.
    pub dataset_fingerprint: String,
}

/// `checkpoint.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunMeta {
    pub format: String,
    pub env_step: u64,
    pub skill_step: u64,
    pub episode: u64,
    pub state_file: String,
    pub state_sha256: String,
    /// Written inside an episode (only when a run ends there).
    pub mid_episode: bool,
    pub online: OnlineConfig,
    pub env: KitchenConfig,
    pub sac: SacConfig,
    pub explore: ExploreConfig,
    pub provenance: Provenance,
    /// The resolved `[planner]` and `[dynamics]` settings of a MoSAUD run (absent for SUPE).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planning: Option<serde_json::Value>,
}

/// A checkpoint that cannot be used; names the file and the fix.
#[derive(Debug, thiserror::Error)]
pub enum RunCheckpointError {
    #[error(transparent)]
    Io(#[from] CheckpointError),
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error(
        "cannot resume the run in {dir}: {detail}. Fix: restore the settings it was started with, use another `online.out_dir`, or delete that folder to start over"
    )]
    Mismatch { dir: PathBuf, detail: String },
}

/// Every config key a resume may change (dotted): each component's [`ResumeRules`] list,
/// prefixed, then the planning settings' own.
fn may_change_on_resume(planning: &[String]) -> Vec<String> {
    let prefixed = |section: &str, keys: &[&str]| keys.iter().map(|k| format!("{section}.{k}")).collect::<Vec<_>>();
    let mut keys = prefixed("online", OnlineConfig::MAY_CHANGE_ON_RESUME);
    keys.extend(prefixed("sac", SacConfig::MAY_CHANGE_ON_RESUME));
    keys.extend(prefixed("explore", ExploreConfig::MAY_CHANGE_ON_RESUME));
    keys.extend(planning.iter().cloned());
    keys
}

/// `(prefix, component)` of the state file, in a fixed order.
/// The state's parts under their prefixes; the planner's and the dynamics model's only in a
/// MoSAUD run.
fn components(run: &OnlineRun) -> Vec<(&'static str, &dyn Checkpointable)> {
    let mut parts: Vec<(&'static str, &dyn Checkpointable)> = vec![
        ("sac.", &run.agent),
        ("reward.", &run.explore.reward),
        ("rnd.", &run.explore.novelty),
        ("replay.", &run.replay),
    ];
    if let Some(p) = &run.planning {
        parts.push(("planner.", p.planner.as_ref()));
        parts.push(("dynamics.", p.dynamics.as_ref()));
    }
    parts
}

impl OnlineRun {
    /// Writes the checkpoint into `dir`. Taken between episodes it continues exactly; the one
    /// written when a run ends may fall inside an episode (`mid_episode`), whose rest a run
    /// extended later (a larger `max_env_steps`) does not replay: it starts a new episode.
    pub fn save_checkpoint(&self, dir: &Path, provenance: &Provenance) -> Result<(), RunCheckpointError> {
        let c = self.counters;
        let file = format!("state-{:09}.safetensors", c.skill_step);
        let path = dir.join(&file);
        write_state(&path, &components(self), Vec::new())?;
        let meta = RunMeta {
            format: FORMAT.into(),
            env_step: c.env_step,
            skill_step: c.skill_step,
            episode: c.episode,
            state_file: file.clone(),
            state_sha256: sha256_file(&path)?,
            mid_episode: !self.at_episode_boundary(),
            online: self.cfg.clone(),
            env: self.train_env_config(),
            sac: self.agent.config().clone(),
            explore: self.explore.reward.config().clone(),
            provenance: provenance.clone(),
            planning: self.planning.as_ref().map(|p| p.settings.clone()),
        };
        atomic_write(&dir.join(META_FILE), &serde_json::to_vec_pretty(&meta).expect("serialisable"))?;
        // Only now is the older state file unreferenced.
        mosaud_core::atomic::remove_superseded(dir, "state-", ".safetensors", &file);
        Ok(())
    }

    /// Logs each component whose `precision` differs from the saved run's (the planning
    /// settings' precision keys included). Only the rounding changes: weights and Adam state
    /// are fp32 in either precision.
    fn note_precision_changes(&self, meta: &RunMeta) {
        let mut pairs = vec![
            (
                "sac.precision".to_string(),
                meta.sac.precision().name().to_string(),
                self.agent.config().precision().name().to_string(),
            ),
            (
                "explore.precision".to_string(),
                meta.explore.precision().name().to_string(),
                self.explore.reward.config().precision().name().to_string(),
            ),
        ];
        if let Some(p) = &self.planning {
            // Missing: a checkpoint from before the key existed, which ran in fp32.
            let at = |v: Option<&serde_json::Value>, key: &str| {
                v.and_then(|v| key.split('.').try_fold(v, |v, k| v.get(k)))
                    .and_then(|v| v.as_str())
                    .unwrap_or("fp32")
                    .to_string()
            };
            for key in p.settings_may_change.iter().filter(|k| k.ends_with("precision")) {
                pairs.push((key.clone(), at(meta.planning.as_ref(), key), at(Some(&p.settings), key)));
            }
        }
        let changes: Vec<String> = pairs
            .iter()
            .filter(|(_, saved, now)| saved != now)
            .map(|(key, saved, now)| format!("{key} {saved} → {now}"))
            .collect();
        if !changes.is_empty() {
            tracing::info!(target: "mosaud_online",
                "resuming in another precision ({}): the same fp32 weights and optimiser state, rounded differently from here on",
                changes.join(", "));
        }
    }

    /// Continues from the checkpoint in `dir`, if there is one (`Ok(None)`: none, nothing
    /// changed). Refuses a checkpoint of other configs (up to the keys that may change on
    /// resume), another skill model or other data, naming what differs.
    pub fn resume(&mut self, dir: &Path, provenance: &Provenance) -> Result<Option<RunMeta>, RunCheckpointError> {
        let meta_path = dir.join(META_FILE);
        if !meta_path.exists() {
            return Ok(None);
        }
        let bytes = std::fs::read(&meta_path)
            .map_err(|source| CheckpointError::Read { path: meta_path.clone(), reason: source })?;
        let meta: RunMeta = serde_json::from_slice(&bytes).map_err(|e| RunCheckpointError::Invalid {
            path: meta_path.clone(),
            detail: format!("not an online checkpoint ({e}); delete the run folder to start over"),
        })?;
        if meta.format != FORMAT {
            return Err(RunCheckpointError::Invalid {
                path: meta_path,
                detail: format!("format `{}`, this build reads `{FORMAT}`", meta.format),
            });
        }
        let mismatch = |detail: String| RunCheckpointError::Mismatch { dir: dir.to_path_buf(), detail };
        let mut changed: Vec<String> =
            forbidden_changes(&meta.online, &self.cfg).into_iter().map(|k| format!("online.{k}")).collect();
        changed.extend(changed_fields(&meta.env, &self.train_env_config()).into_iter().map(|k| format!("env.{k}")));
        changed.extend(forbidden_changes(&meta.sac, self.agent.config()).into_iter().map(|k| format!("sac.{k}")));
        self.note_precision_changes(&meta);
        changed.extend(
            forbidden_changes(&meta.explore, self.explore.reward.config()).into_iter().map(|k| format!("explore.{k}")),
        );
        // Wrapped in a struct: TOML has no top-level `None`. The settings' own keys are
        // `planner.*` and `dynamics.*`.
        #[derive(Serialize)]
        struct Settings<'a> {
            planning: &'a Option<serde_json::Value>,
        }
        let now = self.planning.as_ref().map(|p| p.settings.clone());
        let planning_may_change = self.planning.as_ref().map_or(&[][..], |p| &p.settings_may_change[..]);
        changed.extend(
            changed_fields(&Settings { planning: &meta.planning }, &Settings { planning: &now })
                .into_iter()
                .map(|k| k.trim_start_matches("planning.").to_string())
                .filter(|k| !planning_may_change.contains(k)),
        );
        if !changed.is_empty() {
            let may_change = may_change_on_resume(planning_may_change);
            return Err(mismatch(format!(
                "{} differ from the values saved in {} (only {} may change on resume)",
                changed.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", "),
                meta_path.display(),
                may_change.join(", ")
            )));
        }
        if meta.provenance.skills_weights_sha256 != provenance.skills_weights_sha256 {
            return Err(mismatch("it was trained with another skill checkpoint (weights fingerprint differs)".into()));
        }
        if meta.provenance.dataset_fingerprint != provenance.dataset_fingerprint {
            return Err(mismatch("it was trained on other offline data (dataset fingerprint differs)".into()));
        }
        let state_path = dir.join(&meta.state_file);
        if sha256_file(&state_path)? != meta.state_sha256 {
            return Err(RunCheckpointError::Invalid {
                path: state_path,
                detail: "content does not match the SHA-256 in checkpoint.json (corrupted or replaced); delete the run folder to start over".into(),
            });
        }
        let mut reader = StateReader::open(&state_path)?;
        let mut parts: Vec<(&str, &mut dyn Checkpointable)> = vec![
            ("sac.", &mut self.agent),
            ("reward.", &mut self.explore.reward),
            ("rnd.", &mut self.explore.novelty),
            ("replay.", &mut self.replay),
        ];
        if let Some(p) = &mut self.planning {
            parts.push(("planner.", p.planner.as_mut()));
            parts.push(("dynamics.", p.dynamics.as_mut()));
        }
        read_state(&mut reader, &mut parts)?;
        self.set_counters(Counters { env_step: meta.env_step, skill_step: meta.skill_step, episode: meta.episode });
        Ok(Some(meta))
    }
}
