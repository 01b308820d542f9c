//! A multilayer perceptron with the options the reference networks use.

use crate::init::Init;
use crate::precision::{Precision, cast, linear_in};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module, ModuleT};
use tch::{Kind, Tensor};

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

    /// The forward pass with its matmuls in `precision`; the output is fp32 either way.
    /// fp32 is exactly [`ModuleT::forward_t`]. bf16 casts the input and, at this call, every
    /// weight, bias and LayerNorm parameter from its fp32 master (autograd carries gradients
    /// back through the casts to the masters), keeps the activations bf16 between the layers
    /// (torch's CPU LayerNorm computes its statistics in fp32 for bf16 input) and casts the
    /// output to fp32. `precision` must be runnable here ([`Precision::resolve`]).
    pub fn forward_in(&self, xs: &Tensor, train: bool, precision: Precision) -> Tensor {
        if precision == Precision::Fp32 {
            return self.forward_t(xs, train);
        }
        let kind = precision.kind();
        let n = self.layers.len();
        let mut x = cast(xs, kind);
        for (i, (lin, norm)) in self.layers.iter().zip(&self.norms).enumerate() {
            x = linear_in(&x, &lin.ws, lin.bs.as_ref(), kind);
            if i + 1 < n || self.config.activate_output {
                if let Some(ln) = norm {
                    let (w, b) = (ln.ws.as_ref().map(|w| cast(w, kind)), ln.bs.as_ref().map(|b| cast(b, kind)));
                    let eps = self.config.layer_norm_eps.expect("a LayerNorm has its epsilon");
                    x = x.layer_norm(&ln.normalized_shape, w.as_ref(), b.as_ref(), eps, false);
                }
                x = self.activate(x);
                if self.config.dropout > 0.0 {
                    x = x.dropout(self.config.dropout, train);
                }
            }
        }
        cast(&x, Kind::Float)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::precision_check::relative_error;
    use tch::{Device, Kind};

    fn net(layer_norm_eps: Option<f64>) -> (nn::VarStore, Mlp) {
        tch::manual_seed(5);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = MlpConfig { layer_norm_eps, dropout: 0.1, ..MlpConfig::relu(&[64, 64]) };
        let mlp = Mlp::new(&vs.root(), 12, 3, &cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
        (vs, mlp)
    }

    #[test]
    fn forward_in_fp32_is_forward_t_and_bf16_is_close_with_fp32_gradients() {
        for eps in [None, Some(1e-6)] {
            let (vs, mlp) = net(eps);
            let x = Tensor::randn([40, 12], (Kind::Float, Device::Cpu));
            assert!(mlp.forward_in(&x, false, Precision::Fp32).equal(&mlp.forward_t(&x, false)));
            let (y32, y16) = (mlp.forward_t(&x, false), mlp.forward_in(&x, false, Precision::Bf16));
            assert_eq!(y16.kind(), Kind::Float);
            // A few bf16 roundings (u = 2⁻⁸) on the path, not a different function.
            let e = relative_error(&y16, &y32);
            assert!(e > 0.0 && e < 0.02, "eps {eps:?}: relative error {e}");
            y16.sum(Kind::Float).backward();
            for (name, t) in vs.variables() {
                assert_eq!(t.grad().kind(), Kind::Float, "{name}: the fp32 master gets the gradient");
                assert!(t.grad().abs().sum(Kind::Float).double_value(&[]) > 0.0, "{name}: no gradient");
            }
            // Dropout acts in training mode only, in either precision.
            assert!(!mlp.forward_in(&x, true, Precision::Bf16).equal(&y16));
        }
    }
}
