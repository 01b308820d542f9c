//! `mosaud`: the command line of the MoSAUD toolkit.

mod curves;
mod data;
mod doctor;
mod dynamics;
mod dynamics_report;
mod eval;
mod figure;
mod plan;
mod pretrain;
mod progress_lines;
mod render;
mod sac;
mod skills;
mod stop_signals;
mod subnormal_mode;
mod train;
mod trained_run;

use clap::{Parser, Subcommand};
use tracing_subscriber::EnvFilter;

/// MoSAUD in Rust: model-based RL with skills learned from unlabeled data, on FrankaKitchen.
///
/// Logs go to stderr; set RUST_LOG (e.g. `RUST_LOG=debug` or `RUST_LOG=mosaud_env=trace`)
/// to change their level.
#[derive(Parser)]
#[command(name = "mosaud", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Learning curves of runs (eval return against env steps) as a PNG, one colour per label
    /// with the mean over its runs, and the results table (final return, mean of the last 3
    /// evals, area under the curve, env steps to 1 / 2 / 3 tasks; mean ± std) in markdown.
    Curves(curves::CurvesArgs),
    /// Kitchen datasets: generate the scripted substitutes for kitchen-complete/-partial/-mixed,
    /// and report on any kitchen dataset file.
    Data(data::DataArgs),
    /// The skill dynamics model D(s, skill) → s_{t+H}: pretrain it offline on the labelled
    /// chunks of the run's dataset, and report its k-step open-loop error on held-out episodes.
    Dynamics(dynamics::DynamicsArgs),
    /// Report the linked libtorch and MuJoCo, threads, CUDA and the kitchen model (used by
    /// `cargo xtask doctor`).
    Doctor(doctor::DoctorArgs),
    /// Evaluate a trained run's latest checkpoint outside its schedule: the actor, the planner
    /// (MoSAUD runs) or both on the same episode seeds, as a markdown table with the paired
    /// difference; writes nothing into the run.
    Eval(eval::EvalArgs),
    /// The paper's Figure 1 from a results grid (`cargo xtask reproduce-figure1 --out DIR`): one
    /// panel per dataset, per method the mean eval return over seeds with a shaded 95% bootstrap
    /// interval and the planner's switch-on step, as PNG and SVG, and its markdown table.
    Figure(figure::FigureArgs),
    /// Planner tools: benchmark a plan call against the model calls it is made of.
    Plan(plan::PlanArgs),
    /// Pretrain the skill model (SUPE/OPAL trajectory VAE) on an offline dataset, with
    /// progress, a metrics CSV and resumable checkpoints; SIGINT/SIGTERM stop it at the next
    /// checkpoint step (exit 130/143).
    Pretrain(pretrain::PretrainArgs),
    /// Headless videos (GIF, or MP4 with ffmpeg): a dataset episode, a skill replay beside its
    /// demo, or evaluation episodes of a trained run, with step, skill and task completions.
    Render(render::RenderArgs),
    /// Skill-model tools: label offline data, benchmark pretraining and labelling.
    Skills(skills::SkillsArgs),
    /// High-level SAC tools: benchmark the ten-critic update.
    Sac(sac::SacArgs),
    /// Train online (SUPE): the high-level SAC over pretrained skills with optimistic
    /// relabelling; generates the dataset and pretrains the skills first when they are
    /// missing; resumes a run found in `online.out_dir`; SIGINT/SIGTERM stop it at the next
    /// episode end with a checkpoint (exit 130/143).
    Train(train::TrainArgs),
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")))
        .with_writer(std::io::stderr)
        .init();
    // Before any torch work: freed activations stay in the heap rather than being unmapped
    // and faulted in again at the next op (`mosaud_nn::heap`). MOSAUD_MALLOC_DEFAULTS=1 keeps
    // glibc's defaults, for A/B timing.
    if std::env::var_os("MOSAUD_MALLOC_DEFAULTS").is_none_or(|v| v != "1") {
        mosaud_nn::heap::retain_freed_memory();
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Curves(args) => curves::run(&args),
        Command::Data(args) => data::run(&args),
        Command::Doctor(args) => doctor::run(&args),
        Command::Dynamics(args) => dynamics::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Figure(args) => figure::run(&args),
        Command::Plan(args) => plan::run(&args),
        Command::Pretrain(args) => pretrain::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Skills(args) => skills::run(&args),
        Command::Sac(args) => sac::run(&args),
        Command::Train(args) => train::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
