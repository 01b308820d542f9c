//! `mosaud skills replay`: flags → [`mosaud_skill_replay::ReplayOptions`], the report printed.

use super::ReplayArgs;
use anyhow::{Context, Result};
use mosaud_skill_replay::report::trace_csv;
use mosaud_skill_replay::{ActionSource, ReplayOptions, SkillSpace, replay_skills};
use mosaud_skills::load_skill_model;
use tch::Device;

pub fn run(args: &ReplayArgs) -> Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    let (vae, _) = load_skill_model(&args.checkpoint, Device::Cpu)?;
    let dataset = || format!("--dataset {}", args.dataset.display());
    let file = mosaud_data::read_dataset(&args.dataset).with_context(dataset)?;
    let opts = ReplayOptions {
        episodes: args.episodes,
        actions: match (args.demo_actions, args.sample) {
            (true, _) => ActionSource::Demo,
            (false, true) => ActionSource::DecoderSample,
            (false, false) => ActionSource::DecoderMean,
        },
        skill_space: if args.tanh_space { SkillSpace::Tanh } else { SkillSpace::Raw },
        fresh_noise: args.fresh_noise,
        seed: args.seed,
        trace: args.trace.is_some(),
    };
    let report = replay_skills(&vae, &file.dataset, &file.meta.episode_noise_seeds, &opts).with_context(dataset)?;

    let skills = opts.describe_skills().map_or(String::new(), |s| format!(", {s}"));
    println!(
        "skill replay: {} episodes of {}, {}{skills}",
        report.episodes,
        args.dataset.display(),
        opts.describe_actions()
    );
    println!("start: {}", report.start.describe());
    if let Some(b) = report.bit_comparison {
        println!("observations equal to the demo's, bit for bit: {}/{} steps", b.equal, b.compared);
    }
    println!("{:<15} {:>6} {:>11} {:>9}", "task", "demos", "reproduced", "fraction");
    for t in report.tasks.iter().filter(|t| t.demos > 0) {
        println!(
            "{:<15} {:>6} {:>11} {:>9.2}",
            t.task.name(),
            t.demos,
            t.reproduced,
            t.reproduced as f64 / t.demos as f64
        );
    }
    let (d, r) = report.totals();
    println!("{:<15} {:>6} {:>11} {:>9.2}", "all", d, r, if d > 0 { r as f64 / d as f64 } else { f64::NAN });
    if let (Some(path), Some(rows)) = (&args.trace, &report.trace) {
        mosaud_core::atomic::atomic_write(path, trace_csv(rows).as_bytes())
            .with_context(|| format!("--trace {}", path.display()))?;
        println!("trace: {}", path.display());
    }
    Ok(())
}
