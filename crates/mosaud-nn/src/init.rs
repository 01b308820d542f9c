//! Kernel initialisers matching Flax's `variance_scaling` family.
//!
//! tch stores a linear weight as `[out, in]`; fan_in = in, fan_out = out.

use tch::Tensor;

/// How a linear layer's weight is initialised (biases always start at 0, as in the reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// `variance_scaling(scale, "fan_avg", "uniform")`; scale 1 is xavier-uniform.
    VarianceScalingFanAvgUniform { scale: f64 },
    /// Flax's default `lecun_normal`: truncated normal (±2σ), variance 1/fan_in.
    LecunNormal,
}

impl Init {
    /// xavier-uniform (scale 1).
    pub const XAVIER_UNIFORM: Init = Init::VarianceScalingFanAvgUniform { scale: 1.0 };

    /// Fills `weight` (`[out, in]`) in place, drawing from torch's RNG.
    pub fn fill(&self, weight: &mut Tensor) {
        let size = weight.size();
        let (fan_out, fan_in) = (size[0] as f64, size[1] as f64);
        tch::no_grad(|| match *self {
            Init::VarianceScalingFanAvgUniform { scale } => {
                let limit = (3.0 * scale / ((fan_in + fan_out) / 2.0)).sqrt();
                let _ = weight.uniform_(-limit, limit);
            }
            Init::LecunNormal => {
                // JAX samples a standard normal truncated to ±2 (inverse-CDF method, as
                // torch's trunc_normal_) and rescales by that distribution's std (0.8796).
                let std = (1.0 / fan_in).sqrt() / 0.879_625_661_034_239_8;
                let bound = 0.954_499_736_103_641_6; // 2·Φ(2) − 1
                let _ = weight.uniform_(-bound, bound);
                let _ = weight.erfinv_();
                let _ = weight.g_mul_scalar_(std * std::f64::consts::SQRT_2);
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn xavier_limit_and_lecun_variance() {
        let mut w = Tensor::zeros([256, 38], (Kind::Float, Device::Cpu));
        Init::XAVIER_UNIFORM.fill(&mut w);
        let limit = (6.0f64 / (256.0 + 38.0)).sqrt();
        let max = w.abs().max().double_value(&[]);
        assert!(max <= limit && max > 0.9 * limit, "max {max}, limit {limit}");

        let mut w = Tensor::zeros([512, 400], (Kind::Float, Device::Cpu));
        Init::LecunNormal.fill(&mut w);
        let var = w.var(true).double_value(&[]);
        // Clipping at ±2σ then rescaling keeps the variance at 1/fan_in (within sampling error).
        assert!((var * 400.0 - 1.0).abs() < 0.05, "variance × fan_in = {}", var * 400.0);
    }
}
