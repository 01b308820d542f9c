//! A stacked bidirectional GRU over tch ops, in Flax `GRUCell` form.
//!
//! Gate equations (Flax `GRUCell` = torch `nn.GRU`, gate order r, z, n):
//!
//! ```text
//! r = σ(W_ir x + b_ir + W_hr h)        z = σ(W_iz x + b_iz + W_hz h)
//! n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))
//! h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! Flax's recurrent Dense layers for r and z have **no bias** (torch's `b_hr`, `b_hz` are
//! redundant with `b_ir`, `b_iz`), so the parameters are Flax's exactly: per layer, stacked
//! over the two directions (index 0 forward, 1 backward):
//! `w_ih [2, 3H, in]`, `w_hh [2, 3H, H]`, `b_ih [2, 3H]`, `b_hn [2, H]`.
//! [`BiGru::load_torch`] maps a torch `GRU(num_layers, bidirectional=True)` state onto them
//! (`b_ih ← b_ih + [b_hr, b_hz, 0]`, `b_hn ← b_hh[2H..]`), which is exact.
//!
//! Initialisation (Flax defaults): input kernels lecun-normal (truncated normal, fan_in),
//! each gate's recurrent kernel an independent orthogonal H×H matrix, biases zero.
//! The carry starts at zero; the backward direction reads the time-reversed sequence and its
//! outputs are re-reversed, so output t is `[fwd_t ‖ bwd_t]`.
//!
//! Two implementations of the same function: [`BiGru::forward`] over tch ops (autograd, any
//! device), and on the CPU the fused [`BiGru::forward_taped`] / [`BiGru::backward_taped`]
//! (module `fused`), which training uses.
//!
//! Speed of the autograd path: each layer does its input projection for all T steps and both
//! directions in one `bmm` (on the input and its time-reversed copy), then per step one
//! batched `bmm` for both directions; the first step skips the recurrent matmul (h = 0).
//! Slicing uses unbind/split/chunk, whose backward passes are single stack/cat ops (faster than
//! `nn.GRU`'s forward+backward in torch eager at B = 256; docs/log/).

mod fused;

pub use fused::GruTape;
use mosaud_nn::Init;
use mosaud_nn::precision::{Precision, cast, matmul_in};
use std::cell::RefCell;
use tch::{Kind, Tensor, nn};

/// One layer's parameters, both directions stacked on dim 0.
#[derive(Debug)]
struct Layer {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hn: Tensor,
}

/// `GRU(num_layers, bidirectional=True, batch_first=True)` with zero initial state.
#[derive(Debug)]
pub struct BiGru {
    layers: Vec<Layer>,
    hidden: i64,
    /// Work buffers of the fused path, handed back after each backward and reused by the next
    /// step (fresh multi-megabyte buffers every step cost page faults).
    pool: RefCell<Vec<Tensor>>,
}

/// Errors of loading torch weights; they name the tensor.
#[derive(Debug, thiserror::Error)]
pub enum GruLoadError {
    #[error("torch GRU state lacks `{0}`")]
    Missing(String),
    #[error("torch GRU tensor `{name}` has shape {got:?}, expected {want:?}")]
    Shape { name: String, got: Vec<i64>, want: Vec<i64> },
}

impl BiGru {
    /// Creates the parameters under `path` (`l{k}.w_ih`, `l{k}.w_hh`, `l{k}.b_ih`, `l{k}.b_hn`).
    pub fn new(path: &nn::Path, input: i64, hidden: i64, num_layers: usize) -> Self {
        let mut layers = Vec::with_capacity(num_layers);
        let mut width = input;
        for k in 0..num_layers {
            let p = path / format!("l{k}");
            let w_ih = p.zeros("w_ih", &[2, 3 * hidden, width]);
            let w_hh = p.zeros("w_hh", &[2, 3 * hidden, hidden]);
            let b_ih = p.zeros("b_ih", &[2, 3 * hidden]);
            let b_hn = p.zeros("b_hn", &[2, hidden]);
            tch::no_grad(|| {
                for d in 0..2 {
                    let mut wi = w_ih.get(d);
                    Init::LecunNormal.fill(&mut wi);
                    for g in 0..3 {
                        let q = tch::nn::init::init(
                            tch::nn::Init::Orthogonal { gain: 1.0 },
                            &[hidden, hidden],
                            w_hh.device(),
                        );
                        w_hh.get(d).narrow(0, g * hidden, hidden).copy_(&q);
                    }
                }
            });
            layers.push(Layer { w_ih, w_hh, b_ih, b_hn });
            width = 2 * hidden;
        }
        Self { layers, hidden, pool: RefCell::new(Vec::new()) }
    }

    /// Hidden width per direction.
    pub fn hidden(&self) -> i64 {
        self.hidden
    }

    /// `x [B, T, in]` → `[B, T, 2H]` (last layer, forward ‖ backward per step).
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_in(x, Precision::Fp32)
    }

    /// [`BiGru::forward`] with its matmuls in `precision` (runnable here): in bf16 the input,
    /// the states and the weights are cast at the matmuls, whose outputs are cast back to
    /// f32; biases, gates and states are f32. fp32 is exactly `forward`.
    pub fn forward_in(&self, x: &Tensor, precision: Precision) -> Tensor {
        let mut x = x.shallow_clone();
        for layer in &self.layers {
            x = self.layer_forward(layer, &x, precision.kind());
        }
        x
    }

    fn layer_forward(&self, l: &Layer, x: &Tensor, kind: Kind) -> Tensor {
        let (b, t, input) = x.size3().expect("BiGru::forward: input must be [B, T, in]");
        let (hd, h3) = (self.hidden, 3 * self.hidden);
        // The backward direction reads time reversed: reverse its copy of the (small) input
        // once, then one bmm gives both directions' input gates for every step, already in
        // step order: gates[k] = [fwd at t = k, bwd at t = T−1−k].
        let x2 = Tensor::stack(&[x.shallow_clone(), x.flip([1])], 0).reshape([2, b * t, input]);
        let gi = matmul_in(&x2, &cast(&l.w_ih, kind).transpose(1, 2), kind) + l.b_ih.unsqueeze(1); // [2, B·T, 3H]
        // unbind/split/chunk rather than select/narrow: their backward is one stack/cat,
        // where select/narrow would materialise a zero tensor of the full input per slice.
        let steps = gi.view([2, b, t, h3]).unbind(2); // T × [2, B, 3H]
        let w_hh_t = cast(&l.w_hh, kind).transpose(1, 2); // [2, H, 3H]
        let b_hn = l.b_hn.unsqueeze(1); // [2, 1, H]
        let t = t as usize;
        let mut h: Option<Tensor> = None;
        let (mut fwd, mut bwd) = (Vec::with_capacity(t), Vec::with_capacity(t));
        for step in &steps {
            let g = step.split_with_sizes([2 * hd, hd], 2);
            let (g_rz, g_n) = (&g[0], &g[1]);
            let new_h = match &h {
                None => {
                    // h = 0: W_h·h vanishes, only b_hn remains.
                    let rz = g_rz.sigmoid().chunk(2, 2);
                    let n = (g_n + &rz[0] * &b_hn).tanh();
                    (1.0 - &rz[1]) * n
                }
                Some(h) => {
                    let gh = matmul_in(h, &w_hh_t, kind).split_with_sizes([2 * hd, hd], 2); // [2, B, 3H]
                    let rz = (g_rz + &gh[0]).sigmoid().chunk(2, 2);
                    let n = (g_n + &rz[0] * (&gh[1] + &b_hn)).tanh();
                    // (1 − z)·n + z·h, written with one fewer temporary.
                    &n + &rz[1] * (h - &n)
                }
            };
            let dirs = new_h.unbind(0);
            fwd.push(dirs[0].shallow_clone());
            bwd.push(dirs[1].shallow_clone());
            h = Some(new_h);
        }
        // Output t = [fwd_t ‖ bwd_t], where the backward state for time t was computed at
        // step T−1−t.
        let per_t: Vec<Tensor> = (0..t).map(|k| Tensor::cat(&[&fwd[k], &bwd[t - 1 - k]], 1)).collect();
        Tensor::stack(&per_t, 1) // [B, T, 2H]
    }

    /// Copies torch `nn.GRU(bidirectional=True)` weights (`weight_ih_l{k}[_reverse]`, …) in.
    pub fn load_torch(&mut self, state: &[(String, Tensor)]) -> Result<(), GruLoadError> {
        let find = |name: &str| -> Result<&Tensor, GruLoadError> {
            state.iter().find(|(n, _)| n == name).map(|(_, t)| t).ok_or_else(|| GruLoadError::Missing(name.into()))
        };
        let hd = self.hidden;
        for (k, l) in self.layers.iter_mut().enumerate() {
            for (d, suffix) in [(0i64, ""), (1, "_reverse")] {
                let get = |base: &str, want: &[i64]| -> Result<Tensor, GruLoadError> {
                    let name = format!("{base}_l{k}{suffix}");
                    let t = find(&name)?;
                    if t.size() != want {
                        return Err(GruLoadError::Shape { name, got: t.size(), want: want.to_vec() });
                    }
                    Ok(t.to_kind(Kind::Float))
                };
                let input = l.w_ih.size()[2];
                let w_ih = get("weight_ih", &[3 * hd, input])?;
                let w_hh = get("weight_hh", &[3 * hd, hd])?;
                let b_ih = get("bias_ih", &[3 * hd])?;
                let b_hh = get("bias_hh", &[3 * hd])?;
                let folded = &b_ih
                    + Tensor::cat(&[b_hh.narrow(0, 0, 2 * hd), Tensor::zeros([hd], (Kind::Float, b_hh.device()))], 0);
                tch::no_grad(|| {
                    l.w_ih.get(d).copy_(&w_ih);
                    l.w_hh.get(d).copy_(&w_hh);
                    l.b_ih.get(d).copy_(&folded);
                    l.b_hn.get(d).copy_(&b_hh.narrow(0, 2 * hd, hd));
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn init_follows_flax_defaults_and_shapes() {
        let vs = nn::VarStore::new(Device::Cpu);
        let g = BiGru::new(&(vs.root() / "gru"), 10, 16, 2);
        let l1 = &g.layers[1];
        assert_eq!(l1.w_ih.size(), vec![2, 48, 32]);
        // Each gate block of each direction is orthogonal: Wᵀ W = I.
        let blk = l1.w_hh.get(1).narrow(0, 16, 16);
        let eye = Tensor::eye(16, (Kind::Float, Device::Cpu));
        let err = (blk.tr().matmul(&blk) - eye).abs().max().double_value(&[]);
        assert!(err < 1e-5, "recurrent block not orthogonal: {err}");
        assert_eq!(l1.b_ih.abs().sum(Kind::Float).double_value(&[]), 0.0);
        let y = g.forward(&Tensor::randn([3, 4, 10], (Kind::Float, Device::Cpu)));
        assert_eq!(y.size(), vec![3, 4, 32]);
    }

    #[test]
    fn fused_forward_and_backward_equal_autograd() {
        // One thread: the cell rows run inline; two: split over torch's OpenMP team.
        for threads in [1, 2] {
            tch::set_num_threads(threads);
            fused_equals_autograd(threads);
        }
    }

    fn fused_equals_autograd(threads: i32) {
        // Two identical GRUs: the fused one starts without gradients (first-use path).
        tch::manual_seed(3);
        let make = |vs: &nn::VarStore| {
            let g = BiGru::new(&(vs.root() / "gru"), 10, 16, 2);
            // Non-zero biases so every gradient term is exercised.
            tch::no_grad(|| {
                for l in &g.layers {
                    l.b_ih.shallow_clone().copy_(&(Tensor::randn_like(&l.b_ih) * 0.3));
                    l.b_hn.shallow_clone().copy_(&(Tensor::randn_like(&l.b_hn) * 0.3));
                }
            });
            g
        };
        let (vs_ref, vs) = (nn::VarStore::new(Device::Cpu), nn::VarStore::new(Device::Cpu));
        let (g_ref, g) = (make(&vs_ref), make(&vs));
        tch::no_grad(|| {
            for (a, b) in g.layers.iter().zip(&g_ref.layers) {
                for (dst, src) in [(&a.w_ih, &b.w_ih), (&a.w_hh, &b.w_hh), (&a.b_ih, &b.b_ih), (&a.b_hn, &b.b_hn)] {
                    dst.shallow_clone().copy_(src);
                }
            }
        });
        let x = Tensor::randn([5, 4, 10], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let w = Tensor::randn([5, 4, 32], (Kind::Float, Device::Cpu));
        // Autograd reference.
        let y_ref = g_ref.forward(&x);
        (&y_ref * &w).sum(Kind::Float).backward();
        let params_of = |g: &BiGru| -> Vec<Tensor> {
            g.layers.iter().flat_map(|l| [&l.w_ih, &l.w_hh, &l.b_ih, &l.b_hn]).map(|p| p.shallow_clone()).collect()
        };
        let ref_grads: Vec<Tensor> = params_of(&g_ref).iter().map(|p| p.grad()).collect();
        let dx_ref = x.grad();
        let params = params_of(&g);
        assert!(params.iter().all(|p| !p.grad().defined()));
        // Fused.
        let (y, tape) = g.forward_taped(&x);
        let max_diff = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
        assert!(max_diff(&y, &y_ref) < 1e-6, "{threads} threads: forward differs by {}", max_diff(&y, &y_ref));
        let dx = g.backward_taped(tape, &w);
        assert!(max_diff(&dx, &dx_ref) < 1e-5, "{threads} threads: dx differs by {}", max_diff(&dx, &dx_ref));
        for (k, (p, want)) in params.iter().zip(&ref_grads).enumerate() {
            let d = max_diff(&p.grad(), want);
            assert!(d < 1e-5, "{threads} threads: parameter {k} gradient differs by {d}");
        }
        // A second backward accumulates into the existing gradients (in place), as autograd does.
        let (_, tape) = g.forward_taped(&x);
        let _ = g.backward_taped(tape, &w);
        for (k, (p, want)) in params.iter().zip(&ref_grads).enumerate() {
            let d = max_diff(&p.grad(), &(want * 2.0));
            assert!(d < 2e-5, "{threads} threads: accumulated gradient {k} differs by {d}");
        }
    }
}
