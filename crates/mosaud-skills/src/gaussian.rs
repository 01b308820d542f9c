//! Diagonal-Gaussian log-density and KL, summed over the last dimension.

use tch::{Kind, Tensor};

const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

/// Σ_d log N(x_d | μ_d, σ_d) with σ = exp(log_std); broadcasts, reduces the last dim.
pub fn log_prob(x: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    let zs = (x - mean) * (-log_std).exp();
    (zs.square() * -0.5 - log_std - HALF_LOG_2PI).sum_dim_intlist([-1i64].as_slice(), false, Kind::Float)
}

/// Σ_d KL(N(μq, σq²) ‖ N(μp, σp²)) over the last dim.
pub fn kl(mean_q: &Tensor, log_std_q: &Tensor, mean_p: &Tensor, log_std_p: &Tensor) -> Tensor {
    let var_ratio = ((log_std_q - log_std_p) * 2.0).exp();
    let t = ((mean_q - mean_p) * (-log_std_p).exp()).square();
    ((var_ratio + t - 1.0) * 0.5 + log_std_p - log_std_q).sum_dim_intlist([-1i64].as_slice(), false, Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_normal_values() {
        let z = Tensor::zeros([1, 2], (Kind::Float, tch::Device::Cpu));
        let lp = log_prob(&z, &z, &z).double_value(&[0]);
        assert!((lp + 2.0 * HALF_LOG_2PI).abs() < 1e-6);
        let one = Tensor::ones([1, 2], (Kind::Float, tch::Device::Cpu));
        // KL(N(1,1) ‖ N(0,1)) = 0.5 per dim.
        assert!((kl(&one, &z, &z, &z).double_value(&[0]) - 1.0).abs() < 1e-6);
        assert!(kl(&one, &z, &one, &z).double_value(&[0]).abs() < 1e-7);
    }
}
