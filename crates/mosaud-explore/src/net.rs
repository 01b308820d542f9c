//! The network shape r̂, m̂ and both RND networks share (`reference-algorithm.md` §4), and
//! the all-or-nothing checkpoint load their models use.

use mosaud_core::CheckpointError;
use mosaud_core::state::StateReader;
use mosaud_nn::{Init, Mlp, MlpConfig};
use tch::nn::{self, ModuleT};
use tch::{Device, Tensor};

/// `[s ‖ ã] → Dense → ReLU → … → Dense → ReLU → Dense(out)`: ReLU after *every* hidden layer
/// (Flax `MLP(activate_final=True)` under `StateActionValue` / `StateActionFeature`), no
/// LayerNorm, xavier-uniform kernels and zero biases everywhere, the output layer included.
#[derive(Debug)]
pub struct StateActionNet {
    vs: nn::VarStore,
    mlp: Mlp,
}

impl StateActionNet {
    /// A fresh network under `name` (parameters `{name}.l{i}.weight` / `.bias`), drawing its
    /// weights from torch's RNG.
    pub fn new(name: &str, input: i64, hidden: &[i64], output: i64, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let cfg = MlpConfig::relu(hidden);
        let mlp = Mlp::new(&(vs.root() / name), input, output, &cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
        Self { vs, mlp }
    }

    /// `s [B,S]`, `skill [B,Z]` (tanh space) → `[B,out]`, with gradients.
    pub fn forward(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        self.mlp.forward_t(&Tensor::cat(&[s, skill], -1), false)
    }

    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    pub fn var_store_mut(&mut self) -> &mut nn::VarStore {
        &mut self.vs
    }

    /// The parameters by name, sorted (handles to the live tensors).
    pub fn parameters(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }
}

/// Checks that every tensor of `state` (names as a component's `state_tensors`, under the
/// reader's current prefix) is present with its shape, so that a load can then copy without
/// failing half way.
pub(crate) fn check_all(reader: &StateReader, state: &[(String, Tensor)]) -> Result<(), CheckpointError> {
    for (name, t) in state {
        reader.get_shaped(name, &t.size())?;
    }
    Ok(())
}
