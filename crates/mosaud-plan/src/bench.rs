//! Timing of a plan call for any [`Planner`] (`mosaud plan bench`), beside the model calls it
//! is made of, measured in the same process and interleaved call by call so that machine
//! noise hits all alike.
//!
//! The parts are the three model calls a sampling planner makes on the whole candidate batch
//! `[N, S]`: the ten-critic terminal value (with the policy's sample at s_H), one dynamics
//! step and one reward query. (The policy rollout, on a few rows once per call, is left in the
//! overhead.) How many of each a plan call makes is the
//! planner's business (see [`PlanCallCounts`]); the sum of parts times their counts, against
//! the whole call, is the overhead of the planner's own tensor work.

use mosaud_core::{Planner, PlanningModels};
use std::time::Instant;
use tch::Tensor;

/// Milliseconds per call: minimum and median.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    pub min_ms: f64,
    pub median_ms: f64,
}

impl Timing {
    fn of(mut ms: Vec<f64>) -> Self {
        ms.sort_by(f64::total_cmp);
        Self { min_ms: ms[0], median_ms: ms[ms.len() / 2] }
    }
}

/// The model calls one plan call makes, per kind: `[rows]` is the batch of each call.
#[derive(Debug, Clone, Copy)]
pub struct PlanCallCounts {
    /// Candidates per iteration (samples + policy trajectories).
    pub candidates: i64,
    /// Calls on `[candidates, S]`: terminal values, dynamics steps, reward queries.
    pub terminal: usize,
    pub dynamics: usize,
    pub reward: usize,
}

/// What one bench measured.
#[derive(Debug, Clone)]
pub struct PlanBenchReport {
    pub plan: Timing,
    /// `(name, timing of one call on [candidates, S])`, in the order terminal, dynamics, reward.
    pub parts: Vec<(&'static str, Timing)>,
    /// Σ count × median of the parts (ms): the model work of one plan call.
    pub parts_per_plan_ms: f64,
}

/// Times `calls` plan calls from the state `s [S]` after `warmup` untimed ones, each followed
/// by one call of every part on `[counts.candidates, S]` copies of `s`.
pub fn bench_plan(
    planner: &mut dyn Planner,
    models: &PlanningModels<'_>,
    s: &Tensor,
    counts: PlanCallCounts,
    calls: usize,
    warmup: usize,
) -> PlanBenchReport {
    assert!(calls > 0, "bench_plan needs at least one timed call");
    let states = s.unsqueeze(0).repeat([counts.candidates, 1]);
    let skills = tch::no_grad(|| models.policy.sample(&states));
    type Part<'p> = (&'static str, usize, Box<dyn Fn() -> Tensor + 'p>);
    let parts: Vec<Part> = vec![
        ("terminal value (critics + policy at s_H)", counts.terminal, {
            Box::new(|| models.value.q_values(&states, &models.policy.sample(&states)))
        }),
        ("dynamics step", counts.dynamics, Box::new(|| models.dynamics.predict(&states, &skills))),
        ("reward query", counts.reward, Box::new(|| models.reward.reward_model().reward(&states, &skills))),
    ];
    let mut plan_ms = Vec::with_capacity(calls);
    let mut part_ms = vec![Vec::with_capacity(calls); parts.len()];
    for i in 0..warmup + calls {
        let t = Instant::now();
        // The skill's value is read so that the call's work is done before the clock stops.
        let plan = planner.plan(s, models);
        let _ = plan.skill.sum(tch::Kind::Float).double_value(&[]);
        let elapsed = t.elapsed().as_secs_f64() * 1e3;
        for (j, (_, _, f)) in parts.iter().enumerate() {
            let t = Instant::now();
            let out = tch::no_grad(f);
            let _ = out.sum(tch::Kind::Float).double_value(&[]);
            if i >= warmup {
                part_ms[j].push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        if i >= warmup {
            plan_ms.push(elapsed);
        }
    }
    let parts: Vec<(&'static str, usize, Timing)> =
        parts.iter().zip(part_ms).map(|((name, n, _), ms)| (*name, *n, Timing::of(ms))).collect();
    let parts_per_plan_ms = parts.iter().map(|(_, n, t)| *n as f64 * t.median_ms).sum();
    PlanBenchReport {
        plan: Timing::of(plan_ms),
        parts: parts.into_iter().map(|(name, _, t)| (name, t)).collect(),
        parts_per_plan_ms,
    }
}
