//! `mosaud sac bench`: the critic step of the batched ensemble in each precision (fp32, bf16:
//! issue 20) and, as the baseline, the same step written the plain way (ten separate tch
//! critics, `bench_eager.rs`), interleaved step by step in one process so machine
//! noise hits them alike; then whole update rounds, the precisions alternating round by round.

use crate::agent::SacAgent;
use crate::bench_eager::EagerCritics;
use crate::config::SacConfig;
use crate::update::{critic_step, update_round};
use mosaud_core::SkillBatch;
use mosaud_nn::Precision;
use std::time::Instant;
use tch::Device;

/// What to time.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub batch: usize,
    /// Timed critic steps of each kind.
    pub steps: usize,
    /// Timed rounds of each precision.
    pub rounds: usize,
    pub warmup: usize,
    /// Critic steps per round (the reference's UTD ratio, 20).
    pub utd: usize,
    /// The precisions to time, in the order they take turns.
    pub precisions: Vec<Precision>,
    /// Time the ten-separate-critics baseline too.
    pub baseline: bool,
    pub device: Device,
}

/// Milliseconds per call: minimum and median.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    pub min_ms: f64,
    pub median_ms: f64,
}

impl Timing {
    pub(crate) fn of(mut ms: Vec<f64>) -> Self {
        ms.sort_by(f64::total_cmp);
        Self { min_ms: ms[0], median_ms: ms[ms.len() / 2] }
    }
}

/// One precision's measurements.
#[derive(Debug, Clone)]
pub struct PrecisionTiming {
    /// As asked for.
    pub requested: Precision,
    /// As run (bf16 becomes fp32 on a CPU without AMX).
    pub effective: Precision,
    pub critic_step: Timing,
    pub round: Timing,
}

/// The measurements.
#[derive(Debug, Clone)]
pub struct BenchReport {
    pub precisions: Vec<PrecisionTiming>,
    pub eager_critic_step: Option<Timing>,
    /// Analytic FLOPs of one critic step (forward of the drawn target critics, the critics and
    /// the actor at s′; backward of the critics).
    pub critic_step_flops: f64,
    /// Analytic FLOPs of one round (UTD critic steps, the actor step).
    pub round_flops: f64,
}

/// Σ in·out over the layers of an MLP with these widths.
fn macs(widths: &[i64]) -> f64 {
    widths.windows(2).map(|w| (w[0] * w[1]) as f64).sum()
}

/// Widths of a critic and of the actor (both heads as one layer).
fn widths(c: &SacConfig) -> (Vec<i64>, Vec<i64>) {
    let (s, z) = (c.obs_dim as i64, c.skill_dim as i64);
    let critic = [s + z].into_iter().chain(c.critic_hidden.iter().copied()).chain([1]).collect();
    let actor = [s].into_iter().chain(c.actor_hidden.iter().copied()).chain([2 * z]).collect();
    (critic, actor)
}

/// Analytic FLOPs of one critic step (2 per multiply-add; elementwise work left out).
pub fn critic_step_flops(c: &SacConfig, batch: usize) -> f64 {
    let (critic, actor) = widths(c);
    let f = macs(&critic);
    // Backward: weight gradients (f) and input gradients (f minus the first layer's).
    let backward = 2.0 * f - (critic[0] * critic[1]) as f64;
    // The target uses only the `num_min_qs` members it draws.
    let (e, k) = (c.num_qs as f64, c.num_min_qs as f64);
    2.0 * batch as f64 * (e * (f + backward) + k * f + macs(&actor))
}

/// Analytic FLOPs of one round: `utd` critic steps, then the actor step (actor forward and
/// backward; the critics' forward and their input gradients, their weights frozen).
pub fn round_flops(c: &SacConfig, batch: usize, utd: usize) -> f64 {
    let (critic, actor) = widths(c);
    let (f, a) = (macs(&critic), macs(&actor));
    let actor_step = 2.0 * c.num_qs as f64 * f + 3.0 * a - (actor[0] * actor[1]) as f64;
    utd as f64 * critic_step_flops(c, batch) + 2.0 * batch as f64 * actor_step
}

pub(crate) fn time(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
}

/// One agent per precision from the same torch seed (the same weights), and the batches.
pub(crate) fn agents(config: &SacConfig, opts: &BenchOptions) -> (Vec<SacAgent>, Vec<SkillBatch>) {
    let agents = opts
        .precisions
        .iter()
        .map(|&precision| {
            tch::manual_seed(0);
            SacAgent::new(&SacConfig { precision: Some(precision), ..config.clone() }, opts.device)
        })
        .collect();
    let batches = (0..opts.utd.max(1))
        .map(|_| SkillBatch::random(opts.batch, config.obs_dim, config.skill_dim, opts.device))
        .collect();
    (agents, batches)
}

/// Runs the benchmark with the architecture of `config` (its `precision` is ignored: each of
/// `opts.precisions` is timed).
pub fn run_bench(config: &SacConfig, opts: &BenchOptions) -> BenchReport {
    let (mut agents, batches) = agents(config, opts);
    let mut eager = opts.baseline.then(|| EagerCritics::new(config, opts.device));
    for _ in 0..opts.warmup {
        for a in agents.iter_mut() {
            critic_step(a, &batches[0]);
        }
        if let Some(e) = eager.as_mut() {
            e.step(&agents[0], &batches[0]);
        }
    }
    let (mut steps, mut plain) = (vec![Vec::new(); agents.len()], Vec::new());
    for i in 0..opts.steps.max(1) {
        let b = &batches[i % batches.len()];
        for (a, t) in agents.iter_mut().zip(steps.iter_mut()) {
            t.push(time(|| drop(critic_step(a, b))));
        }
        if let Some(e) = eager.as_mut() {
            plain.push(time(|| e.step(&agents[0], b)));
        }
    }
    let mut rounds = vec![Vec::new(); agents.len()];
    for _ in 0..opts.rounds.max(1) {
        for (a, t) in agents.iter_mut().zip(rounds.iter_mut()) {
            t.push(time(|| drop(update_round(a, &batches))));
        }
    }
    let precisions = agents
        .iter()
        .zip(&opts.precisions)
        .zip(steps.into_iter().zip(rounds))
        .map(|((a, &requested), (s, r))| PrecisionTiming {
            requested,
            effective: a.precision(),
            critic_step: Timing::of(s),
            round: Timing::of(r),
        })
        .collect();
    BenchReport {
        precisions,
        eager_critic_step: eager.is_some().then(|| Timing::of(plain)),
        critic_step_flops: critic_step_flops(config, opts.batch),
        round_flops: round_flops(config, opts.batch, opts.utd),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flops_of_the_reference_step_and_round() {
        let c = SacConfig::default();
        // The critic step's 2.33 GFLOP of docs/benchmarks.md; the round adds the actor step.
        let step = critic_step_flops(&c, 256);
        assert!((step / 1e9 - 2.33).abs() < 0.01, "{step}");
        let round = round_flops(&c, 256, 20);
        // The actor step: ten critics forward and their input gradients, the actor both ways.
        assert!(round > 20.5 * step && round < 21.0 * step, "{round}");
    }

    #[test]
    fn a_small_bench_runs_in_both_precisions() {
        let c = SacConfig { actor_hidden: vec![16], critic_hidden: vec![16], ..SacConfig::default() };
        let opts = BenchOptions {
            batch: 8,
            steps: 2,
            rounds: 1,
            warmup: 1,
            utd: 2,
            precisions: vec![Precision::Fp32, Precision::Bf16],
            baseline: true,
            device: Device::Cpu,
        };
        let r = run_bench(&c, &opts);
        assert_eq!(r.precisions.len(), 2);
        assert_eq!(r.precisions[1].requested, Precision::Bf16);
        assert!(r.eager_critic_step.is_some() && r.precisions[0].round.median_ms > 0.0);
    }
}
