//! `cargo xtask <task>`: project chores that must run before (or around) the main build.

mod doctor;
mod figure1;
mod paths;
mod setup;

use clap::{Parser, Subcommand};

/// Project tasks for mosaud.
#[derive(Parser)]
#[command(name = "cargo xtask", about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Install everything the build and tests need into the project folder (idempotent, safe
    /// to interrupt and re-run): a Python venv with torch 2.15.0 and mujoco 3.17.0, the
    /// kitchen MJCF assets, and the `.deps/` links that `.cargo/config.toml` points at.
    Setup(setup::SetupArgs),
    /// Check the installation and print versions, paths, thread counts and CUDA status;
    /// exits non-zero with the fix when something is missing or mismatched.
    Doctor(doctor::DoctorArgs),
    /// Reproduce the paper's Figure 1 grid (dataset × method × seed) on this machine: data,
    /// pretraining, dynamics and online runs as one resumable command with a manifest
    /// (`--dry-run` prints the plan and each step's status).
    ReproduceFigure1(figure1::Figure1Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.task {
        Task::Setup(args) => setup::run(&args),
        Task::Doctor(args) => doctor::run(&args),
        Task::ReproduceFigure1(args) => figure1::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
