//! What sampling planners in skill space (the CEM of `mosaud-plan`, the MPPI of
//! `mosaud-plan-mppi`) share: the policy rollout, the imagined return of candidate skill
//! sequences through [`PlanningModels`], and the warm-start mean kept across decisions.
//!
//! Shapes: `H` = horizon, `P` = policy trajectories, `N` = candidates, `S` = state dim,
//! `Z` = skill dim, `E` = critics. Skills are in tanh space. Everything runs batched over
//! the candidates: per step one reward and one `dynamics.predict` call on `[N, S]`, then one
//! `policy.sample` and one `value.q_values` at s_H.

use crate::planner::PlanningModels;
use crate::state::{Checkpointable, StateReader, u64_tensor};
use mosaud_base::CheckpointError;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

/// The terminal value Q̄(s_H, ã′), ã′ ~ π_hi(s_H), from the `[E, N]` critic ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Terminal {
    /// Mean over all E critics (the reference's CEM).
    MeanAll,
    /// Minimum of 2 members drawn without replacement (`randperm(E)[:2]`), once per call for
    /// all candidates (TD-MPC's twin-Q minimum over SAC's critics). Needs E ≥ 2.
    MinTwo,
}

/// The per-step reward of the imagined return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanReward {
    /// r̂(s, ã) only, no bonus (the reference's CEM; the paper's r_ν).
    Model,
    /// r̂ + coef · b(s, ã), [`crate::OptimisticReward::optimistic`].
    Optimistic,
}

/// How candidates are valued: V = Σ_{t<H} γ^t r(s_t, ã_t) + γ^H Q̄(s_H, ã′).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValueRule {
    pub discount: f64,
    pub reward: PlanReward,
    pub terminal: Terminal,
}

/// `[H, P, Z]`: P copies of `s [S]`, ã_t ~ π_hi(s_t), s_{t+1} = D(s_t, ã_t) (H policy samples,
/// H − 1 dynamics calls: the last state is not needed), as drawn (unclipped). `key` names the
/// planner's table in messages (e.g. `planner.cem`).
pub fn policy_rollout(
    s: &Tensor,
    m: &PlanningModels<'_>,
    (horizon, trajectories, skill_dim): (usize, usize, usize),
    key: &str,
) -> Tensor {
    let (p, z) = (trajectories as i64, skill_dim as i64);
    if p == 0 {
        return Tensor::zeros([horizon as i64, 0, z], (Kind::Float, s.device()));
    }
    let mut state = s.unsqueeze(0).repeat([p, 1]);
    let mut skills = Vec::with_capacity(horizon);
    for t in 0..horizon {
        let skill = m.policy.sample(&state);
        if t + 1 < horizon {
            state = m.dynamics.predict(&state, &skill);
        }
        skills.push(skill);
    }
    let skills = Tensor::stack(&skills, 0);
    assert_eq!(skills.size()[2], z, "the policy's skills do not have {key}.skill_dim = {z} columns");
    skills
}

/// `[N]`: the value of each candidate sequence `candidates [H, N, Z]` from `s [S]` under
/// `rule`. Draws from torch: `policy.sample` at s_H, then `randperm(E)` with
/// [`Terminal::MinTwo`].
pub fn imagined_return(s: &Tensor, candidates: &Tensor, m: &PlanningModels<'_>, rule: &ValueRule, key: &str) -> Tensor {
    let n = candidates.size()[1];
    let mut state = s.unsqueeze(0).repeat([n, 1]);
    let mut value = Tensor::zeros([n], (Kind::Float, s.device()));
    let mut discount = 1.0;
    for t in 0..candidates.size()[0] {
        let skill = candidates.get(t);
        let r = match rule.reward {
            PlanReward::Model => m.reward.reward_model().reward(&state, &skill),
            PlanReward::Optimistic => m.reward.optimistic(&state, &skill),
        };
        value += r * discount;
        state = m.dynamics.predict(&state, &skill);
        discount *= rule.discount;
    }
    let q = m.value.q_values(&state, &m.policy.sample(&state));
    assert!(q.dim() == 2 && q.size()[1] == n, "q_values must be [E, {n}], got {:?}", q.size());
    let terminal = match rule.terminal {
        Terminal::MeanAll => q.mean_dim(0, false, None::<Kind>),
        Terminal::MinTwo => {
            let e = q.size()[0];
            assert!(e >= 2, "{key}.terminal = \"min_two\" needs at least 2 critics, the value function has {e}");
            let pair = Tensor::randperm(e, (Kind::Int64, q.device())).narrow(0, 0, 2);
            q.index_select(0, &pair).min_dim(0, false).0
        }
    };
    value + terminal * discount
}

/// The previous decision's final mean `[H, Z]`, for a warm start; checkpointed as
/// `warm_start.valid` (1 when kept, else 0) and `warm_start.mean` (zeros when not kept).
#[derive(Debug)]
pub struct WarmStart {
    shape: [i64; 2],
    mean: Option<Tensor>,
}

impl WarmStart {
    /// Empty, for `[horizon, skill_dim]` means.
    pub fn new(horizon: usize, skill_dim: usize) -> Self {
        Self { shape: [horizon as i64, skill_dim as i64], mean: None }
    }

    /// The kept mean, if any.
    pub fn mean(&self) -> Option<&Tensor> {
        self.mean.as_ref()
    }

    /// Keeps `mean [H, Z]` for the next decision.
    pub fn keep(&mut self, mean: &Tensor) {
        self.mean = Some(mean.shallow_clone());
    }

    /// Drops the kept mean (episode start).
    pub fn clear(&mut self) {
        self.mean = None;
    }

    /// Takes the kept mean shifted by one step (its last step 0) on `device`, if any.
    pub fn take_shifted(&mut self, device: Device) -> Option<Tensor> {
        let h = self.shape[0];
        self.mean.take().map(|prev| {
            let zeros = Tensor::zeros([1, self.shape[1]], (Kind::Float, device));
            Tensor::cat(&[prev.to_device(device).narrow(0, 1, h - 1), zeros], 0)
        })
    }
}

impl Checkpointable for WarmStart {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mean = match &self.mean {
            Some(m) => m.shallow_clone(),
            None => Tensor::zeros(self.shape, (Kind::Float, Device::Cpu)),
        };
        vec![("warm_start.valid".into(), u64_tensor(u64::from(self.mean.is_some()))), ("warm_start.mean".into(), mean)]
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        let valid = reader.get_u64("warm_start.valid")?;
        let mean = reader.get_shaped("warm_start.mean", &self.shape)?;
        self.mean = match valid {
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
