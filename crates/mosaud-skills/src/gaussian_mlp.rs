//! An MLP trunk with diagonal-Gaussian heads (jaxrl's `Normal` policy): the state prior and
//! the skill decoder.

use mosaud_nn::precision::{Precision, cast, linear_in};
use mosaud_nn::{Init, Mlp, MlpConfig};
use tch::nn::{self, Module, ModuleT};
use tch::{Kind, Tensor};

/// `x [.., in]` → `(mean [.., out], log_std [.., out])`, log_std clipped to `[min, max]`.
///
/// Trunk: Dense → ReLU per hidden width (ReLU after the last one too), xavier-uniform.
/// Heads: separate Dense layers initialised with variance scaling (`head_scale`, fan_avg,
/// uniform). All biases start at zero.
#[derive(Debug)]
pub struct GaussianMlp {
    trunk: Mlp,
    mean: nn::Linear,
    log_std: nn::Linear,
    log_std_min: f64,
    log_std_max: f64,
}

impl GaussianMlp {
    pub fn new(
        path: &nn::Path,
        input: i64,
        hidden: &[i64],
        output: i64,
        head_scale: f64,
        log_std_clip: (f64, f64),
    ) -> Self {
        let (last, inner) = hidden.split_last().expect("GaussianMlp needs at least one hidden layer");
        let cfg = MlpConfig { activate_output: true, ..MlpConfig::relu(inner) };
        let trunk = Mlp::new(&(path / "trunk"), input, *last, &cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
        let head = |name: &str| {
            let mut l = nn::linear(path / name, *last, output, Default::default());
            Init::VarianceScalingFanAvgUniform { scale: head_scale }.fill(&mut l.ws);
            if let Some(b) = l.bs.as_mut() {
                tch::no_grad(|| {
                    let _ = b.zero_();
                });
            }
            l
        };
        Self {
            trunk,
            mean: head("mean"),
            log_std: head("log_std"),
            log_std_min: log_std_clip.0,
            log_std_max: log_std_clip.1,
        }
    }

    pub fn forward(&self, x: &Tensor) -> (Tensor, Tensor) {
        let h = self.trunk.forward_t(x, false);
        (self.mean.forward(&h), self.log_std.forward(&h).clamp(self.log_std_min, self.log_std_max))
    }

    /// [`GaussianMlp::forward`] with its matmuls in `precision` (runnable here); the heads'
    /// outputs, and so the clip, are f32. fp32 is exactly `forward`.
    pub fn forward_in(&self, x: &Tensor, precision: Precision) -> (Tensor, Tensor) {
        if precision == Precision::Fp32 {
            return self.forward(x);
        }
        // The trunk's output is bf16-exact, so casting it back to bf16 rounds nothing.
        let h = self.trunk.forward_in(x, false, precision);
        let head = |l: &nn::Linear| dense_in(&h, l, precision);
        (head(&self.mean), head(&self.log_std).clamp(self.log_std_min, self.log_std_max))
    }
}

/// `x·Wᵀ + b` with `x` and the parameters cast to `precision`, the output in f32.
pub(crate) fn dense_in(x: &Tensor, l: &nn::Linear, precision: Precision) -> Tensor {
    cast(&linear_in(x, &l.ws, l.bs.as_ref(), precision.kind()), Kind::Float)
}
