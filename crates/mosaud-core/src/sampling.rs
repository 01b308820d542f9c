//! One iteration of a sampling planner in skill space, as the CEM (`mosaud-plan`) and the
//! MPPI (`mosaud-plan-mppi`) share it: draw candidates around a mean and std, keep the best K
//! with exponential weights, take their weighted moments; and the `planner/` metrics of the
//! result. What differs between the planners (momentum, the first std, the output rule) stays
//! in their crates.
//!
//! Shapes: `H` = horizon, `N` = samples + P candidates (samples first, then the P policy
//! trajectories), `K` = elites, `Z` = skill dim; skills in tanh space.

use mosaud_base::Metrics;
use tch::{Device, Kind, Tensor};

/// What one iteration computed (handles to the planner's tensors, no copies).
#[derive(Debug)]
pub struct SampledIteration {
    /// `[H, N, Z]` the candidates: clipped Gaussian samples, then the policy trajectories.
    pub candidates: Tensor,
    /// `[N]` imagined return of each candidate.
    pub values: Tensor,
    /// `[K]` int64 candidate indices of the elites, best first (`topk`, sorted).
    pub elite_indices: Tensor,
    /// `[K]` their values, descending.
    pub elite_values: Tensor,
    /// `[H, K, Z]` their skills.
    pub elites: Tensor,
    /// `[K]` weights, w ∝ exp(temperature · (V − max V)), summing to 1.
    pub weights: Tensor,
    /// `[H, Z]` the sampling mean after this iteration's update.
    pub mean: Tensor,
    /// `[H, Z]` the std after this iteration's update (clipped to [min_std, max_std]).
    pub std: Tensor,
}

/// `[H, samples + P, Z]`: `mean + std·randn [H, samples, Z]` clipped to ±`clip`, then the
/// policy trajectories `policy [H, P, Z]` as they are. Draws one `randn` from torch.
pub fn sample_candidates(mean: &Tensor, std: &Tensor, samples: usize, policy: &Tensor, clip: f64) -> Tensor {
    let (h, z) = (mean.size()[0], mean.size()[1]);
    let noise = Tensor::randn([h, samples as i64, z], (Kind::Float, mean.device()));
    let drawn = (mean.unsqueeze(1) + std.unsqueeze(1) * noise).clamp(-clip, clip);
    Tensor::cat(&[&drawn, policy], 1)
}

/// The `k` best of `candidates [H, N, Z]` by `values [N]`: `(elite_values [K], elite_indices
/// [K], elites [H, K, Z], weights [K])`, w ∝ exp(temperature · (V − max V)).
pub fn weighted_elites(
    candidates: &Tensor,
    values: &Tensor,
    k: i64,
    temperature: f64,
) -> (Tensor, Tensor, Tensor, Tensor) {
    let (elite_values, elite_indices) = values.topk(k, 0, true, true);
    let elites = candidates.index_select(1, &elite_indices);
    let score = ((&elite_values - elite_values.max()) * temperature).exp();
    let weights = &score / score.sum(Kind::Float);
    (elite_values, elite_indices, elites, weights)
}

/// The weighted mean `[H, Z]` and std `[H, Z]` (unclipped) of `elites [H, K, Z]`.
pub fn weighted_moments(weights: &Tensor, elites: &Tensor) -> (Tensor, Tensor) {
    let w = weights.view([1, -1, 1]);
    let mean = (&w * elites).sum_dim_intlist(1, false, None::<Kind>);
    let std = (&w * (elites - mean.unsqueeze(1)).square()).sum_dim_intlist(1, false, None::<Kind>).sqrt();
    (mean, std)
}

/// One elite drawn by its weight (`multinomial`, one draw from torch): `(index [1], its first
/// step [Z])`.
pub fn draw_elite_first_step(weights: &Tensor, elites: &Tensor) -> (Tensor, Tensor) {
    let i = weights.multinomial(1, false);
    let first = elites.get(0).index_select(0, &i).squeeze_dim(0);
    (i, first)
}

impl SampledIteration {
    /// The `planner/` metrics of this iteration (`samples` = number of Gaussian candidates,
    /// so that indices ≥ `samples` are policy trajectories), plus `extra` statistics of the
    /// caller's, in one device-to-host copy:
    /// - `planner/value_max`, `planner/value_mean`: over all candidates;
    /// - `planner/elite_value_mean`, `planner/elite_value_min`: over the elites;
    /// - `planner/policy_value_max`: best policy trajectory (only when P > 0);
    /// - `planner/policy_elite_fraction`: share of elites that are policy trajectories;
    /// - `planner/weight_max`: the largest elite weight (1/K = uniform, 1 = one elite);
    /// - `planner/std_mean`, `planner/std_first`: mean std over `[H, Z]` and over step 0
    ///   (the output noise scale).
    pub fn metrics(&self, samples: usize, extra: Vec<(&'static str, Tensor)>) -> Metrics {
        let n = self.values.size()[0];
        let n_s = samples as i64;
        let mut stats = vec![
            ("planner/value_max", self.values.max()),
            ("planner/value_mean", self.values.mean(Kind::Float)),
            ("planner/elite_value_mean", self.elite_values.mean(Kind::Float)),
            ("planner/elite_value_min", self.elite_values.min()),
            ("planner/policy_elite_fraction", self.elite_indices.ge(n_s).to_kind(Kind::Float).mean(Kind::Float)),
            ("planner/weight_max", self.weights.max()),
            ("planner/std_mean", self.std.mean(Kind::Float)),
            ("planner/std_first", self.std.get(0).mean(Kind::Float)),
        ];
        if n > n_s {
            stats.push(("planner/policy_value_max", self.values.narrow(0, n_s, n - n_s).max()));
        }
        stats.extend(extra);
        let (names, tensors): (Vec<&str>, Vec<Tensor>) = stats.into_iter().unzip();
        let copied = Tensor::stack(&tensors, 0).to_kind(Kind::Double).to_device(Device::Cpu);
        let values: Vec<f64> = Vec::try_from(&copied).expect("a 1-d double tensor");
        let mut m = Metrics::new();
        for (name, v) in names.into_iter().zip(values) {
            m.insert(name, v);
        }
        m
    }
}
