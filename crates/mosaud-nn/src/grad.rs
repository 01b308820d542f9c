//! Storing gradients that hand-written backward passes computed (the fused GRU, the critic
//! ensemble's training pass) where `backward()` would have put them.

use tch::{Kind, Tensor};

/// Adds `g` into `p`'s gradient, creating it on first use (as `backward()` accumulates).
/// Outside `no_grad` the first time: tch cannot set `.grad` directly, so a backward of
/// ⟨p, g⟩ creates it, equal to g.
pub fn add_to_grad(p: &Tensor, g: &Tensor) {
    let mut grad = p.grad();
    if grad.defined() {
        tch::no_grad(|| {
            let _ = grad.g_add_(g);
        });
    } else {
        (p * g.detach()).sum(Kind::Float).backward();
    }
}

/// Sets `p`'s gradient to `g` (of any float dtype: converted in the copy), replacing what
/// it held; creates it on first use. One pass where zeroing and adding take two.
pub fn set_grad(p: &Tensor, g: &Tensor) {
    let mut grad = p.grad();
    if grad.defined() {
        tch::no_grad(|| {
            grad.copy_(g);
        });
    } else {
        (p * g.to_kind(p.kind()).detach()).sum(Kind::Float).backward();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn creates_accumulates_and_sets() {
        let p = Tensor::zeros([3], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let g = Tensor::from_slice(&[1.0f32, -2.0, 0.5]);
        add_to_grad(&p, &g);
        assert_eq!(Vec::<f32>::try_from(p.grad()).unwrap(), [1.0, -2.0, 0.5]);
        add_to_grad(&p, &g);
        assert_eq!(Vec::<f32>::try_from(p.grad()).unwrap(), [2.0, -4.0, 1.0]);
        set_grad(&p, &g.to_kind(Kind::BFloat16));
        assert_eq!(Vec::<f32>::try_from(p.grad()).unwrap(), [1.0, -2.0, 0.5]);
        let q = Tensor::zeros([3], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        set_grad(&q, &g);
        assert_eq!(Vec::<f32>::try_from(q.grad()).unwrap(), [1.0, -2.0, 0.5]);
    }
}
