//! The run bound to its output folder: opening (fresh or resumed), `metrics.csv`,
//! checkpoints (written, resumed, or read for a warm start), and the training loop that
//! writes them.

use super::{CHECKPOINT_DIR, CSV_HEADER, EMA_PREFIX, LogRow, METRICS_FILE, PretrainError, Pretrainer};
use crate::checkpoint::{CheckpointMeta, META_FILE, open_weights, read_meta, write_checkpoint};
use crate::config::{PretrainConfig, SkillsConfig, name_keys};
use mosaud_core::atomic::rewrite_rows;
use mosaud_core::config::{ResumeRules, forbidden_changes};
use mosaud_core::state::{Checkpointable, read_state};
use mosaud_data::Dataset;
use std::io::Write;
use std::path::{Path, PathBuf};

impl Pretrainer {
    /// Opens the run in `pretrain.out_dir`: resumes from its checkpoint when there is one
    /// (it must come from the same configs, up to the keys that may change on resume, and the
    /// same data), otherwise initialises from the seed and starts `metrics.csv`.
    pub fn open(ds: &Dataset, skills: &SkillsConfig, cfg: &PretrainConfig) -> Result<Self, PretrainError> {
        let mut run = Self::build(ds, skills, cfg, true)?;
        let dir = run.checkpoint_dir();
        match read_meta(&dir)? {
            Some(meta) => run.resume(&dir, meta)?,
            None => run.start_csv()?,
        }
        Ok(run)
    }

    fn checkpoint_dir(&self) -> PathBuf {
        self.cfg.out_dir.join(CHECKPOINT_DIR)
    }

    fn csv_path(&self) -> PathBuf {
        self.cfg.out_dir.join(METRICS_FILE)
    }

    fn resume(&mut self, dir: &Path, meta: CheckpointMeta) -> Result<(), PretrainError> {
        // Each section's `ResumeRules` names the keys that may change (e.g. `steps`, to extend
        // a run); any other change refuses the resume, naming the keys.
        let refuse_changes = |section: &str, keys: Vec<String>, allowed: &[&str]| {
            if keys.is_empty() {
                return Ok(());
            }
            let allowed: Vec<String> = allowed.iter().map(|k| k.to_string()).collect();
            Err(PretrainError::Mismatch {
                path: dir.to_path_buf(),
                detail: format!(
                    "it was trained with a different `[{section}]` config: {} {} saved in {} \
                     (only {} may change on resume; to continue this run, set {} back)",
                    name_keys(section, &keys),
                    if keys.len() == 1 { "differs from the value" } else { "differ from the values" },
                    dir.join(META_FILE).display(),
                    name_keys(section, &allowed),
                    if keys.len() == 1 { "it" } else { "them" },
                ),
            })
        };
        refuse_changes("skills", meta.skills.model_changes(&self.skills), SkillsConfig::MAY_CHANGE_ON_RESUME)?;
        refuse_changes("pretrain", forbidden_changes(&meta.pretrain, &self.cfg), PretrainConfig::MAY_CHANGE_ON_RESUME)?;
        let mismatch = |detail: String| PretrainError::Mismatch { path: dir.to_path_buf(), detail };
        if meta.dataset_fingerprint != self.dataset_fp {
            return Err(mismatch(format!(
                "it was trained on other data (dataset fingerprint {} ≠ {})",
                &meta.dataset_fingerprint[..12],
                &self.dataset_fp[..12]
            )));
        }
        self.load_weights_and_moments(dir, &meta)?;
        self.step = meta.step;
        // Keep the CSV consistent with the checkpoint: rows after it are redone.
        let step_of = |l: &str| l.split(',').next().and_then(|s| s.parse::<u64>().ok());
        let kept = rewrite_rows(&self.csv_path(), CSV_HEADER, |l| step_of(l).is_some_and(|s| s <= meta.step))?;
        self.elapsed_before = kept.last().and_then(|l| l.rsplit(',').next()?.parse().ok()).unwrap_or(0.0);
        tracing::info!(step = self.step, checkpoint = %dir.display(), "resumed pretraining");
        let (saved, now) = (meta.skills.precision(), self.skills.precision());
        if saved != now {
            tracing::info!(
                "resuming in another precision (skills.precision {} → {}): the same fp32 weights and Adam state, rounded differently from here on",
                saved.name(),
                now.name()
            );
        }
        Ok(())
    }

    fn start_csv(&mut self) -> Result<(), PretrainError> {
        mosaud_core::atomic::atomic_write(&self.csv_path(), format!("{CSV_HEADER}\n").as_bytes())?;
        // The untrained model's validation terms start the curve.
        let (val_nll, val_kl) = self.validate();
        let nan = f64::NAN;
        self.append_row(&LogRow {
            step: 0,
            train_loss: nan,
            train_nll: nan,
            train_kl: nan,
            val_nll,
            val_kl,
            elapsed_s: 0.0,
        })
    }

    fn append_row(&self, r: &LogRow) -> Result<(), PretrainError> {
        let path = self.csv_path();
        let io = |source| PretrainError::File { path: path.clone(), source };
        let mut f = std::fs::OpenOptions::new().append(true).open(&path).map_err(io)?;
        writeln!(
            f,
            "{},{},{},{},{},{},{:.3}",
            r.step, r.train_loss, r.train_nll, r.train_kl, r.val_nll, r.val_kl, r.elapsed_s
        )
        .map_err(io)?;
        Ok(())
    }

    /// Copies the weights and Adam moments of the checkpoint in `dir` into this run (and, when
    /// this run keeps a weight average, the checkpoint's average or else its weights), keeping
    /// its step counter, RNG streams and config: benchmarks use it to time steps on trained
    /// values (whose subnormals cost time that fresh weights do not show). Not a resume.
    pub fn warm_start(&mut self, dir: &Path) -> Result<(), PretrainError> {
        let refuse = |detail: String| PretrainError::WarmStart { path: dir.to_path_buf(), detail };
        let meta = read_meta(dir)?.ok_or_else(|| refuse(format!("no {META_FILE} there")))?;
        let changed = meta.skills.model_changes(&self.skills);
        if !changed.is_empty() {
            return Err(refuse(format!(
                "it was trained with a different `[skills]` config ({} differ)",
                name_keys("skills", &changed)
            )));
        }
        self.load_weights_and_moments(dir, &meta)
    }

    /// The model weights and Adam moments of the checkpoint `meta` in `dir`.
    fn load_weights_and_moments(&mut self, dir: &Path, meta: &CheckpointMeta) -> Result<(), PretrainError> {
        let mut reader = open_weights(dir, meta)?;
        read_state(&mut reader, &mut [("model.", &mut self.vae), ("adam.", &mut self.opt)])?;
        if let Some(avg) = self.ema.as_mut() {
            // A checkpoint written without an average (warm start only: resume insists on the
            // same `ema_decay`) starts it at the loaded weights.
            let has_avg = meta.pretrain.ema_decay > 0.0;
            reader.scoped(if has_avg { EMA_PREFIX } else { "model." }, |r| avg.load_state(r))?;
        }
        Ok(())
    }

    /// Writes the resumable checkpoint for the current step (refused for
    /// [`Pretrainer::in_memory`] states).
    pub fn save_checkpoint(&self) -> Result<(), PretrainError> {
        if !self.persistent {
            return Err(PretrainError::InMemory { what: "write a checkpoint" });
        }
        let meta = CheckpointMeta {
            format: String::new(),
            step: self.step,
            weights_file: String::new(),
            weights_sha256: String::new(),
            skills: self.skills.clone(),
            pretrain: self.cfg.clone(),
            dataset_fingerprint: self.dataset_fp.clone(),
            inputs_fingerprint: Some(self.inputs_fp.clone()),
            dataset_name: self.dataset_name.clone(),
        };
        let mut components: Vec<(&str, &dyn Checkpointable)> = vec![("model.", &self.vae), ("adam.", &self.opt)];
        if let Some(avg) = &self.ema {
            components.push((EMA_PREFIX, avg));
        }
        write_checkpoint(&self.checkpoint_dir(), &components, meta)?;
        Ok(())
    }

    /// A non-finite loss stops the run where it is: NaN weights would otherwise train on
    /// silently and overwrite the last sound checkpoint.
    fn check_finite(&self, values: &[(&'static str, f64)]) -> Result<(), PretrainError> {
        match values.iter().find(|(_, v)| !v.is_finite()) {
            Some(&(quantity, value)) => Err(PretrainError::Diverged {
                quantity,
                value,
                step: self.step,
                dir: self.cfg.out_dir.join(CHECKPOINT_DIR),
            }),
            None => Ok(()),
        }
    }

    /// Trains until `pretrain.steps` or `stop_at` (whichever comes first; `stop_at` simulates an
    /// interruption in tests). Logs every `log_every` steps, checkpoints every
    /// `checkpoint_every` steps and at `pretrain.steps`. `on_step` sees every finished step.
    /// Refused for [`Pretrainer::in_memory`] states (use [`Pretrainer::train_step`]).
    pub fn run(
        &mut self,
        stop_at: Option<u64>,
        on_step: &mut dyn FnMut(u64, Option<&LogRow>),
    ) -> Result<Vec<LogRow>, PretrainError> {
        if !self.persistent {
            return Err(PretrainError::InMemory { what: "run with logging and checkpoints" });
        }
        let end = stop_at.map_or(self.cfg.steps, |s| s.min(self.cfg.steps));
        let mut rows = Vec::new();
        while self.step < end {
            let (loss, nll, kl) = self.train_step();
            self.check_finite(&[("train_loss", loss), ("train_nll", nll), ("train_kl", kl)])?;
            self.window[0] += loss;
            self.window[1] += nll;
            self.window[2] += kl;
            self.window_n += 1;
            let mut row = None;
            let last = self.step == self.cfg.steps;
            if self.step.is_multiple_of(self.cfg.log_every) || last {
                let n = self.window_n as f64;
                let (val_nll, val_kl) = self.validate();
                // Without held-out chunks the validation columns are NaN by design.
                if !self.val_starts.is_empty() {
                    self.check_finite(&[("val_nll", val_nll), ("val_kl", val_kl)])?;
                }
                let r = LogRow {
                    step: self.step,
                    train_loss: self.window[0] / n,
                    train_nll: self.window[1] / n,
                    train_kl: self.window[2] / n,
                    val_nll,
                    val_kl,
                    elapsed_s: self.elapsed_before + self.started.elapsed().as_secs_f64(),
                };
                self.window = [0.0; 3];
                self.window_n = 0;
                tracing::info!(
                    step = r.step,
                    train_loss = r.train_loss,
                    train_nll = r.train_nll,
                    train_kl = r.train_kl,
                    val_nll = r.val_nll,
                    val_kl = r.val_kl,
                    "pretrain"
                );
                self.append_row(&r)?;
                rows.push(r);
                row = rows.last();
            }
            if self.step.is_multiple_of(self.cfg.checkpoint_every) || last {
                self.save_checkpoint()?;
            }
            on_step(self.step, row);
        }
        Ok(rows)
    }
}
