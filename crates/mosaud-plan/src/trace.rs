//! The debug trace of one plan call ([`crate::Cem::plan_traced`]) and the `planner/`
//! metrics computed from it.
//!
//! The trace holds handles to the tensors the planner computed (no copies), so building it
//! costs nothing; golden tests compare it with a torch transcription iteration by iteration.

use mosaud_core::Metrics;
use mosaud_core::sampling::SampledIteration;
use tch::Tensor;

/// One iteration (shared with the other sampling planner).
pub type CemIteration = SampledIteration;

/// Everything one decision computed.
#[derive(Debug)]
pub struct CemTrace {
    /// `[H, P, Z]` the policy trajectories' skills (rolled out once per decision).
    pub policy_skills: Tensor,
    /// `[H, Z]` the initial mean: 0, or the previous mean shifted by one step.
    pub init_mean: Tensor,
    /// Whether `init_mean` came from a warm start.
    pub warm_started: bool,
    /// One entry per iteration, in order.
    pub iterations: Vec<CemIteration>,
    /// `[1]` int64 index into the last iteration's elites of the one drawn for the output
    /// (`output = "elite_first_step"` only).
    pub chosen_elite: Option<Tensor>,
    /// `[Z]` the output before noise: the chosen elite's first step, or `mean[0]`.
    pub centre: Tensor,
    /// `[Z]` the executed skill (equal to `Plan::skill`).
    pub skill: Tensor,
}

impl CemTrace {
    /// The last iteration.
    pub fn last(&self) -> &CemIteration {
        self.iterations.last().expect("a plan runs at least one iteration")
    }

    /// The `planner/` metrics, all from the last iteration (`samples` = number of Gaussian
    /// candidates, so that indices ≥ `samples` are policy trajectories):
    /// - `planner/value_max`, `planner/value_mean`: over all candidates;
    /// - `planner/elite_value_mean`, `planner/elite_value_min`: over the elites;
    /// - `planner/policy_value_max`: best policy trajectory (only when P > 0);
    /// - `planner/policy_elite_fraction`: share of elites that are policy trajectories;
    /// - `planner/weight_max`: the largest elite weight (1/K = uniform, 1 = one elite);
    /// - `planner/std_mean`, `planner/std_first`: mean std over `[H, Z]` and over step 0
    ///   (the output noise scale);
    /// - `planner/warm_started`: 1 when the initial mean came from the previous decision.
    ///
    /// One device-to-host copy ([`SampledIteration::metrics`]).
    pub fn metrics(&self, samples: usize) -> Metrics {
        let it = self.last();
        let mut m = it.metrics(samples, Vec::new());
        m.insert("planner/warm_started", f64::from(u8::from(self.warm_started)));
        m
    }
}
