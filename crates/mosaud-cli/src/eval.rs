//! `mosaud eval`: a trained run's latest weights evaluated outside its schedule, with the actor,
//! the planner (MoSAUD runs) or both on the same episode seeds, as a markdown table. Parses the
//! flags and formats; the episodes are `mosaud-online`'s.

use anyhow::{Result, bail};
use mosaud_online::eval::{EvalOutcome, eval_seeds};
use mosaud_online::{EvalPolicy, OnlineRun};
use mosaud_plot::MeanStd;
use std::path::PathBuf;

const EXAMPLES: &str = "\
Examples:
  # a MoSAUD run of the Figure 1 grid: actor against planner on the same 20 episodes
  mosaud eval --run results/figure1/kitchen-complete/mosaud-seed1 --policy both --episodes 20

  # the planner with and without its output noise, beside the actor
  mosaud eval --run results/figure1/kitchen-complete/mosaud-seed1 --policy actor,planner,planner-noise-free

  # the actor of a SUPE run, with the table also in a file
  mosaud eval --run runs/kitchen-mixed/online --episodes 50 --out eval-mixed.md";

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// The SAC actor's tanh(mean), as the training evaluations (the reference's protocol).
    Actor,
    /// The run's planner picks every skill, its output noise included as in training (a
    /// MoSAUD run: `online.planner` other than none).
    Planner,
    /// The planner's decision without its output noise (TD-MPC2's evaluation).
    PlannerNoiseFree,
    /// The actor, then the planner (`actor,planner`).
    Both,
}

/// `mosaud eval`: what it evaluates and how many episodes.
#[derive(clap::Args)]
#[command(after_help = EXAMPLES)]
pub struct EvalArgs {
    /// Run folder of `mosaud train` (holding `config.toml` and `checkpoint/`); its latest
    /// checkpoint is evaluated, and nothing in the folder is written.
    #[arg(long)]
    run: PathBuf,
    /// Who picks the skills; a comma-separated list plays each on the same episode seeds, and
    /// the table adds every later row's paired difference against the first.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "actor")]
    policy: Vec<Which>,
    /// Episodes (each with its own seed; the env, decoder and planner noise of an episode
    /// depend only on its seed and the weights).
    #[arg(long, default_value_t = 20)]
    episodes: usize,
    /// Which evaluation's episode seeds: the run's evaluation round R has the seeds its
    /// training evaluation at env step R × online.eval_interval used (their first
    /// online.eval_episodes). Default: the round of the checkpoint's env step.
    #[arg(long, value_name = "R")]
    round: Option<u64>,
    /// Torch threads (default: the run's online.threads).
    #[arg(long)]
    threads: Option<usize>,
    /// Also write the table to this markdown file (atomically).
    #[arg(long, value_name = "FILE.md")]
    out: Option<PathBuf>,
}

pub fn run(args: &EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let (mut run, meta) = crate::trained_run::load(&args.run, None, args.threads)?;
    let cfg = run.config().clone();
    let round = args.round.unwrap_or(meta.env_step / cfg.eval_interval.max(1));
    let seeds = eval_seeds(cfg.seed, round, args.episodes);
    let policies = eval_policies(&args.policy);
    // Before any episode: `both` on a SUPE run would otherwise fail after the actor's.
    if policies.iter().any(|p| p.plan_output().is_some()) && cfg.planner == "none" {
        bail!(
            "{} is a SUPE run (`online.planner = \"none\"`): it has no planner; evaluate its actor (--policy actor)",
            args.run.display()
        );
    }
    let mut rows = Vec::new();
    for policy in policies {
        rows.push((policy, evaluate(&mut run, &seeds, policy)?));
    }
    let table = table(&args.run.display().to_string(), meta.env_step, round, &rows);
    print!("{table}");
    if let Some(path) = &args.out {
        mosaud_base::atomic::atomic_write(path, table.as_bytes())?;
    }
    Ok(())
}

/// `--policy`'s list with `both` expanded, each policy once, in the order first named.
fn eval_policies(which: &[Which]) -> Vec<EvalPolicy> {
    let mut out = Vec::new();
    for w in which {
        let expanded: &[EvalPolicy] = match w {
            Which::Actor => &[EvalPolicy::Actor],
            Which::Planner => &[EvalPolicy::Planner],
            Which::PlannerNoiseFree => &[EvalPolicy::PlannerNoiseFree],
            Which::Both => &[EvalPolicy::Actor, EvalPolicy::Planner],
        };
        for p in expanded {
            if !out.contains(p) {
                out.push(*p);
            }
        }
    }
    out
}

/// One policy's episodes, with progress lines for the planner's (minutes at the cpu preset).
fn evaluate(run: &mut OnlineRun, seeds: &[u64], policy: EvalPolicy) -> Result<EvalOutcome> {
    let name = policy.name();
    let mut lines = crate::progress_lines::ProgressLines::new(seeds.len() as u64, 0, "episodes");
    let bar = indicatif::ProgressBar::new(seeds.len() as u64).with_message(format!("{name} episodes"));
    let outcome = run.evaluate_seeds(seeds, policy, &mut |k| {
        bar.set_position(k as u64);
        lines.update(k as u64, || name.to_string());
    })?;
    bar.finish_and_clear();
    Ok(outcome)
}

/// Mean and standard error of the mean (the sample standard deviation over √n; 0 for one value).
fn mean_se(xs: &[f64]) -> (f64, f64) {
    let Some(m) = MeanStd::of(xs) else { return (0.0, 0.0) };
    (m.mean, m.std.map_or(0.0, |s| s / (m.n as f64).sqrt()))
}

/// The markdown table: a row per policy (return mean ± s.e., each target task's rate), then
/// each later policy's paired difference against the first over the same seeds.
fn table(run: &str, env_step: u64, round: u64, rows: &[(EvalPolicy, EvalOutcome)]) -> String {
    let tasks: Vec<String> = rows[0].1.task_rates.iter().map(|(t, _)| t.name().to_string()).collect();
    let n = rows[0].1.episodes.len();
    let mut s = format!(
        "{run} at env step {env_step}: {n} episodes (evaluation round {round}'s seeds); return = tasks \
         completed, mean ± standard error over the episodes; per task the fraction of episodes completing it.\n\n\
         | policy | episodes | return | {} |\n|---|---:|---:|{}\n",
        tasks.join(" | "),
        "---:|".repeat(tasks.len())
    );
    let returns = |o: &EvalOutcome| o.episodes.iter().map(|e| e.episode_return).collect::<Vec<f64>>();
    for (policy, o) in rows {
        let (m, se) = mean_se(&returns(o));
        let rates: Vec<String> = o.task_rates.iter().map(|(_, r)| format!("{r:.2}")).collect();
        s.push_str(&format!(
            "| {} | {} | {m:.2} ± {se:.2} | {} |\n",
            policy.name(),
            o.episodes.len(),
            rates.join(" | ")
        ));
    }
    let (first, first_outcome) = &rows[0];
    if rows.len() > 1 {
        s.push('\n');
    }
    for (policy, o) in &rows[1..] {
        let diffs: Vec<f64> = returns(o).iter().zip(returns(first_outcome)).map(|(p, q)| p - q).collect();
        let (m, se) = mean_se(&diffs);
        s.push_str(&format!(
            "{} − {}, paired over the same {n} episode seeds: {m:+.2} ± {se:.2} tasks\n",
            policy.name(),
            first.name()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn policies_expand_both_and_keep_the_first_mention() {
        use Which::*;
        assert_eq!(eval_policies(&[Both]), [EvalPolicy::Actor, EvalPolicy::Planner]);
        assert_eq!(
            eval_policies(&[PlannerNoiseFree, Both, Planner]),
            [EvalPolicy::PlannerNoiseFree, EvalPolicy::Actor, EvalPolicy::Planner]
        );
    }

    #[test]
    fn the_standard_error_uses_n_minus_1() {
        let (m, se) = mean_se(&[1.0, 2.0, 3.0, 2.0]);
        // Sample variance 2/3, over 4 values: s.e. = sqrt(1/6).
        assert_eq!(m, 2.0);
        assert!((se - (1.0f64 / 6.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_se(&[3.0]), (3.0, 0.0));
    }
}
