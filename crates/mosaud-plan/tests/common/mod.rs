//! Toy models behind the mosaud-core traits, shared by the planner's tests. Each records the
//! batch size of every call, so tests can check that the planner batches its candidates.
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

/// s' = s + ã W, `W [Z, S]`.
pub struct LinearDynamics {
    pub w: Tensor,
    pub calls: Calls,
}

impl SkillDynamics for LinearDynamics {
    fn predict(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.calls.record(s);
        s + skill.matmul(&self.w)
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// r̂ = s·v − quad·|ã|² (mask 1).
pub struct LinearQuadReward {
    pub v: Tensor,
    pub quad: f64,
    pub calls: Calls,
}

impl RewardModel for LinearQuadReward {
    fn reward(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.calls.record(s);
        s.matmul(&self.v) - skill.square().sum_dim_intlist(-1, false, None::<Kind>) * self.quad
    }
    fn mask(&self, s: &Tensor, _: &Tensor) -> Tensor {
        s.select(1, 0).ones_like()
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// r̂ = −|s + ã W − g|²: the squared distance of the next state to a target g.
pub struct TargetReward {
    pub w: Tensor,
    pub target: Tensor,
}

impl RewardModel for TargetReward {
    fn reward(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        -(s + skill.matmul(&self.w) - &self.target).square().sum_dim_intlist(-1, false, None::<Kind>)
    }
    fn mask(&self, s: &Tensor, _: &Tensor) -> Tensor {
        s.select(1, 0).ones_like()
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// b = mean((ã − c)²); `c = None` gives b = 0.
pub struct SquaredBonus {
    pub c: Option<Tensor>,
}

impl NoveltyBonus for SquaredBonus {
    fn novelty(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        match &self.c {
            Some(c) => (skill - c).square().mean_dim(-1, false, None::<Kind>),
            None => s.select(1, 0).zeros_like(),
        }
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

/// ã = tanh(s W + b + noise · ε), ε = `randn [B, Z]` from torch's generator (drawn even
/// when `noise` is 0, so the draw order does not depend on it).
pub struct NoisyLinearPolicy {
    pub w: Tensor,
    pub b: Tensor,
    pub noise: f64,
    pub calls: Calls,
}

impl SkillPolicy for NoisyLinearPolicy {
    fn sample(&self, s: &Tensor) -> Tensor {
        self.calls.record(s);
        let z = self.b.size()[0];
        (s.matmul(&self.w) + &self.b + Tensor::randn([s.size()[0], z], CPU) * self.noise).tanh()
    }
    fn mode(&self, s: &Tensor) -> Tensor {
        (s.matmul(&self.w) + &self.b).tanh()
    }
}
