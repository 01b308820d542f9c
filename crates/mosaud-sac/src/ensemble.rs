//! The critic ensemble as one batched network: every layer's weights are `[E, in, out]` and
//! one `baddbmm` computes all E members at once (RLPD's `Ensemble` = vmap over critics).
//!
//! Member `e` is exactly `Dense → LayerNorm(eps) → ReLU` × hidden, then `Dense(1)`, with its
//! own parameters (its own LayerNorm scale and offset too), initialised as the reference's
//! critics: xavier-uniform kernels, zero biases, LayerNorm scale 1 and offset 0.
//!
//! In bf16 ([`Precision::Bf16`], issue 20) the fp32 parameters are cast at every forward
//! (autograd carries the gradients back to them) and the activations stay bf16 between the
//! layers: the matmuls run on the AMX units with fp32 accumulation, torch's CPU LayerNorm
//! computes its statistics in fp32 for bf16 input, and the output `[E, B]` is fp32, so the
//! losses and targets are fp32. Keeping the activations fp32 instead (casts around each
//! matmul) took 13.5 against 9.3 ms per ten-critic forward + backward in torch eager, for
//! the same error (docs/precision.md).

mod train;

use mosaud_nn::Precision;
use mosaud_nn::norm_relu;
use mosaud_nn::precision::cast;
use tch::nn::{self, Init};
use tch::{Kind, Tensor};

/// E critics `Q_e([s ‖ ã])`.
#[derive(Debug)]
pub struct CriticEnsemble {
    weights: Vec<Tensor>,
    biases: Vec<Tensor>,
    /// `(scale, offset)` per hidden layer, each `[E, 1, width]`; empty without LayerNorm.
    norms: Vec<(Tensor, Tensor)>,
    eps: f64,
    members: i64,
    /// Matmul and activation dtype (fp32 or bf16).
    kind: Kind,
}

impl CriticEnsemble {
    /// Builds `members` critics over inputs of width `input` under `path`. Parameter names:
    /// `l{i}.weight [E, in, out]`, `l{i}.bias [E, 1, out]`, `ln{i}.weight`, `ln{i}.bias`.
    /// Draws from torch's RNG.
    pub fn new(path: &nn::Path, input: i64, hidden: &[i64], members: usize, layer_norm_eps: Option<f64>) -> Self {
        let e = members as i64;
        let widths: Vec<i64> = hidden.iter().copied().chain(std::iter::once(1)).collect();
        let (mut weights, mut biases, mut norms) = (Vec::new(), Vec::new(), Vec::new());
        let mut width = input;
        for (i, &out) in widths.iter().enumerate() {
            // xavier-uniform per member: fan_in = in, fan_out = out.
            let limit = (6.0 / (width + out) as f64).sqrt();
            let layer = path / format!("l{i}");
            weights.push(layer.var("weight", &[e, width, out], Init::Uniform { lo: -limit, up: limit }));
            biases.push(layer.var("bias", &[e, 1, out], Init::Const(0.0)));
            if i + 1 < widths.len() && layer_norm_eps.is_some() {
                let norm = path / format!("ln{i}");
                norms.push((
                    norm.var("weight", &[e, 1, out], Init::Const(1.0)),
                    norm.var("bias", &[e, 1, out], Init::Const(0.0)),
                ));
            }
            width = out;
        }
        Self { weights, biases, norms, eps: layer_norm_eps.unwrap_or(0.0), members: e, kind: Kind::Float }
    }

    /// The same network computing in `precision` (which must be runnable here: see
    /// [`Precision::resolve`]).
    pub fn with_precision(self, precision: Precision) -> Self {
        Self { kind: precision.kind(), ..self }
    }

    /// Number of members E.
    pub fn members(&self) -> usize {
        self.members as usize
    }

    /// `x [B, in]` (shared by all members) or `[E, B, in]` (one input per member) → `[E, B]`.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_subset(x, None)
    }

    /// The members `members` (int64 indices, `[K]`) only: `x [B, in]` → `[K, B]`. Only their
    /// weights enter the computation (RLPD's `subsample_ensemble`), so a 2-of-10 target costs
    /// a fifth of the whole ensemble.
    pub fn forward_members(&self, x: &Tensor, members: &Tensor) -> Tensor {
        self.forward_subset(x, Some(members))
    }

    fn forward_subset(&self, x: &Tensor, members: Option<&Tensor>) -> Tensor {
        // Select the members first, then cast: a 2-of-10 target casts a fifth of the weights.
        let pick = |t: &Tensor| cast(&members.map_or_else(|| t.shallow_clone(), |m| t.index_select(0, m)), self.kind);
        let k = members.map_or(self.members, |m| m.size()[0]);
        let x = cast(x, self.kind);
        let mut h = match x.dim() {
            2 => x.unsqueeze(0).expand([k, -1, -1], false),
            3 => x,
            d => panic!("CriticEnsemble::forward: input of rank {d}, expected [B, in] or [E, B, in]"),
        };
        let last = self.weights.len() - 1;
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            h = pick(b).baddbmm(&h, &pick(w), 1.0, 1.0);
            if i < last {
                match self.norms.get(i) {
                    // bf16 without autograd (the planner's terminal value, the critic targets):
                    // one fused pass from the fp32 masters instead of three converting ones.
                    Some((scale, offset)) if self.kind == Kind::BFloat16 && norm_relu::applies(&h) => {
                        let pick32 = |t: &Tensor| members.map_or_else(|| t.shallow_clone(), |m| t.index_select(0, m));
                        norm_relu::norm_scale_shift_relu_(&h, &pick32(scale), &pick32(offset), self.eps);
                    }
                    Some((scale, offset)) => {
                        let width = h.size()[2];
                        let normed = h.layer_norm([width], None::<Tensor>, None::<Tensor>, self.eps, false);
                        // Per-member scale and offset in one pass (torch's LayerNorm shares them).
                        h = pick(offset).addcmul(&normed, &pick(scale)).relu_();
                    }
                    None => h = h.relu_(),
                }
            }
        }
        cast(&h.squeeze_dim(-1), Kind::Float)
    }

    /// `Q_e(s, ã)` for every member: `s [B,S]`, `skill [B,Z]` → `[E, B]`.
    pub fn q(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.forward(&Tensor::cat(&[s, skill], 1))
    }
}

/// The E members' mean Q-value, `[B]` (the actor's objective).
pub fn mean_over_members(q: &Tensor) -> Tensor {
    q.mean_dim(0, false, Kind::Float)
}
