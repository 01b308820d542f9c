//! The high-level actor π_hi(ã | s): a tanh-transformed diagonal Gaussian (RLPD's
//! `TanhNormal` policy, `reference-algorithm.md` §4).
//!
//! Trunk: Dense → ReLU for every hidden width (the last one activated too), then two Dense
//! heads, mean and log-std (state-dependent, clipped to `[log_std_min, log_std_max]`);
//! xavier-uniform kernels, zero biases. A sample is `ã = tanh(u)`, `u = μ + σ·ε`; its
//! log-density includes the tanh change of variables.
//!
//! In bf16 ([`Precision::Bf16`], issue 20) the dense layers run on bf16 copies of the fp32
//! weights (cast at every forward, gradients back through the cast); the heads' outputs are
//! cast to fp32 before the clip, so samples and log-densities are fp32.

use mosaud_nn::precision::{cast, linear_in};
use mosaud_nn::{Init, Mlp, MlpConfig, Precision};
use tch::nn::{self, ModuleT};
use tch::{Kind, Tensor};

const LOG_2: f64 = std::f64::consts::LN_2;
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_8;

/// The actor's distribution parameters at a batch of states.
#[derive(Debug)]
pub struct TanhGaussian {
    /// `[B, Z]` pre-tanh mean.
    pub mean: Tensor,
    /// `[B, Z]`, clipped.
    pub log_std: Tensor,
}

impl TanhGaussian {
    /// A reparameterised sample and its log-density: `eps [B, Z]` standard normal →
    /// (`ã [B, Z]` in (−1, 1), `log π(ã|s) [B]`).
    pub fn sample_with_noise(&self, eps: &Tensor) -> (Tensor, Tensor) {
        let u = &self.mean + self.log_std.exp() * eps;
        let skill = u.tanh();
        (skill, self.log_prob_pre_tanh(&u, eps))
    }

    /// A sample with noise from torch's RNG.
    pub fn sample(&self) -> (Tensor, Tensor) {
        self.sample_with_noise(&self.mean.randn_like())
    }

    /// `log π` of the tanh of `u = μ + σ·eps`: the Gaussian log-density of `u` minus
    /// Σ log(1 − tanh²u), written as 2·(log 2 − u − softplus(−2u)) for stability.
    fn log_prob_pre_tanh(&self, u: &Tensor, eps: &Tensor) -> Tensor {
        let gaussian = (eps.square() * -0.5 - &self.log_std - HALF_LOG_2PI).sum_dim_intlist(-1, false, Kind::Float);
        let log_det = ((-u * 2.0).softplus() + u - LOG_2) * 2.0;
        gaussian + log_det.sum_dim_intlist(-1, false, Kind::Float)
    }

    /// The deterministic action tanh(μ).
    pub fn mode(&self) -> Tensor {
        self.mean.tanh()
    }
}

/// The actor network.
#[derive(Debug)]
pub struct Actor {
    trunk: Mlp,
    mean: nn::Linear,
    log_std: nn::Linear,
    log_std_range: (f64, f64),
    /// The trunk's `(weight [out, in], bias)` handles (the same variables as `trunk`'s), for
    /// the bf16 forward, which casts each of them.
    trunk_layers: Vec<(Tensor, Tensor)>,
    kind: Kind,
}

impl Actor {
    /// Builds it under `path`: `trunk.l{i}.*`, `mean.*`, `log_std.*`. Draws from torch's RNG.
    pub fn new(path: &nn::Path, obs_dim: i64, skill_dim: i64, hidden: &[i64], log_std_range: (f64, f64)) -> Self {
        let width = *hidden.last().expect("validated: at least one hidden layer");
        let trunk_cfg = MlpConfig { activate_output: true, ..MlpConfig::relu(&hidden[..hidden.len() - 1]) };
        let trunk = Mlp::new(&(path / "trunk"), obs_dim, width, &trunk_cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
        let head = |name: &str| {
            let mut l = nn::linear(path / name, width, skill_dim, Default::default());
            Init::XAVIER_UNIFORM.fill(&mut l.ws);
            if let Some(b) = l.bs.as_mut() {
                tch::no_grad(|| {
                    let _ = b.zero_();
                });
            }
            l
        };
        let trunk_layers = (0..hidden.len())
            .map(|i| {
                let layer = path / "trunk" / format!("l{i}");
                let get = |n: &str| layer.get(n).expect("Mlp's parameter names");
                (get("weight"), get("bias"))
            })
            .collect();
        Self { trunk, mean: head("mean"), log_std: head("log_std"), log_std_range, trunk_layers, kind: Kind::Float }
    }

    /// The same network computing in `precision` (which must be runnable here: see
    /// [`Precision::resolve`]).
    pub fn with_precision(self, precision: Precision) -> Self {
        Self { kind: precision.kind(), ..self }
    }

    /// The distribution at `s [B, S]`.
    pub fn dist(&self, s: &Tensor) -> TanhGaussian {
        let (lo, hi) = self.log_std_range;
        if self.kind == Kind::Float {
            let h = self.trunk.forward_t(s, false);
            return TanhGaussian { mean: h.apply(&self.mean), log_std: h.apply(&self.log_std).clamp(lo, hi) };
        }
        let dense = |x: &Tensor, w: &Tensor, b: &Tensor| linear_in(x, w, Some(b), self.kind);
        let h = self.trunk_layers.iter().fold(cast(s, self.kind), |h, (w, b)| dense(&h, w, b).relu());
        let head = |l: &nn::Linear| cast(&dense(&h, &l.ws, l.bs.as_ref().expect("heads have biases")), Kind::Float);
        TanhGaussian { mean: head(&self.mean), log_std: head(&self.log_std).clamp(lo, hi) }
    }
}
