//! A multilayer perceptron with the options the reference networks use.

use crate::init::Init;
use serde::{Deserialize, Serialize};
use tch::Tensor;
use tch::nn::{self, Module, ModuleT};

/// Hidden-layer non-linearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Relu,
    Tanh,
}

/// Shape and options of an [`Mlp`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    /// Widths of the hidden layers, in order.
    pub hidden: Vec<i64>,
    pub activation: Activation,
    /// LayerNorm after each hidden Dense (before the activation), with this epsilon.
    /// Flax uses 1e-6; torch's default 1e-5 would differ.
    pub layer_norm_eps: Option<f64>,
    /// Dropout probability after each hidden activation (training mode only).
    pub dropout: f64,
    /// Apply the activation (and dropout) after the output layer too.
    pub activate_output: bool,
}

impl MlpConfig {
    /// Plain ReLU MLP with the given hidden widths.
    pub fn relu(hidden: &[i64]) -> Self {
        Self {
            hidden: hidden.to_vec(),
            activation: Activation::Relu,
            layer_norm_eps: None,
            dropout: 0.0,
            activate_output: false,
        }
    }
}

/// `in → hidden… → out`, biases zero, weights from the given initialisers.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
    norms: Vec<Option<nn::LayerNorm>>,
    config: MlpConfig,
}

impl Mlp {
    /// Builds the network under `path`; hidden layers use `hidden_init`, the output layer
    /// `output_init`. Parameter names: `l{i}.weight`, `l{i}.bias`, `ln{i}.weight`, ….
    pub fn new(
        path: &nn::Path,
        input: i64,
        output: i64,
        config: &MlpConfig,
        hidden_init: Init,
        output_init: Init,
    ) -> Self {
        let mut layers = Vec::new();
        let mut norms = Vec::new();
        let mut width = input;
        let widths: Vec<i64> = config.hidden.iter().copied().chain(std::iter::once(output)).collect();
        for (i, &out) in widths.iter().enumerate() {
            let is_output = i + 1 == widths.len();
            let lin_cfg = nn::LinearConfig { bias: true, ..Default::default() };
            let mut lin = nn::linear(path / format!("l{i}"), width, out, lin_cfg);
            (if is_output { output_init } else { hidden_init }).fill(&mut lin.ws);
            if let Some(b) = lin.bs.as_mut() {
                tch::no_grad(|| {
                    let _ = b.zero_();
                });
            }
            layers.push(lin);
            let norm = match (is_output, config.layer_norm_eps) {
                (false, Some(eps)) => {
                    let c = nn::LayerNormConfig { eps, ..Default::default() };
                    Some(nn::layer_norm(path / format!("ln{i}"), vec![out], c))
                }
                _ => None,
            };
            norms.push(norm);
            width = out;
        }
        Self { layers, norms, config: config.clone() }
    }

    fn activate(&self, x: Tensor) -> Tensor {
        match self.config.activation {
            Activation::Relu => x.relu(),
            Activation::Tanh => x.tanh(),
        }
    }

    pub fn config(&self) -> &MlpConfig {
        &self.config
    }
}

impl ModuleT for Mlp {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        let n = self.layers.len();
        let mut x = xs.shallow_clone();
        for (i, (lin, norm)) in self.layers.iter().zip(&self.norms).enumerate() {
            x = lin.forward(&x);
            if i + 1 < n || self.config.activate_output {
                if let Some(ln) = norm {
                    x = ln.forward(&x);
                }
                x = self.activate(x);
                if self.config.dropout > 0.0 {
                    x = x.dropout(self.config.dropout, train);
                }
            }
        }
        x
    }
}
