//! A [`GridSpec`] expanded into [`Step`]s: the `mosaud` command each one runs, the steps it
//! waits for, the files it needs written first and the files that say it is done.
//!
//! Per dataset one `data` step (the generated dataset, shared by everything); per dataset and
//! pretraining seed a `pretrain` step (the skills), a `labels` step (the skill labels of every
//! chunk, cached beside the skill checkpoint: computed once here, so that the runs sharing the
//! checkpoint never write the cache at the same time) and, when some method plans, a
//! `dynamics` step (the offline skill dynamics model); per dataset, method and seed an
//! `online` step. kitchen-partial has no pretraining of its own when kitchen-mixed is in the
//! grid ([`GridSpec::partial_uses_mixed_pretraining`]). A plan is plain data, so that a local scheduler and a cluster script
//! generator can run the same steps.

mod check;

use crate::grid::{Dataset, GridSpec};
use crate::overlay::overlay_config;
use check::check;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The stage a step belongs to; every step of a stage depends only on earlier stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// `mosaud data generate`.
    Data,
    /// `mosaud pretrain`: the skill model.
    Pretrain,
    /// `mosaud skills label`: the labels cache of the skill checkpoint.
    Labels,
    /// `mosaud dynamics pretrain`: the offline dynamics model.
    Dynamics,
    /// `mosaud train`: one online run.
    Online,
}

impl StepKind {
    /// Every kind, in stage order.
    pub const ALL: [StepKind; 5] =
        [StepKind::Data, StepKind::Pretrain, StepKind::Labels, StepKind::Dynamics, StepKind::Online];

    /// The kind's name, as in step ids.
    pub fn name(self) -> &'static str {
        match self {
            StepKind::Data => "data",
            StepKind::Pretrain => "pretrain",
            StepKind::Labels => "labels",
            StepKind::Dynamics => "dynamics",
            StepKind::Online => "online",
        }
    }
}

/// The files that say whether a step is done (read by [`crate::status`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "check", rename_all = "snake_case")]
pub enum DoneWhen {
    /// The file exists (a generated dataset).
    FileExists { path: PathBuf },
    /// The skill checkpoint `<dir>/checkpoint.json` has at least `steps` steps.
    SkillSteps { dir: PathBuf, steps: u64 },
    /// The label cache `<checkpoint dir>/labels/labels-*.safetensors` is there and no older
    /// than the skill checkpoint.
    Labels { checkpoint_dir: PathBuf },
    /// `<dir>/dynamics.json` exists and names the weights of the skill checkpoint in
    /// `skills_dir`.
    Dynamics { dir: PathBuf, skills_dir: PathBuf },
    /// The online run's `<run_dir>/checkpoint/checkpoint.json` has `env_step > max_env_steps`,
    /// or the run has no checkpoint and its finished curve was adopted (`<run_dir>/adopted.json`).
    OnlineRun { run_dir: PathBuf, max_env_steps: u64 },
}

/// A file a step needs written before it runs (a generated config).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    pub path: PathBuf,
    pub contents: String,
}

/// One command of the grid.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Step {
    /// Unique, and usable as a file name: `online-kitchen-mixed-mosaud-seed2`.
    pub id: String,
    pub kind: StepKind,
    pub dataset: Dataset,
    /// The method (online steps only).
    pub method: Option<String>,
    /// The online seed (online steps) or the pretraining seed (pretrain, labels, dynamics).
    pub seed: Option<u64>,
    /// The `mosaud` arguments, without the program name.
    pub argv: Vec<String>,
    /// Environment variables set for the command (thread counts).
    pub env: Vec<(String, String)>,
    /// Files written before the command runs.
    pub inputs: Vec<InputFile>,
    /// Ids of the steps that must be done first.
    pub deps: Vec<String>,
    /// The run config the command reads (for its fingerprint).
    pub config: Option<PathBuf>,
    /// Threads the command uses (for a cluster's resource request).
    pub threads: usize,
    pub done_when: DoneWhen,
}

/// Every step of a grid, each after the steps it depends on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub spec: GridSpec,
    pub steps: Vec<Step>,
}

/// A spec that cannot be planned.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("{0} is empty: name at least one")]
    Empty(&'static str),
    #[error("{flag} names `{value}` twice")]
    Duplicate { flag: &'static str, value: String },
    #[error("--threads must be at least 1")]
    NoThreads,
    #[error(
        "--methods {method}@{dataset}: {dataset} is not one of the grid's --datasets; add it there or drop it here"
    )]
    OutsideGrid { method: String, dataset: String },
}

impl Plan {
    /// The step with this id.
    pub fn step(&self, id: &str) -> Option<&Step> {
        self.steps.iter().find(|s| s.id == id)
    }

    /// How many steps are of `kind`.
    pub fn count(&self, kind: StepKind) -> usize {
        self.steps.iter().filter(|s| s.kind == kind).count()
    }

    /// The preparation alone (data, pretraining, labels, dynamics), without the online runs:
    /// run first, it lets every dataset's pretraining go side by side before any run starts.
    /// Dependencies stay within the kept steps, since online steps are depended on by none.
    pub fn preparation_only(mut self) -> Plan {
        self.steps.retain(|s| s.kind != StepKind::Online);
        self
    }
}

/// The folder of a dataset's pretraining with `seed`: `<out>/<dataset>/pretrain-seed<S>`.
pub fn pretrain_dir(spec: &GridSpec, dataset: Dataset, seed: u64) -> PathBuf {
    spec.out.join(dataset.name()).join(format!("pretrain-seed{seed}"))
}

/// The folder of an online run: `<out>/<dataset>/<method>-seed<S>`.
pub fn run_dir(spec: &GridSpec, dataset: Dataset, method: &str, seed: u64) -> PathBuf {
    spec.out.join(dataset.name()).join(format!("{method}-seed{seed}"))
}

/// The generated dataset file: `<out>/data/<dataset>.hdf5`.
pub fn data_file(spec: &GridSpec, dataset: Dataset) -> PathBuf {
    spec.out.join("data").join(format!("{}.hdf5", dataset.name()))
}

/// One pretraining that online runs use: its seed, the steps they wait for, the keys they
/// are given.
struct Pretraining {
    seed: u64,
    dir: PathBuf,
    labels_id: String,
    dynamics_id: Option<String>,
}

/// The keys every command reading a pretraining is given, so that each resolves the config
/// its checkpoints were written with; `data` is the command's own dataset.
fn pretraining_keys(data: &Path, p: &Pretraining, threads: &str) -> Vec<String> {
    vec![
        format!("pretrain.dataset={}", data.display()),
        format!("pretrain.out_dir={}", p.dir.display()),
        format!("pretrain.seed={}", p.seed),
        format!("pretrain.threads={threads}"),
        format!("dynamics.pretrain.seed={}", p.seed),
    ]
}

/// Expands `spec` into its steps.
pub fn expand(spec: &GridSpec) -> Result<Plan, PlanError> {
    check(spec)?;
    let p = spec.preset;
    let t = spec.threads_per_job.to_string();
    // Dynamics for a pretraining whose runs include a planning method's.
    let needs_dynamics = |owner: Dataset| {
        let mut users = spec.datasets.iter().filter(|&&x| spec.pretraining_dataset(x) == owner);
        users.any(|&x| spec.methods.iter().any(|m| m.plans() && m.runs_on(x)))
    };
    let mut steps: Vec<Step> = Vec::new();
    let mut push = |step: Step| {
        let id = step.id.clone();
        steps.push(step);
        id
    };
    // A dataset that uses another's pretraining comes after it (stable: otherwise in order),
    // so that every step follows the steps it waits for.
    let mut order = spec.datasets.clone();
    order.sort_by_key(|&d| spec.pretraining_dataset(d) != d);
    let mut pretrainings_of: Vec<(Dataset, Vec<Pretraining>)> = Vec::new();
    for &d in &order {
        let config = spec.config_dir.join(format!("{}.toml", d.name()));
        let data = data_file(spec, d);
        let mut s = new_step(spec, StepKind::Data, d, None, None, DoneWhen::FileExists { path: data.clone() });
        s.argv = args(&["data", "generate", "--dataset", d.name(), "--out"]);
        s.argv.push(path_arg(&data));
        if let Some(n) = p.data_episodes() {
            s.argv.extend(["--episodes".to_string(), n.to_string()]);
        }
        let data_id = push(s);
        let owner = spec.pretraining_dataset(d);
        if owner == d {
            let mut pretrainings = Vec::new();
            for ps in spec.pretrain_seeds() {
                let dir = pretrain_dir(spec, d, ps);
                let skills = dir.join("checkpoint");
                let overlay = spec.out.join("configs").join(format!("{}-pretrain-seed{ps}.toml", d.name()));
                let done = DoneWhen::SkillSteps { dir: skills.clone(), steps: p.pretrain_steps() };
                let mut s = new_step(spec, StepKind::Pretrain, d, None, Some(ps), done);
                s.argv = vec!["pretrain".into(), "--config".into(), path_arg(&overlay)];
                s.argv.extend(["--preset".into(), p.pretrain_name().into(), "--dataset".into(), path_arg(&data)]);
                s.argv.extend(["--out-dir".into(), path_arg(&dir)]);
                s.deps = vec![data_id.clone()];
                s.inputs = vec![InputFile {
                    contents: overlay_config(&overlay, &config, ps, spec.threads_per_job),
                    path: overlay.clone(),
                }];
                s.config = Some(overlay);
                let pre_id = push(s);

                let done = DoneWhen::Labels { checkpoint_dir: skills.clone() };
                let mut s = new_step(spec, StepKind::Labels, d, None, Some(ps), done);
                s.argv = vec!["skills".into(), "label".into(), "--checkpoint".into(), path_arg(&skills)];
                s.argv.extend(["--dataset".into(), path_arg(&data)]);
                s.deps = vec![pre_id];
                let labels_id = push(s);
                let mut pre = Pretraining { seed: ps, dir: dir.clone(), labels_id, dynamics_id: None };
                pre.dynamics_id = needs_dynamics(d).then(|| {
                    let done = DoneWhen::Dynamics { dir: dir.join("dynamics"), skills_dir: skills.clone() };
                    let mut s = new_step(spec, StepKind::Dynamics, d, None, Some(ps), done);
                    s.argv = vec!["dynamics".into(), "pretrain".into(), "--config".into(), path_arg(&config)];
                    s.argv.extend(["--preset".into(), p.name().into()]);
                    let keys = pretraining_keys(&data, &pre, &t).into_iter().chain([format!("online.threads={t}")]);
                    push_sets(&mut s.argv, keys);
                    s.deps = vec![pre.labels_id.clone()];
                    s.config = Some(config.clone());
                    push(s)
                });
                pretrainings.push(pre);
            }
            pretrainings_of.push((d, pretrainings));
        }
        let pretrainings = &pretrainings_of.iter().find(|(o, _)| *o == owner).expect("owners come first").1;
        for m in spec.methods.iter().filter(|m| m.runs_on(d)) {
            for &seed in &spec.seeds {
                let ps = spec.pretrain_seed(seed);
                let pre = pretrainings.iter().find(|x| x.seed == ps).expect("planned above");
                let run = run_dir(spec, d, &m.name, seed);
                let done = DoneWhen::OnlineRun { run_dir: run.clone(), max_env_steps: p.max_env_steps() };
                let mut s = new_step(spec, StepKind::Online, d, Some(&m.name), Some(seed), done);
                s.argv = vec!["train".into(), "--config".into(), path_arg(&config)];
                s.argv.extend(["--preset".into(), p.name().into()]);
                let own = [
                    format!("online.out_dir={}", run.display()),
                    format!("online.seed={seed}"),
                    format!("online.threads={t}"),
                    format!("online.eval_threads={t}"),
                ];
                push_sets(
                    &mut s.argv,
                    pretraining_keys(&data, pre, &t).into_iter().chain(own).chain(m.sets.iter().cloned()),
                );
                s.deps = vec![pre.labels_id.clone()];
                if owner != d {
                    // Its own data (the other pretraining's steps wait for the other's).
                    s.deps.push(data_id.clone());
                }
                if m.plans() {
                    s.deps.push(pre.dynamics_id.clone().expect("planned when a method plans"));
                }
                s.config = Some(config.clone());
                push(s);
            }
        }
    }
    Ok(Plan { spec: spec.clone(), steps })
}

/// A step with its id, thread settings and done check; the caller fills in the command.
fn new_step(
    spec: &GridSpec,
    kind: StepKind,
    dataset: Dataset,
    method: Option<&str>,
    seed: Option<u64>,
    done_when: DoneWhen,
) -> Step {
    let id = match (method, seed) {
        (Some(m), Some(s)) => format!("{}-{dataset}-{m}-seed{s}", kind.name()),
        (None, Some(s)) => format!("{}-{dataset}-seed{s}", kind.name()),
        _ => format!("{}-{dataset}", kind.name()),
    };
    let t = spec.threads_per_job.to_string();
    Step {
        id,
        kind,
        dataset,
        method: method.map(String::from),
        seed,
        argv: Vec::new(),
        env: vec![("OMP_NUM_THREADS".into(), t.clone()), ("RAYON_NUM_THREADS".into(), t)],
        inputs: Vec::new(),
        deps: Vec::new(),
        config: None,
        threads: spec.threads_per_job,
        done_when,
    }
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

fn path_arg(p: &Path) -> String {
    p.display().to_string()
}

fn push_sets(argv: &mut Vec<String>, sets: impl IntoIterator<Item = String>) {
    for s in sets {
        argv.push("--set".into());
        argv.push(s);
    }
}
