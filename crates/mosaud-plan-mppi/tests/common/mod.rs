//! Toy models behind the mosaud-core traits for the planner's tests. The dynamics, policy
//! and critics record the batch size of every call, so tests can check the batching.
#![allow(dead_code)]

use mosaud_core::{Metrics, NoveltyBonus, RewardModel, SkillBatch, SkillDynamics, SkillPolicy, ValueFunction};
use std::cell::RefCell;
use std::sync::{Mutex, MutexGuard};
use tch::{Device, Kind, Tensor};

pub const CPU: (Kind, Device) = (Kind::Float, Device::Cpu);

/// Torch's generator is global and the tests of one binary run on several threads: every
/// test that seeds it and draws holds this lock.
pub fn torch_rng() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// Batch sizes of the calls a model received.
#[derive(Default)]
pub struct Calls(RefCell<Vec<i64>>);

impl Calls {
    fn record(&self, x: &Tensor) {
        self.0.borrow_mut().push(x.size()[0]);
    }
    pub fn take(&self) -> Vec<i64> {
        std::mem::take(&mut self.0.borrow_mut())
    }
}

/// s' = s + ã (S = Z).
#[derive(Default)]
pub struct Shift {
    pub calls: Calls,
}

impl SkillDynamics for Shift {
    fn predict(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.calls.record(s);
        s + skill
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// r̂ = −|s + ã − g|²: the squared distance of the next state to the goal g.
pub struct ReachReward {
    pub goal: Tensor,
}

impl RewardModel for ReachReward {
    fn reward(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        -(s + skill - &self.goal).square().sum_dim_intlist(-1, false, None::<Kind>)
    }
    fn mask(&self, s: &Tensor, _: &Tensor) -> Tensor {
        s.select(1, 0).ones_like()
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// b = |ã|₁ (a bonus that the `optimistic` reward adds and `model` leaves out).
pub struct AbsBonus;

impl NoveltyBonus for AbsBonus {
    fn novelty(&self, _: &Tensor, skill: &Tensor) -> Tensor {
        skill.abs().sum_dim_intlist(-1, false, None::<Kind>)
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// Q_e = A_e·s + B_e·ã + bias_e → `[E, B]`.
pub struct LinearCritics {
    pub a: Tensor,
    pub b: Tensor,
    pub bias: Tensor,
    pub calls: Calls,
}

impl LinearCritics {
    /// E critics that are all zero.
    pub fn zero(e: i64, s: i64, z: i64) -> Self {
        Self {
            a: Tensor::zeros([e, s], CPU),
            b: Tensor::zeros([e, z], CPU),
            bias: Tensor::zeros([e], CPU),
            calls: Calls::default(),
        }
    }
}

impl ValueFunction for LinearCritics {
    fn q_values(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.calls.record(s);
        self.a.matmul(&s.tr()) + self.b.matmul(&skill.tr()) + self.bias.unsqueeze(1)
    }
}

/// ã = tanh(b + noise · ε), ε = `randn [B, Z]` from torch's generator (drawn even when
/// `noise` is 0, so the draw order does not depend on it).
pub struct NoisyPolicy {
    pub b: Tensor,
    pub noise: f64,
    pub calls: Calls,
}

impl SkillPolicy for NoisyPolicy {
    fn sample(&self, s: &Tensor) -> Tensor {
        self.calls.record(s);
        let z = self.b.size()[0];
        (&self.b + Tensor::randn([s.size()[0], z], CPU) * self.noise).tanh()
    }
    fn mode(&self, s: &Tensor) -> Tensor {
        self.b.tanh().unsqueeze(0).expand([s.size()[0], -1], false)
    }
}
