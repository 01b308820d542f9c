//! A [`Plan`] as Slurm batch scripts: one job array per stage (data → pretrain → labels →
//! dynamics → online), then a collect job (`mosaud figure`), and `submit.sh`, which submits
//! them in order with `--dependency=afterok:<previous stage>`.
//!
//! Every array task looks up its step in the script's task table, exits 0 when the step's
//! files say it is done (the rules of [`crate::status`], in shell: `lib.sh`), and otherwise
//! runs the plan's `mosaud` command, which resumes from its own checkpoint. Each task writes
//! `<out>/states/<step>.json` ([`crate::states`]) instead of the manifest, which the
//! emitter writes and `--dry-run` brings up to date. Compute nodes need bash, awk and the
//! `mosaud` binary; nothing else of the project.
//!
//! The steps' generated inputs (pretraining configs) are written here, at emit time: they are
//! fixed by the plan, the emitter is their only writer, and a person can read them before
//! submitting; the manifest's fingerprints cover them.

pub mod resources;
mod stage;
mod submit;

pub use stage::{collect_argv, done_check_words};

/// The shell library every stage script sources (`<DIR>/lib.sh`): the done checks, the state
/// files and the run of one step.
pub const LIB_SH: &str = include_str!("lib.sh");
pub use submit::JOBS_FILE;

use crate::manifest::{MANIFEST_FILE, Manifest, ManifestError};
use crate::plan::{Plan, Step, StepKind};
use crate::states::merge_states;
use crate::status::StatusError;
use std::path::{Path, PathBuf};

/// A stage: the steps of one kind, or the collect job after them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Step(StepKind),
    /// `mosaud figure --runs <out> --out <out>/figure1.png`.
    Collect,
}

impl Stage {
    /// `data`, …, `online`, `collect`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Step(k) => k.name(),
            Stage::Collect => "collect",
        }
    }
}

/// Where the scripts go and what they run.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// The folder of the scripts (created).
    pub dir: PathBuf,
    /// The `mosaud` binary, as the compute nodes see it (the scripts name it absolutely).
    pub mosaud: PathBuf,
    /// Where the commands run; relative paths of the plan are taken from here.
    pub workdir: PathBuf,
}

/// The absolute paths the scripts name.
pub(crate) struct Paths {
    pub dir: PathBuf,
    pub mosaud: PathBuf,
    pub workdir: PathBuf,
    /// The grid's output folder.
    pub out: PathBuf,
}

/// One written stage script.
#[derive(Debug, Clone, PartialEq)]
pub struct EmittedStage {
    pub stage: Stage,
    pub script: PathBuf,
    /// The step of each array index (`collect` for the collect job).
    pub steps: Vec<String>,
}

/// What [`emit`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Emitted {
    pub dir: PathBuf,
    /// In submission order; stages without steps (dynamics when no method plans) are left out.
    pub stages: Vec<EmittedStage>,
    pub submit: PathBuf,
    pub manifest: PathBuf,
}

/// Why the scripts could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error("{}: not a writable folder ({error}); choose another DIR for --emit slurm", path.display())]
    NotWritable { path: PathBuf, error: std::io::Error },
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{}: no such file (the `mosaud` binary the scripts run); build it with `cargo build --release --bin mosaud` or give --mosaud", .0.display())]
    NoBinary(PathBuf),
    #[error(transparent)]
    Status(#[from] StatusError),
    #[error(transparent)]
    Manifest(#[from] ManifestError),
}

/// Writes the stage scripts, `lib.sh` and `submit.sh` into `opts.dir`, the steps' inputs and
/// `<out>/manifest.json`; submits nothing.
pub fn emit(plan: &Plan, opts: &SlurmOptions) -> Result<Emitted, SlurmError> {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let workdir = abs(&opts.workdir);
    let paths = Paths { dir: abs(&opts.dir), mosaud: abs(&opts.mosaud), out: workdir.join(&plan.spec.out), workdir };
    if !paths.mosaud.is_file() {
        return Err(SlurmError::NoBinary(paths.mosaud));
    }
    writable(&paths.dir)?;
    for d in [paths.out.join("logs").join("slurm"), paths.out.join(crate::states::STATES_DIR)] {
        std::fs::create_dir_all(&d).map_err(|error| SlurmError::NotWritable { path: d.clone(), error })?;
    }
    for step in &plan.steps {
        for f in &step.inputs {
            let path = paths.workdir.join(&f.path);
            if std::fs::read_to_string(&path).ok().as_deref() != Some(f.contents.as_str()) {
                mosaud_base::atomic::atomic_write(&path, f.contents.as_bytes())
                    .map_err(|e| SlurmError::Io { path: path.clone(), error: std::io::Error::other(e.to_string()) })?;
            }
        }
    }
    let manifest = write_manifest(plan, &paths)?;

    let mut groups: Vec<(Stage, Vec<&Step>)> = StepKind::ALL
        .iter()
        .map(|&k| (Stage::Step(k), plan.steps.iter().filter(|s| s.kind == k).collect::<Vec<_>>()))
        .filter(|(_, steps)| !steps.is_empty())
        .collect();
    groups.push((Stage::Collect, Vec::new()));
    let of = groups.len();
    let mut stages = Vec::new();
    for (i, (stage, steps)) in groups.iter().enumerate() {
        let script = paths.dir.join(format!("{}-{}.sbatch", i + 1, stage.name()));
        let (text, ids) = match stage {
            Stage::Step(kind) => (
                stage::step_script(plan, &paths, *kind, steps, i + 1, of),
                steps.iter().map(|s| s.id.clone()).collect(),
            ),
            Stage::Collect => (stage::collect_script(plan, &paths, i + 1, of), vec!["collect".to_string()]),
        };
        write_file(&script, &text, true)?;
        stages.push(EmittedStage { stage: *stage, script, steps: ids });
    }
    write_file(&paths.dir.join("lib.sh"), LIB_SH, false)?;
    let emitted = Emitted { dir: paths.dir.clone(), stages, submit: paths.dir.join("submit.sh"), manifest };
    write_file(&emitted.submit, &submit::submit_script(&emitted, &paths, plan.steps.len()), true)?;
    Ok(emitted)
}

/// `<out>/manifest.json` for the plan: each step's progress from its files, its times from
/// the last manifest, and the states its Slurm tasks wrote.
fn write_manifest(plan: &Plan, paths: &Paths) -> Result<PathBuf, SlurmError> {
    let path = paths.out.join(MANIFEST_FILE);
    let old = Manifest::read(&path)?;
    if let Some(old) = &old {
        old.check_preset(&path, plan.spec.preset)?;
    }
    let mut m = Manifest::resumed(plan, old.as_ref(), &paths.workdir)?;
    merge_states(&mut m, &paths.out)?;
    m.write(&path)?;
    Ok(path)
}

/// Creates `dir` and checks that a file can be written there.
fn writable(dir: &Path) -> Result<(), SlurmError> {
    let err = |error| SlurmError::NotWritable { path: dir.to_path_buf(), error };
    std::fs::create_dir_all(dir).map_err(err)?;
    let probe = dir.join(format!(".write-test.{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(err)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn write_file(path: &Path, text: &str, executable: bool) -> Result<(), SlurmError> {
    use std::os::unix::fs::PermissionsExt;
    let err = |error| SlurmError::Io { path: path.to_path_buf(), error };
    std::fs::write(path, text).map_err(err)?;
    let mode = if executable { 0o755 } else { 0o644 };
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).map_err(err)
}
