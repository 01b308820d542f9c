//! The tanh-space convention for skills (SUPE's `TanhConverter`).
//!
//! `to_tanh(z) = clip(tanh z, ±(1 - 1e-5))` and `from_tanh(ã) = atanh(clip(ã, ±(1 - 1e-5)))`,
//! which bounds |z| ≤ 6.10. Every trait in this crate takes and returns skills in tanh space.

use tch::Tensor;

/// Distance from ±1 kept so that `atanh` stays finite.
pub const TANH_EPS: f64 = 1e-5;

/// Raw Gaussian latent → tanh space. Works on any shape.
pub fn to_tanh(z: &Tensor) -> Tensor {
    z.tanh().clamp(-1.0 + TANH_EPS, 1.0 - TANH_EPS)
}

/// Tanh space → raw latent. Works on any shape.
pub fn from_tanh(skill: &Tensor) -> Tensor {
    skill.clamp(-1.0 + TANH_EPS, 1.0 - TANH_EPS).atanh()
}

/// Scalar version of [`to_tanh`], for code that handles skills as plain slices.
pub fn to_tanh_scalar(z: f64) -> f64 {
    z.tanh().clamp(-1.0 + TANH_EPS, 1.0 - TANH_EPS)
}

/// Scalar version of [`from_tanh`].
pub fn from_tanh_scalar(skill: f64) -> f64 {
    skill.clamp(-1.0 + TANH_EPS, 1.0 - TANH_EPS).atanh()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_bounds() {
        let z = Tensor::from_slice(&[-100.0f32, -1.0, 0.0, 0.5, 100.0]);
        let t = to_tanh(&z);
        let max = t.abs().max().double_value(&[]);
        assert!(max <= 1.0 - TANH_EPS + 1e-7, "tanh-space bound violated: {max}");
        let back = from_tanh(&t);
        let inner: Vec<f32> = Vec::try_from(back.narrow(0, 1, 3)).unwrap();
        assert!((inner[0] + 1.0).abs() < 1e-5 && inner[1].abs() < 1e-7 && (inner[2] - 0.5).abs() < 1e-5);
        // The clip bounds |z| by atanh(1 - 1e-5) ≈ 6.10 (f32 rounding gives slightly more).
        let zmax = back.abs().max().double_value(&[]);
        assert!(zmax > 5.9 && zmax < 6.2, "|z| bound: {zmax}");
        assert!((from_tanh_scalar(to_tanh_scalar(0.3)) - 0.3).abs() < 1e-12);
    }
}
