//! The debug trace of one plan call ([`crate::Mppi::plan_traced`]) and the `planner/`
//! metrics computed from it.
//!
//! The trace holds handles to the tensors the planner computed (no copies), so building it
//! costs nothing.

use mosaud_core::Metrics;
use mosaud_core::sampling::SampledIteration;
use tch::{Kind, Tensor};

/// One iteration (shared with the other sampling planner).
pub type MppiIteration = SampledIteration;

/// Everything one decision computed.
#[derive(Debug)]
pub struct MppiTrace {
    /// `[H, P, Z]` the policy trajectories' skills (rolled out once per decision).
    pub policy_skills: Tensor,
    /// `[H, Z]` the first iteration's mean: 0, or the previous mean shifted by one step.
    pub init_mean: Tensor,
    /// Whether `init_mean` came from a warm start.
    pub warm_started: bool,
    /// One entry per iteration, in order.
    pub iterations: Vec<MppiIteration>,
    /// `[1]` int64 index into the last iteration's elites of the one drawn for the output.
    pub chosen_elite: Tensor,
    /// `[Z]` the output before noise: the chosen elite's first step.
    pub centre: Tensor,
    /// `[Z]` the executed skill (equal to `Plan::skill`).
    pub skill: Tensor,
}

impl MppiTrace {
    /// The last iteration.
    pub fn last(&self) -> &MppiIteration {
        self.iterations.last().expect("a plan runs at least one iteration")
    }

    /// The weighted mean of the elite values, Σ w·V, per iteration: the plan's value, which
    /// rises as the distribution concentrates on good sequences.
    pub fn weighted_elite_values(&self) -> Vec<f64> {
        self.iterations.iter().map(|it| (&it.weights * &it.elite_values).sum(Kind::Float).double_value(&[])).collect()
    }

    /// The `planner/` metrics, all from the last iteration (`samples` = number of Gaussian
    /// candidates, so that indices ≥ `samples` are policy trajectories). The names the CEM
    /// also reports mean the same:
    /// - `planner/value_max`, `planner/value_mean`: over all candidates;
    /// - `planner/elite_value_mean`, `planner/elite_value_min`: over the elites (all
    ///   candidates with `elites = 0`);
    /// - `planner/policy_value_max`: best policy trajectory (only when P > 0);
    /// - `planner/policy_elite_fraction`: share of elites that are policy trajectories;
    /// - `planner/weight_max`: the largest weight (1/K = uniform, 1 = one elite);
    /// - `planner/std_mean`, `planner/std_first`: mean std over `[H, Z]` and over step 0
    ///   (the output noise scale);
    /// - `planner/warm_started`: 1 when the initial mean came from the previous decision;
    /// - MPPI only: `planner/weight_ess`, the effective number of weighted candidates
    ///   1 / Σ w² (from 1 to K).
    ///
    /// One device-to-host copy ([`SampledIteration::metrics`]).
    pub fn metrics(&self, samples: usize) -> Metrics {
        let it = self.last();
        let mut m =
            it.metrics(samples, vec![("planner/weight_ess", it.weights.square().sum(Kind::Float).reciprocal())]);
        m.insert("planner/warm_started", f64::from(u8::from(self.warm_started)));
        m
    }
}
