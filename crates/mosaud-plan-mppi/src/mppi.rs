//! The MPPI planner in skill space, as TD-MPC2 plans, behind [`mosaud_core::Planner`].
//!
//! Shapes: `H` = horizon, `P` = policy trajectories, `N` = samples + P candidates (samples
//! first), `K` = weighted candidates (`elites`, or N with `elites = 0`), `S` = state dim,
//! `Z` = skill dim, `E` = critics. Every skill is in tanh space. All model calls are batched
//! over the N candidates: per iteration, `H` calls of the reward and of `dynamics.predict`
//! on `[N, S]`, one `policy.sample` and one `value.q_values` on `[N, S]` at s_H.
//!
//! ## Randomness
//! Everything comes from torch's global generator (on the device of `s`), drawn in this
//! order within one plan call:
//! 1. the policy rollout: `policy.sample` on `[P, S]` at t = 0..H−1;
//! 2. each iteration: `randn [H, samples, Z]`, then `policy.sample` on `[N, S]` (ã′ at
//!    s_H), then, with `terminal = "min_two"`, `randperm(E)` (its first two entries);
//! 3. the output: `multinomial(w, 1)` (the elite), then `randn [Z]` (the output noise).

use crate::config::{InvalidMppiConfig, MppiConfig, PlanReward, Terminal};
use crate::trace::{MppiIteration, MppiTrace};
use mosaud_core::error::CheckpointError;
use mosaud_core::state::{Checkpointable, StateReader, u64_tensor};
use mosaud_core::{Plan, Planner, PlanningModels};
use tch::{Device, Kind, Tensor};

/// The MPPI planner. State across decisions: the warm-start mean (only with
/// `warm_start = true`), cleared by [`Planner::reset`] and saved by [`Checkpointable`].
#[derive(Debug)]
pub struct Mppi {
    config: MppiConfig,
    /// Z, resolved from `config.skill_dim`.
    skill_dim: usize,
    /// `[H, Z]` the previous decision's final mean (on the CPU after a checkpoint load).
    prev_mean: Option<Tensor>,
}

impl Mppi {
    /// A planner with `config`, checked by [`MppiConfig::validate`].
    pub fn new(config: MppiConfig) -> Result<Self, InvalidMppiConfig> {
        config.validate()?;
        Ok(Self { skill_dim: config.effective_skill_dim(), config, prev_mean: None })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &MppiConfig {
        &self.config
    }

    /// Z, the skill dim it plans in.
    pub fn skill_dim(&self) -> usize {
        self.skill_dim
    }

    /// `[H, Z]` the mean the next decision will shift and start from, if any.
    pub fn warm_start_mean(&self) -> Option<&Tensor> {
        self.prev_mean.as_ref()
    }

    /// [`Planner::plan`] with the per-iteration internals. `s`: `[S]`.
    pub fn plan_traced(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> (Plan, MppiTrace) {
        assert_eq!(s.dim(), 1, "Mppi::plan takes one state [S], got shape {:?}", s.size());
        let trace = tch::no_grad(|| self.run(s, models));
        let metrics = trace.metrics(self.config.samples);
        (Plan { skill: trace.skill.shallow_clone(), metrics }, trace)
    }

    fn run(&mut self, s: &Tensor, m: &PlanningModels<'_>) -> MppiTrace {
        let c = &self.config;
        let (h, z, k) = (c.horizon as i64, self.skill_dim as i64, c.weighted() as i64);
        let opts = (Kind::Float, s.device());
        let clip = c.sample_clip;

        // Policy trajectories, once per decision: [H, P, Z].
        let policy_skills = self.policy_rollout(s, m);

        // First distribution: mean 0 (or the previous mean shifted by one step), std max_std.
        let warm = self.prev_mean.take().filter(|_| c.warm_start);
        let warm_started = warm.is_some();
        let mut mean = match warm {
            Some(prev) => {
                Tensor::cat(&[prev.to_device(s.device()).narrow(0, 1, h - 1), Tensor::zeros([1, z], opts)], 0)
            }
            None => Tensor::zeros([h, z], opts),
        };
        let mut std = Tensor::full([h, z], c.max_std, opts);
        let init_mean = mean.shallow_clone();

        let mut iterations = Vec::with_capacity(c.iterations);
        for _ in 0..c.iterations {
            // Candidates: clipped Gaussian samples, then the policy trajectories.
            let noise = Tensor::randn([h, c.samples as i64, z], opts);
            let samples = (mean.unsqueeze(1) + std.unsqueeze(1) * noise).clamp(-clip, clip);
            let candidates = Tensor::cat(&[&samples, &policy_skills], 1);
            let values = self.imagined_return(s, &candidates, m);

            // The K best (all N when elites = 0) and their exponential weights.
            let (elite_values, elite_indices) = values.topk(k, 0, true, true);
            let elites = candidates.index_select(1, &elite_indices);
            let score = ((&elite_values - elite_values.max()) * c.temperature).exp();
            let weights = &score / score.sum(Kind::Float);

            // The weighted mean and std replace the old ones outright (no momentum).
            let w = weights.view([1, k, 1]);
            mean = (&w * &elites).sum_dim_intlist(1, false, None::<Kind>);
            std = (&w * (&elites - mean.unsqueeze(1)).square())
                .sum_dim_intlist(1, false, None::<Kind>)
                .sqrt()
                .clamp(c.min_std, c.max_std);
            iterations.push(MppiIteration {
                candidates,
                values,
                elite_indices,
                elite_values,
                elites,
                weights,
                mean: mean.shallow_clone(),
                std: std.shallow_clone(),
            });
        }

        // Output: one elite drawn by weight, its first step, plus N(0, std[0]²), clipped.
        let last = iterations.last().expect("validate() asks for iterations ≥ 1");
        let chosen_elite = last.weights.multinomial(1, false);
        let centre = last.elites.get(0).index_select(0, &chosen_elite).squeeze_dim(0);
        let skill = (&centre + std.get(0) * Tensor::randn([z], opts)).clamp(-clip, clip);

        if c.warm_start {
            self.prev_mean = Some(mean.shallow_clone());
        }
        MppiTrace { policy_skills, init_mean, warm_started, iterations, chosen_elite, centre, skill }
    }

    /// `[H, P, Z]`: P copies of `s`, ã_t ~ π_hi(s_t), s_{t+1} = D(s_t, ã_t) (H policy
    /// samples, H − 1 dynamics calls). The samples are used as drawn, unclipped.
    fn policy_rollout(&self, s: &Tensor, m: &PlanningModels<'_>) -> Tensor {
        let (h, p, z) = (self.config.horizon, self.config.policy_trajectories as i64, self.skill_dim as i64);
        if p == 0 {
            return Tensor::zeros([h as i64, 0, z], (Kind::Float, s.device()));
        }
        let mut state = s.unsqueeze(0).repeat([p, 1]);
        let mut skills = Vec::with_capacity(h);
        for t in 0..h {
            let skill = m.policy.sample(&state);
            if t + 1 < h {
                state = m.dynamics.predict(&state, &skill);
            }
            skills.push(skill);
        }
        let skills = Tensor::stack(&skills, 0);
        assert_eq!(skills.size()[2], z, "the policy's skills do not have planner.mppi.skill_dim = {z} columns");
        skills
    }

    /// `[N]`: V = Σ_{t<H} γ^t r(s_t, ã_t) + γ^H Q̄(s_H, ã′), ã′ ~ π_hi(s_H), s_t rolled
    /// forward from `s` with D. `candidates`: `[H, N, Z]`.
    fn imagined_return(&self, s: &Tensor, candidates: &Tensor, m: &PlanningModels<'_>) -> Tensor {
        let c = &self.config;
        let n = candidates.size()[1];
        let mut state = s.unsqueeze(0).repeat([n, 1]);
        let mut value = Tensor::zeros([n], (Kind::Float, s.device()));
        let mut discount = 1.0;
        for t in 0..c.horizon as i64 {
            let skill = candidates.get(t);
            let r = match c.reward {
                PlanReward::Model => m.reward.reward_model().reward(&state, &skill),
                PlanReward::Optimistic => m.reward.optimistic(&state, &skill),
            };
            value += r * discount;
            state = m.dynamics.predict(&state, &skill);
            discount *= c.discount;
        }
        let q = m.value.q_values(&state, &m.policy.sample(&state));
        assert!(q.dim() == 2 && q.size()[1] == n, "q_values must be [E, {n}], got {:?}", q.size());
        let terminal = match c.terminal {
            Terminal::MeanAll => q.mean_dim(0, false, None::<Kind>),
            Terminal::MinTwo => {
                let e = q.size()[0];
                assert!(
                    e >= 2,
                    "planner.mppi.terminal = \"min_two\" needs at least 2 critics, the value function has {e}"
                );
                let pair = Tensor::randperm(e, (Kind::Int64, q.device())).narrow(0, 0, 2);
                q.index_select(0, &pair).min_dim(0, false).0
            }
        };
        value + terminal * discount
    }
}

impl Planner for Mppi {
    fn plan(&mut self, s: &Tensor, models: &PlanningModels<'_>) -> Plan {
        self.plan_traced(s, models).0
    }

    /// Drops the warm-start mean (episode start).
    fn reset(&mut self) {
        self.prev_mean = None;
    }
}

/// `warm_start.valid` (1 when a previous mean is kept, else 0) and `warm_start.mean`
/// (`[H, Z]`, zeros when not valid).
impl Checkpointable for Mppi {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let shape = [self.config.horizon as i64, self.skill_dim as i64];
        let mean = match &self.prev_mean {
            Some(m) => m.shallow_clone(),
            None => Tensor::zeros(shape, (Kind::Float, Device::Cpu)),
        };
        vec![
            ("warm_start.valid".into(), u64_tensor(u64::from(self.prev_mean.is_some()))),
            ("warm_start.mean".into(), mean),
        ]
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        let shape = [self.config.horizon as i64, self.skill_dim as i64];
        let valid = reader.get_u64("warm_start.valid")?;
        let mean = reader.get_shaped("warm_start.mean", &shape)?;
        self.prev_mean = match valid {
            0 => None,
            1 => Some(mean.to_kind(Kind::Float).copy()),
            v => {
                let detail = format!("warm_start.valid is {v}, expected 0 or 1");
                return Err(CheckpointError::Format { path: reader.path().to_path_buf(), detail });
            }
        };
        Ok(())
    }
}
