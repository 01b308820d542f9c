//! `mosaud plan bench`: one plan call of the planner `online.planner` names, with the run's
//! models (fresh weights of the configured sizes: timing does not depend on their values),
//! against the model calls it is made of and the fp32 matmul floor of its FLOPs.

use crate::train::{TrainArgs, resolve};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use mosaud_config::MosaudConfig;
use mosaud_core::{Optimism, PlanningModels};
use mosaud_dynamics::ResidualDynamics;
use mosaud_explore::{RewardMaskModel, Rnd};
use mosaud_plan::bench::{PlanCallCounts, bench_plan};
use mosaud_sac::SacAgent;
use std::time::Instant;
use tch::{Device, Kind, Tensor};

#[derive(Args)]
pub struct PlanArgs {
    #[command(subcommand)]
    command: PlanCommand,
}

#[derive(Subcommand)]
enum PlanCommand {
    /// Time plan calls of the planner `online.planner` names (`cem` when it is `none`) with the config's
    /// model sizes, beside its model calls (ten-critic terminal value, dynamics step, reward
    /// query on all candidates), and report the fraction of the fp32 floor. Example:
    /// `mosaud plan bench --config configs/kitchen-complete.toml --set planner.cem.profile=tdmpc`
    Bench(BenchArgs),
}

#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    run: TrainArgs,
    /// Timed plan calls.
    #[arg(long, default_value_t = 20)]
    calls: usize,
    /// Untimed plan calls first.
    #[arg(long, default_value_t = 3)]
    warmup: usize,
    /// Torch intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Peak fp32 matmul throughput of this machine in GFLOP/s, for the floor.
    #[arg(long, default_value_t = 300.0)]
    peak_gflops: f64,
}

pub fn run(args: &PlanArgs) -> Result<()> {
    let PlanCommand::Bench(a) = &args.command;
    anyhow::ensure!(a.calls > 0, "--calls must be at least 1");
    let mut cfg = resolve(&a.run)?;
    if cfg.online.planner == "none" {
        cfg.online.planner = "cem".into();
    }
    let source = a.run.config.display().to_string();
    let planner = mosaud_config::build_planner(&cfg).with_context(|| format!("config {source}"))?;
    let mut planner = planner.expect("online.planner is not none here");
    let counts = call_counts(&cfg)?;
    crate::subnormal_mode::set(true, "flush-to-zero");
    mosaud_core::torch_setup::set_torch_threads(a.threads);
    mosaud_core::torch_setup::seed_torch(0);

    let device = Device::Cpu;
    let agent = SacAgent::new(&cfg.sac, device);
    let dynamics = ResidualDynamics::new(&cfg.dynamics, device).with_context(|| format!("config {source}"))?;
    let reward = Optimism {
        reward: RewardMaskModel::new(&cfg.explore, device),
        novelty: Rnd::new(&cfg.explore, device),
        bonus_coef: cfg.explore.bonus_coef,
    };
    let models = PlanningModels { dynamics: &dynamics, reward: &reward, policy: &agent, value: &agent };
    let s = Tensor::randn([cfg.sac.obs_dim as i64], (Kind::Float, device));
    let r = bench_plan(planner.as_mut(), &models, &s, counts, a.calls, a.warmup);

    let flops = plan_flops(&cfg, &counts);
    let floor_ms = flops / (a.peak_gflops * 1e9) * 1e3;
    let gemm = gemm_gflops(&cfg, counts.candidates);
    println!(
        "plan call ({}, {} candidates, {} threads): {:.2} GFLOP, floor {floor_ms:.1} ms at {} GFLOP/s",
        cfg.online.planner,
        counts.candidates,
        tch::get_num_threads(),
        flops / 1e9,
        a.peak_gflops
    );
    println!(
        "  plan call              min {:7.1} / median {:7.1} ms  ({:.2}× the floor at the median)",
        r.plan.min_ms,
        r.plan.median_ms,
        r.plan.median_ms / floor_ms
    );
    let n = [counts.terminal, counts.dynamics, counts.reward];
    for ((name, t), n) in r.parts.iter().zip(n) {
        println!("  {name:<42} median {:6.2} ms × {n:>2} calls = {:6.1} ms", t.median_ms, t.median_ms * n as f64);
    }
    println!(
        "  model calls {:.1} ms of the plan call's {:.1} ms ({:.0} %); the rest is the planner's own tensor work and the policy rollout",
        r.parts_per_plan_ms,
        r.plan.median_ms,
        100.0 * r.parts_per_plan_ms / r.plan.median_ms
    );
    println!(
        "  same-process GEMM at the critics' shape ({} × [{}, 256] · [256, 256]): {gemm:.0} GFLOP/s → floor at that rate {:.1} ms",
        cfg.sac.num_qs,
        counts.candidates,
        flops / (gemm * 1e9) * 1e3
    );
    Ok(())
}

/// Model calls on `[candidates, S]` per plan call of the configured planner.
fn call_counts(cfg: &MosaudConfig) -> Result<PlanCallCounts> {
    match cfg.online.planner.as_str() {
        "cem" => {
            let c = cfg.planner.cem.resolve();
            let steps = c.iterations * c.horizon;
            Ok(PlanCallCounts {
                candidates: c.candidates() as i64,
                terminal: c.iterations,
                dynamics: steps,
                reward: steps,
            })
        }
        "mppi" => {
            let c = &cfg.planner.mppi;
            let steps = c.iterations * c.horizon;
            Ok(PlanCallCounts {
                candidates: (c.samples + c.policy_trajectories) as i64,
                terminal: c.iterations,
                dynamics: steps,
                reward: steps,
            })
        }
        other => bail!("`mosaud plan bench` does not know the call counts of planner {other:?}"),
    }
}

/// Σ in·out of an MLP with these widths.
fn macs(widths: &[i64]) -> f64 {
    widths.windows(2).map(|w| (w[0] * w[1]) as f64).sum()
}

fn mlp(input: i64, hidden: &[i64], output: i64) -> f64 {
    let widths: Vec<i64> = [input].into_iter().chain(hidden.iter().copied()).chain([output]).collect();
    macs(&widths)
}

/// Analytic FLOPs of the model calls of one plan call (2 per multiply-add; elementwise work
/// and the policy rollout on a few rows left out).
fn plan_flops(cfg: &MosaudConfig, c: &PlanCallCounts) -> f64 {
    let (s, z) = (cfg.sac.obs_dim as i64, cfg.sac.skill_dim as i64);
    let critics = cfg.sac.num_qs as f64 * mlp(s + z, &cfg.sac.critic_hidden, 1);
    let actor = mlp(s, &cfg.sac.actor_hidden, 2 * z);
    let dynamics = mlp(s + z, &cfg.dynamics.hidden, s);
    let reward = mlp(s + z, &cfg.explore.reward_hidden, 1);
    let per_row = c.terminal as f64 * (critics + actor) + c.dynamics as f64 * dynamics + c.reward as f64 * reward;
    2.0 * c.candidates as f64 * per_row
}

/// GFLOP/s of a batched matmul at the critics' hidden-layer shape, in this process.
fn gemm_gflops(cfg: &MosaudConfig, rows: i64) -> f64 {
    let e = cfg.sac.num_qs as i64;
    let a = Tensor::randn([e, rows, 256], (Kind::Float, Device::Cpu));
    let b = Tensor::randn([e, 256, 256], (Kind::Float, Device::Cpu));
    let _ = a.bmm(&b);
    let reps = 50;
    let t = Instant::now();
    for _ in 0..reps {
        let _ = a.bmm(&b).sum(Kind::Float).double_value(&[]);
    }
    let secs = t.elapsed().as_secs_f64();
    2.0 * (e * rows * 256 * 256) as f64 * reps as f64 / secs / 1e9
}
