//! The text of one stage's `sbatch` script: the resource requests, the paths, and the task
//! table that maps `SLURM_ARRAY_TASK_ID` to a step (its id, environment, done check and the
//! plan's `mosaud` arguments, each word shell-quoted). The running itself is `lib.sh`'s.

use super::resources::{ONLINE_SIGNAL_LEAD_S, request};
use super::{Paths, Stage};
use crate::plan::{DoneWhen, Plan, Step, StepKind};
use crate::shell::{join, quote_path};
use std::fmt::Write;
use std::path::Path;

/// The `lib.sh` check of a step's done rule, as words (see `lib.sh`).
pub fn done_check_words(done: &DoneWhen) -> Vec<String> {
    let p = |p: &Path| p.to_string_lossy().into_owned();
    match done {
        DoneWhen::FileExists { path } => vec!["file_exists".into(), p(path)],
        DoneWhen::SkillSteps { dir, steps } => vec!["skill_steps".into(), p(dir), steps.to_string()],
        DoneWhen::Labels { checkpoint_dir } => vec!["labels".into(), p(checkpoint_dir)],
        DoneWhen::Dynamics { dir, skills_dir } => vec!["dynamics".into(), p(dir), p(skills_dir)],
        DoneWhen::OnlineRun { run_dir, max_env_steps } => {
            vec!["online_run".into(), p(run_dir), max_env_steps.to_string()]
        }
    }
}

/// The arguments of the collect stage: `figure --runs <out> --out <out>/figure1.png`.
pub fn collect_argv(plan: &Plan) -> Vec<String> {
    let out = &plan.spec.out;
    let s = |p: &Path| p.to_string_lossy().into_owned();
    vec!["figure".into(), "--runs".into(), s(out), "--out".into(), s(&out.join("figure1.png"))]
}

/// The `#SBATCH` header, the paths and `lib.sh`; `number` of `of` stages.
fn header(plan: &Plan, paths: &Paths, stage: Stage, tasks: usize, number: usize, of: usize) -> String {
    let spec = &plan.spec;
    let r = request(spec.preset, stage);
    let threads = match stage {
        Stage::Step(kind) => plan.steps.iter().filter(|s| s.kind == kind).map(|s| s.threads).max().unwrap_or(1),
        Stage::Collect => spec.threads_per_job,
    };
    let name = stage.name();
    let mut s = String::from("#!/bin/bash\n");
    let what = match stage {
        Stage::Step(_) => format!("{tasks} steps, one array task each"),
        Stage::Collect => "the figure of every online run".into(),
    };
    let _ = writeln!(s, "# Stage {number} of {of} of the Figure 1 grid (preset {}): {name}, {what}.", spec.preset);
    s.push_str(
        "# Written by `cargo xtask reproduce-figure1 --emit slurm`; submit.sh submits it after the\n\
         # stage before it succeeded.",
    );
    s.push_str(match stage {
        Stage::Step(_) => " A task whose step is done exits 0 at once (lib.sh).\n",
        Stage::Collect => " It always runs: the runs may have changed.\n",
    });
    let _ = writeln!(s, "#SBATCH --job-name=mosaud-{name}");
    if let Stage::Step(_) = stage {
        let _ = writeln!(s, "#SBATCH --array=0-{}", tasks - 1);
    }
    let _ = writeln!(s, "#SBATCH --cpus-per-task={threads}");
    let _ = writeln!(s, "#SBATCH --mem={}", r.mem());
    let _ = writeln!(s, "#SBATCH --time={}", r.time());
    let pattern = if let Stage::Step(_) = stage { format!("{name}-%A_%a.out") } else { format!("{name}-%j.out") };
    let _ = writeln!(s, "#SBATCH --output={}", quote_path(&paths.out.join("logs").join("slurm").join(pattern)));
    if stage == Stage::Step(StepKind::Online) {
        let _ = writeln!(s, "#SBATCH --signal=B:INT@{ONLINE_SIGNAL_LEAD_S}");
    }
    let _ = writeln!(s, "\nMOSAUD={}", quote_path(&paths.mosaud));
    let _ = writeln!(s, "WORKDIR={}", quote_path(&paths.workdir));
    let _ = writeln!(s, "OUT={}", quote_path(&paths.out));
    let _ = writeln!(s, "STAGE={name}");
    let _ = writeln!(s, ". {}\n", quote_path(&paths.dir.join("lib.sh")));
    s
}

/// One entry of a task table: the step's variables for `lib.sh`, indented by `pad`.
fn entry(s: &mut String, pad: &str, id: &str, env: &[String], check: &[String], argv: &[String]) {
    let _ = writeln!(s, "{pad}step={}", crate::shell::quote(id));
    let _ = writeln!(s, "{pad}step_env=({})", join(env));
    let _ = writeln!(s, "{pad}done_check=({})", join(check));
    let _ = writeln!(s, "{pad}argv=({})", join(argv));
}

fn env_words(step_env: &[(String, String)]) -> Vec<String> {
    step_env.iter().map(|(k, v)| format!("{k}={v}")).collect()
}

/// The script of a stage of steps: array task `i` runs `steps[i]`.
pub(crate) fn step_script(plan: &Plan, paths: &Paths, kind: StepKind, steps: &[&Step], n: usize, of: usize) -> String {
    let mut s = header(plan, paths, Stage::Step(kind), steps.len(), n, of);
    s.push_str(
        "# The task table: array index -> step (id, environment, done check, `mosaud` arguments).\n\
         case \"${SLURM_ARRAY_TASK_ID:-}\" in\n",
    );
    for (i, step) in steps.iter().enumerate() {
        let _ = writeln!(s, "    {i})");
        entry(&mut s, "        ", &step.id, &env_words(&step.env), &done_check_words(&step.done_when), &step.argv);
        s.push_str("        ;;\n");
    }
    let _ = write!(
        s,
        "    *)\n        echo \"{}: no step for array index '${{SLURM_ARRAY_TASK_ID:-}}' (0-{})\" >&2\n        exit 2\n        ;;\nesac\nrun_step\n",
        kind.name(),
        steps.len() - 1
    );
    s
}

/// The collect stage's script: `mosaud figure` over the grid's output folder, always run.
pub(crate) fn collect_script(plan: &Plan, paths: &Paths, n: usize, of: usize) -> String {
    let mut s = header(plan, paths, Stage::Collect, 1, n, of);
    let t = plan.spec.threads_per_job.to_string();
    let env = [format!("OMP_NUM_THREADS={t}"), format!("RAYON_NUM_THREADS={t}")];
    let figure = plan.spec.out.join("figure1.png");
    let check = ["always_run".to_string()];
    entry(&mut s, "", "collect", &env, &check, &collect_argv(plan));
    let _ = writeln!(s, "after_check=({})", join(&["file_exists".to_string(), figure.to_string_lossy().into_owned()]));
    s.push_str("run_step\n");
    s
}
