//! `--dry-run`: the plan printed stage by stage with each step's status and command.

use anyhow::Result;
use mosaud_grid::local::check_thread_budget;
use mosaud_grid::manifest::{MANIFEST_FILE, Manifest, State};
use mosaud_grid::shell::quote;
use mosaud_grid::states::{STATES_DIR, has_states, read_state, refresh_manifest, state_path};
use mosaud_grid::{Plan, StepKind, status};
use std::path::Path;

/// The plan, stage by stage: each step's status from its files, its state in the last
/// manifest, its dependencies and its command.
pub(super) fn print_plan(plan: &Plan, root: &Path, jobs: usize, cores: usize) -> Result<()> {
    let spec = &plan.spec;
    let out = root.join(&spec.out);
    let manifest_path = out.join(MANIFEST_FILE);
    let last = if has_states(&out) {
        let refreshed = refresh_manifest(&out, root)?;
        if let Some((_, n)) = &refreshed {
            println!(
                "merged the Slurm state files of {} into {} ({n} record(s) changed)",
                out.join(STATES_DIR).display(),
                manifest_path.display()
            );
        }
        refreshed.map(|(m, _)| m)
    } else {
        Manifest::read(&manifest_path)?
    };
    if let Some(m) = &last
        && let Err(e) = m.check_preset(&manifest_path, spec.preset)
    {
        println!("warning: {e}");
    }
    let names = |v: Vec<String>| v.join(", ");
    println!(
        "grid: preset {}, datasets {}, methods {}, seeds {}, pretraining {}{}",
        spec.preset,
        names(spec.datasets.iter().map(|d| d.name().to_string()).collect()),
        names(spec.methods.iter().map(mosaud_grid::Method::label).collect()),
        names(spec.seeds.iter().map(u64::to_string).collect()),
        if spec.share_pretraining { "shared by the seeds" } else { "one per seed" },
        if spec.pretraining_dataset(mosaud_grid::Dataset::Partial) == mosaud_grid::Dataset::Mixed {
            "; kitchen-partial uses kitchen-mixed's (the same episodes)"
        } else {
            ""
        }
    );
    println!(
        "run in {} with OMP_NUM_THREADS={t} RAYON_NUM_THREADS={t}; {jobs} job(s) at a time on {cores} cores",
        root.display(),
        t = spec.threads_per_job
    );
    if let Err(e) = check_thread_budget(jobs, spec.threads_per_job, cores) {
        println!("warning: {e}");
    }
    let mut tally = [0usize; 3];
    for kind in StepKind::ALL {
        let steps: Vec<_> = plan.steps.iter().filter(|s| s.kind == kind).collect();
        if steps.is_empty() {
            continue;
        }
        println!("\n## {} ({} steps)", kind.name(), steps.len());
        for s in steps {
            let st = match status(&s.done_when, root) {
                Ok(st) => {
                    tally[match st {
                        mosaud_grid::Status::Done => 0,
                        mosaud_grid::Status::Partial { .. } => 1,
                        mosaud_grid::Status::NotStarted => 2,
                    }] += 1;
                    st.to_string()
                }
                Err(e) => format!("unreadable: {e}"),
            };
            let was = match last.as_ref().and_then(|m| m.record(&s.id)).map(|r| &r.state) {
                Some(State::Failed { exit_code, detail }) => {
                    format!(", failed last time ({detail}, exit {exit_code:?})")
                }
                Some(State::Blocked { by }) => format!(", blocked last time by {by}"),
                Some(State::Interrupted { .. }) => ", interrupted last time".into(),
                Some(State::Running) => ", running according to the manifest".into(),
                _ => String::new(),
            };
            let deps = if s.deps.is_empty() { String::new() } else { format!(", after {}", s.deps.join(" ")) };
            println!("[{st}{was}] {}{deps}", s.id);
            println!("    mosaud {}", s.argv.iter().map(|a| quote(a)).collect::<Vec<_>>().join(" "));
        }
    }
    println!("\n{} steps: {} done, {} partial, {} not started", plan.steps.len(), tally[0], tally[1], tally[2]);
    if let Some(c) = read_state(&state_path(&out, "collect"))? {
        let state = match &c.state {
            State::Failed { detail, .. } => format!("failed ({detail})"),
            State::Interrupted { exit_code } => format!("interrupted (exit {exit_code})"),
            s => serde_json::to_value(s).ok().and_then(|v| v["state"].as_str().map(String::from)).unwrap_or_default(),
        };
        println!("collect (Slurm, mosaud figure): {state}");
    }
    Ok(())
}
