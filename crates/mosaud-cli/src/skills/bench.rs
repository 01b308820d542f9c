//! `mosaud skills bench`: flags → [`mosaud_skills::bench::BenchOptions`], the report printed.

use super::BenchArgs;
use anyhow::{Context, Result};
use mosaud_config::MosaudConfig;
use mosaud_skills::bench::{BenchError, BenchOptions, run_bench};
use mosaud_skills::{PretrainError, SkillsConfig};

pub fn run(args: &BenchArgs) -> Result<()> {
    anyhow::ensure!(args.steps > 0 && args.batch > 0, "--steps and --batch must be at least 1");
    crate::subnormal_mode::set(!args.keep_subnormals, "flush-to-zero (default; --keep-subnormals turns it off)");
    mosaud_core::torch_setup::set_torch_threads(args.threads);
    let mut skills: SkillsConfig = match &args.config {
        Some(p) => MosaudConfig::load(p)?.skills,
        None => SkillsConfig::default(),
    };
    if let Some(b) = args.label_block {
        skills.labels.block_size = b;
    }
    if let Some(p) = args.precision {
        skills.precision = Some(p);
    }
    skills.validate()?;
    let ds = match &args.dataset {
        Some(p) => Some(mosaud_data::read_dataset(p).with_context(|| format!("--dataset {}", p.display()))?.dataset),
        None => None,
    };
    let opts = BenchOptions {
        batch: args.batch,
        steps: args.steps,
        warmup: args.warmup,
        label_rows: args.label_rows,
        peak_gflops: args.peak_gflops,
        device: args.device.clone(),
        checkpoint: args.checkpoint.clone(),
    };
    let r = run_bench(ds.as_ref(), &skills, &opts).map_err(|e| match (&e, &args.checkpoint) {
        (BenchError::Pretrain(PretrainError::WarmStart { .. }), Some(c)) => {
            anyhow::Error::from(e).context(format!("--checkpoint {}", c.display()))
        }
        _ => e.into(),
    })?;

    let weights = args
        .checkpoint
        .as_ref()
        .map_or("fresh weights".to_string(), |c| format!("weights and Adam moments of {}", c.display()));
    let subnormals = if args.keep_subnormals { "subnormals kept" } else { "subnormals flushed" };
    let (best, med, mean) = (r.step_min_ms, r.step_median_ms, r.step_mean_ms);
    println!(
        "pretrain step: batch {}, {} threads, device {}, {weights}, {subnormals}",
        args.batch,
        tch::get_num_threads(),
        args.device
    );
    println!(
        "  min {best:.1} / median {med:.1} / mean {mean:.1} ms/step over {} steps ({:.2} steps/s at the median)",
        args.steps,
        1e3 / med
    );
    println!(
        "  {:.2} GFLOP/step (analytic); floor at {} GFLOP/s = {:.1} ms; \
         min is {:.2}× the floor ({:.0} GFLOP/s), median {:.2}×",
        r.flops_per_step / 1e9,
        args.peak_gflops,
        r.floor_ms,
        best / r.floor_ms,
        r.flops_per_step / 1e6 / best,
        med / r.floor_ms
    );
    println!(
        "  phases (min): forward {:.1} ms (autograd), forward+backward {:.1} ms (fused GRU) vs {:.1} ms \
         (autograd), rest of the step (sampling, zero_grad, Adam) ≈ {:.1} ms, of which Adam alone {:.1} ms",
        r.forward_ms,
        r.forward_backward_ms,
        r.forward_backward_autograd_ms,
        best - r.forward_backward_ms,
        r.adam_ms
    );
    println!(
        "  baseline, plain autograd GRU, interleaved: min {:.1} / median {:.1} ms/step; \
         fused / autograd median ratio {:.3}",
        r.autograd_min_ms,
        r.autograd_median_ms,
        med / r.autograd_median_ms
    );
    if let Some(l) = &r.labelling {
        println!(
            "labelling: {} chunks in {:.2} s → {:.0} rows/s (block {})",
            l.chunks,
            l.seconds,
            l.chunks as f64 / l.seconds,
            l.block_size
        );
    }
    Ok(())
}
