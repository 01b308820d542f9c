//! The network shape r̂, m̂ and both RND networks share (`reference-algorithm.md` §4).

use mosaud_nn::precision::Precision;
use mosaud_nn::{Init, Mlp, MlpConfig};
use tch::nn;
use tch::{Device, Tensor};

/// `[s ‖ ã] → Dense → ReLU → … → Dense → ReLU → Dense(out)`: ReLU after *every* hidden layer
/// (Flax `MLP(activate_final=True)` under `StateActionValue` / `StateActionFeature`), no
/// LayerNorm, xavier-uniform kernels and zero biases everywhere, the output layer included.
#[derive(Debug)]
pub struct StateActionNet {
    vs: nn::VarStore,
    mlp: Mlp,
    /// What the matmuls compute in (runnable here: [`Precision::resolve`]).
    precision: Precision,
}

impl StateActionNet {
    /// A fresh network under `name` (parameters `{name}.l{i}.weight` / `.bias`), drawing its
    /// weights from torch's RNG.
    pub fn new(name: &str, input: i64, hidden: &[i64], output: i64, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let cfg = MlpConfig::relu(hidden);
        let mlp = Mlp::new(&(vs.root() / name), input, output, &cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
        Self { vs, mlp, precision: Precision::Fp32 }
    }

    /// The same network computing in `precision` (which must be runnable here).
    pub fn with_precision(self, precision: Precision) -> Self {
        Self { precision, ..self }
    }

    /// `s [B,S]`, `skill [B,Z]` (tanh space) → `[B,out]` fp32, with gradients (to the fp32
    /// masters in either precision: [`Mlp::forward_in`]).
    pub fn forward(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.mlp.forward_in(&Tensor::cat(&[s, skill], -1), false, self.precision)
    }

    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    pub fn var_store_mut(&mut self) -> &mut nn::VarStore {
        &mut self.vs
    }

    /// The parameters by name, sorted (handles to the live tensors).
    pub fn parameters(&self) -> Vec<(String, Tensor)> {
        mosaud_core::state::var_store_tensors(&self.vs, "")
    }
}
