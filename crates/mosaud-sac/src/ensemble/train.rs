//! The critic loss and its gradient by hand, for the bf16 ensemble on the CPU (issue 20):
//! the same function as autograd through [`CriticEnsemble::forward`], with each hidden
//! layer's LayerNorm + affine + ReLU one fused pass forward and one backward
//! (`mosaud_nn::norm_relu_grad`) instead of eager autograd's chain of converting passes.
//!
//! The matmuls are autograd's: bf16 operands cast from the fp32 masters once per step, f32
//! accumulation, products rounded to bf16 (the weight gradients too, as autograd's casts
//! do). The tails compute in f32 and round once per store, so this path rounds less than
//! eager bf16 (the tests bound both against fp32). fp32 keeps eager autograd, the
//! reference's arithmetic.

use super::CriticEnsemble;
use mosaud_nn::grad::set_grad;
use mosaud_nn::norm_relu_grad::{backward_, forward_saving};
use mosaud_nn::precision::cast;
use tch::{Device, Kind, Tensor};

impl CriticEnsemble {
    /// Whether [`CriticEnsemble::mse_backward`] can run: with LayerNorm, on the CPU (fp32 or
    /// bf16).
    pub fn can_train_fused(&self) -> bool {
        !self.norms.is_empty() && self.weights[0].device() == Device::Cpu
    }

    /// Whether the critic step uses [`CriticEnsemble::mse_backward`]: bf16 where it can run.
    /// (fp32 keeps eager autograd, the reference's arithmetic; the hand-written pass in fp32
    /// serves the tests, which check its algebra against autograd.)
    pub fn trains_fused(&self) -> bool {
        self.kind == Kind::BFloat16 && self.can_train_fused()
    }

    /// The critic loss mean over members and rows of (Q_e(x_b) − y_b)², for `x [B, in]` and
    /// `y [B]` f32, with every parameter's `.grad` set to its gradient (replacing what it
    /// held: no `zero_grad` needed). Returns the loss (a scalar) and Q `[E, B]`, f32, without
    /// autograd graphs. Only where [`CriticEnsemble::can_train_fused`]; not inside `no_grad`
    /// (the first call creates the gradients through autograd: [`set_grad`]).
    pub fn mse_backward(&self, x: &Tensor, y: &Tensor) -> (Tensor, Tensor) {
        assert!(self.can_train_fused(), "CriticEnsemble::mse_backward: with LayerNorm on the CPU only");
        let (loss, q, grads) = tch::no_grad(|| self.mse_gradients(x, y));
        for (p, g) in grads {
            set_grad(p, &g);
        }
        (loss, q)
    }

    /// (loss, Q, each parameter with its gradient: the weights' in the matmul dtype, as the
    /// products come, converted once in [`set_grad`]'s copy).
    fn mse_gradients(&self, x: &Tensor, y: &Tensor) -> (Tensor, Tensor, Vec<(&Tensor, Tensor)>) {
        let k = self.kind;
        let w: Vec<Tensor> = self.weights.iter().map(|t| cast(t, k)).collect();
        let bias: Vec<Tensor> = self.biases.iter().map(|t| cast(t, k)).collect();
        let last = w.len() - 1;

        // Forward, keeping every layer's input and each tail's row statistics.
        // The input copied per member (small): the first layer's weight-gradient product with
        // the expanded (batch-stride 0) operand measured ~25 % slower.
        let mut inputs = vec![cast(x, k).unsqueeze(0).expand([self.members, -1, -1], false).contiguous()];
        let mut saved = Vec::with_capacity(last);
        for (i, (scale, offset)) in self.norms.iter().enumerate() {
            let z = bias[i].baddbmm(&inputs[i], &w[i], 1.0, 1.0);
            let (h, s) = forward_saving(&z, scale, offset, self.eps);
            saved.push(s);
            inputs.push(h);
        }
        let q = cast(&bias[last].baddbmm(&inputs[last], &w[last], 1.0, 1.0), Kind::Float).squeeze_dim(-1);
        let diff = &q - y.unsqueeze(0);
        let loss = diff.square().mean(Kind::Float);

        // Backward from ∂loss/∂Q = 2(Q − y)/(E·B).
        let dq = (&diff * (2.0 / diff.numel() as f64)).unsqueeze(-1); // [E, B, 1]
        let dq_k = cast(&dq, k);
        let mut grads = vec![
            (&self.weights[last], inputs[last].transpose(1, 2).bmm(&dq_k)),
            (&self.biases[last], dq.sum_dim_intlist([1i64].as_slice(), true, Kind::Float)),
        ];
        let mut d = dq_k.bmm(&w[last].transpose(1, 2)); // ∂/∂ the last hidden output
        for i in (0..last).rev() {
            let (scale, offset) = &self.norms[i];
            let dz = d.contiguous(); // ∂/∂ the tail's output, then, in place, ∂/∂z
            let tail = backward_(&saved[i], scale, offset, &dz);
            grads.push((&self.weights[i], inputs[i].transpose(1, 2).bmm(&dz)));
            grads.extend([(&self.biases[i], tail.bias), (scale, tail.scale), (offset, tail.offset)]);
            if i > 0 {
                d = dz.bmm(&w[i].transpose(1, 2));
            }
        }
        (loss, q, grads)
    }
}
