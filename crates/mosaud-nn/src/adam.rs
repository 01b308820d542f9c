//! Adam / AdamW with inspectable, checkpointable state.
//!
//! tch's `nn::Optimizer` hides its moment buffers, so a resumed run could not continue with
//! the same optimiser state. This implementation keeps `(m, v, step)` as plain tensors that
//! its [`Checkpointable`] implementation moves in and out of a checkpoint.
//!
//! The update is torch's `_single_tensor_adam` op for op (and therefore optax's `adam` /
//! `adamw`, which compute the same quantity):
//!
//! ```text
//! t ← t + 1
//! p ← p · (1 − lr·wd)                         (AdamW only: decoupled weight decay)
//! m ← lerp(m, g, 1 − β1)
//! v ← β2·v + (1 − β2)·g²
//! p ← p − lr/(1 − β1^t) · m / (sqrt(v)/sqrt(1 − β2^t) + ε)
//! ```
//!
//! Parameters without a gradient in a step are skipped (their moments and decay untouched),
//! as torch does for `p.grad is None`. Note that tch's `zero_grad` zeroes gradients in place
//! rather than dropping them, so once a parameter has had a gradient it keeps being updated
//! (by its momentum), as torch with `zero_grad(set_to_none=False)`.
//!
//! **Speed.** When all parameters share one device and dtype, [`Adam::new`] moves them into
//! one flat buffer (`set_data`, so every handle to them, the `VarStore`'s included, sees the
//! same storage) and keeps `m`, `v` flat too. On the CPU (f32) a step is one fused Rust pass
//! per parameter over those buffers, large parameters split over torch's OpenMP team
//! ([`crate::omp`]); elsewhere (CUDA) one gradient `cat` plus eight whole-buffer tensor ops
//! instead of eight ops per parameter. The per-parameter tensor path
//! remains for steps where some gradient is missing. An `Adam` owns its parameters'
//! storage: build one per parameter set.

use crate::tensor_memory::{f32_slice, is_cpu_f32, raw_rows};
use mosaud_core::CheckpointError;
use mosaud_core::state::{Checkpointable, StateReader, u64_tensor};
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor, nn};

/// Parameters at least this long are updated on torch's OpenMP team (`omp`); below it the
/// fork/join costs more than the pass.
const PARALLEL_MIN_LEN: usize = 1 << 15;

/// Hyperparameters; defaults are torch's and optax's (lr = 3e-4 as every reference optimiser).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate.
    #[serde(default = "default_lr")]
    pub lr: f64,
    /// First-moment decay β1.
    #[serde(default = "default_beta1")]
    pub beta1: f64,
    /// Second-moment decay β2.
    #[serde(default = "default_beta2")]
    pub beta2: f64,
    /// ε added to the denominator (outside the square root, as torch and optax).
    #[serde(default = "default_eps")]
    pub eps: f64,
    /// Decoupled (AdamW) weight decay; 0 gives plain Adam.
    #[serde(default)]
    pub weight_decay: f64,
}

fn default_lr() -> f64 {
    3e-4
}
fn default_beta1() -> f64 {
    0.9
}
fn default_beta2() -> f64 {
    0.999
}
fn default_eps() -> f64 {
    1e-8
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self { lr: default_lr(), beta1: default_beta1(), beta2: default_beta2(), eps: default_eps(), weight_decay: 0.0 }
    }
}

/// Adam over a fixed, named set of parameters.
pub struct Adam {
    config: AdamConfig,
    names: Vec<String>,
    params: Vec<Tensor>,
    /// Per-parameter views into `m_flat` / `v_flat`.
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    m_flat: Tensor,
    v_flat: Tensor,
    /// All parameters as one buffer, when they could be flattened.
    p_flat: Option<Tensor>,
    /// Use the fused CPU pass when possible (off only in the test that compares the paths).
    fused_cpu: bool,
    step: u64,
}

impl std::fmt::Debug for Adam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Adam")
            .field("config", &self.config)
            .field("params", &self.names.len())
            .field("step", &self.step)
            .finish()
    }
}

/// Splits a flat buffer into views shaped like `like`.
fn views(flat: &Tensor, like: &[Tensor]) -> Vec<Tensor> {
    let mut off = 0;
    like.iter()
        .map(|p| {
            let n = p.numel() as i64;
            let v = flat.narrow(0, off, n).view(p.size().as_slice());
            off += n;
            v
        })
        .collect()
}

impl Adam {
    /// Optimises every trainable variable of `vs`, in name order (so state tensors line up
    /// across runs regardless of creation order).
    pub fn new(vs: &nn::VarStore, config: AdamConfig) -> Self {
        let mut named: Vec<(String, Tensor)> = vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        Self::from_named(named, config)
    }

    /// Optimises the given named parameters (leaf tensors with `requires_grad`).
    pub fn from_named(named: Vec<(String, Tensor)>, config: AdamConfig) -> Self {
        let (names, mut params): (Vec<String>, Vec<Tensor>) = named.into_iter().unzip();
        let total: i64 = params.iter().map(|p| p.numel() as i64).sum();
        let (device, kind) = params.first().map_or((tch::Device::Cpu, Kind::Float), |p| (p.device(), p.kind()));
        let uniform = params.iter().all(|p| p.device() == device && p.kind() == kind);
        let p_flat = uniform.then(|| {
            let flat = Tensor::zeros([total], (kind, device));
            let targets = views(&flat, &params);
            tch::no_grad(|| {
                for (p, mut t) in params.iter_mut().zip(targets) {
                    t.copy_(p);
                    p.set_data(&t);
                }
            });
            flat
        });
        let m_flat = Tensor::zeros([total], (kind, device));
        let v_flat = Tensor::zeros([total], (kind, device));
        let (m, v) = (views(&m_flat, &params), views(&v_flat, &params));
        Self { config, names, params, m, v, m_flat, v_flat, p_flat, fused_cpu: true, step: 0 }
    }

    pub fn config(&self) -> &AdamConfig {
        &self.config
    }

    /// Changes the learning rate (schedules).
    pub fn set_lr(&mut self, lr: f64) {
        self.config.lr = lr;
    }

    /// Number of updates applied so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Clears the gradients of every parameter.
    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            p.zero_grad();
        }
    }

    /// Zeroes gradients, back-propagates `loss`, applies one update.
    pub fn backward_step(&mut self, loss: &Tensor) {
        self.zero_grad();
        loss.backward();
        self.step();
    }

    /// torch's update for one (flat or single) tensor.
    fn update(
        c: &AdamConfig,
        p: &mut Tensor,
        m: &mut Tensor,
        v: &mut Tensor,
        g: &Tensor,
        step_size: f64,
        bias2_sqrt: f64,
    ) {
        if c.weight_decay != 0.0 {
            let _ = p.g_mul_scalar_(1.0 - c.lr * c.weight_decay);
        }
        let _ = m.lerp_(g, 1.0 - c.beta1);
        let _ = v.g_mul_scalar_(c.beta2);
        let _ = v.addcmul_(&(g * (1.0 - c.beta2)), g);
        let mut denom = v.sqrt();
        let _ = denom.g_div_scalar_(bias2_sqrt);
        let _ = denom.g_add_scalar_(c.eps);
        let _ = p.addcdiv_(&(&*m * -step_size), &denom);
    }

    /// The same update in one pass over contiguous f32 CPU buffers (the tensor path makes ~9
    /// passes, which dominate on a memory-bound CPU).
    fn update_cpu(c: &AdamConfig, p: &Tensor, m: &Tensor, v: &Tensor, g: &Tensor, step_size: f64, bias2_sqrt: f64) {
        let g = if g.is_contiguous() { g.shallow_clone() } else { g.contiguous() };
        // SAFETY: `p`, `m`, `v` are disjoint views into this optimiser's own flat buffers, used
        // below only through these rows; `g` lives in another allocation and is only read.
        // Nothing else reads, writes or reallocates any of them during the step (`&mut self`,
        // under `no_grad`, and the rows' last use is inside this function).
        let (p, m, v) = unsafe { (raw_rows(p), raw_rows(m), raw_rows(v)) };
        // SAFETY: as above: nothing writes to the gradient during the step.
        let g = unsafe { f32_slice(&g) };
        assert!([p.len(), m.len(), v.len()] == [g.len(); 3], "Adam: gradient size differs from its parameter's");
        let decay = (1.0 - c.lr * c.weight_decay) as f32;
        let (w1, b2, w2, eps) = ((1.0 - c.beta1) as f32, c.beta2 as f32, (1.0 - c.beta2) as f32, c.eps as f32);
        let (ss, bc) = (step_size as f32, bias2_sqrt as f32);
        let update = |range: std::ops::Range<usize>| {
            // SAFETY: the parts handed out by `parallel_chunks` (or the whole) are disjoint.
            let (p, m, v) = unsafe {
                (p.row(range.start, range.len()), m.row(range.start, range.len()), v.row(range.start, range.len()))
            };
            for (((p, m), v), &g) in p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(&g[range]) {
                // torch's op order: decay, lerp (self + w·(end − self) for w < 0.5), mul +
                // addcmul, sqrt / bias + eps, addcdiv.
                *m += w1 * (g - *m);
                *v = *v * b2 + (g * w2) * g;
                let denom = v.sqrt() / bc + eps;
                *p = *p * decay + (*m * -ss) / denom;
            }
        };
        // Elementwise, so splitting over torch's OpenMP team gives the same bits; small
        // tensors are not worth waking the team for.
        if g.len() >= PARALLEL_MIN_LEN {
            crate::omp::parallel_chunks(g.len(), &update);
        } else {
            update(0..g.len());
        }
    }

    /// Applies one update with the gradients currently stored in the parameters.
    pub fn step(&mut self) {
        self.step += 1;
        let c = self.config.clone();
        let t = self.step as i32;
        let bias1 = 1.0 - c.beta1.powi(t);
        let bias2_sqrt = (1.0 - c.beta2.powi(t)).sqrt();
        let step_size = c.lr / bias1;
        let grads: Vec<Tensor> = self.params.iter().map(|p| p.grad()).collect();
        tch::no_grad(|| {
            // CPU fast path: one fused pass per parameter over the flat buffers' views.
            if self.fused_cpu && self.p_flat.is_some() && self.params.first().is_some_and(is_cpu_f32) {
                for (((p, m), v), g) in self.params.iter().zip(&self.m).zip(&self.v).zip(&grads) {
                    if g.defined() && is_cpu_f32(g) {
                        Self::update_cpu(&c, p, m, v, g, step_size, bias2_sqrt);
                    } else if g.defined() {
                        let (mut p, mut m, mut v) = (p.shallow_clone(), m.shallow_clone(), v.shallow_clone());
                        Self::update(&c, &mut p, &mut m, &mut v, &g.to_kind(Kind::Float), step_size, bias2_sqrt);
                    }
                }
                return;
            }
            if let Some(p_flat) = self.p_flat.as_mut().filter(|_| grads.iter().all(Tensor::defined)) {
                let flat: Vec<Tensor> = grads.iter().map(|g| g.reshape([-1])).collect();
                let g = Tensor::cat(&flat, 0);
                Self::update(&c, p_flat, &mut self.m_flat, &mut self.v_flat, &g, step_size, bias2_sqrt);
                return;
            }
            for (((p, m), v), g) in self.params.iter_mut().zip(&mut self.m).zip(&mut self.v).zip(&grads) {
                if g.defined() {
                    Self::update(&c, p, m, v, g, step_size, bias2_sqrt);
                }
            }
        });
    }
}

/// The state as `m.{param}`, `v.{param}` and `step` (a 1-element int64 tensor).
impl Checkpointable for Adam {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::with_capacity(2 * self.names.len() + 1);
        for ((n, m), v) in self.names.iter().zip(&self.m).zip(&self.v) {
            out.push((format!("m.{n}"), m.shallow_clone()));
            out.push((format!("v.{n}"), v.shallow_clone()));
        }
        out.push(("step".into(), u64_tensor(self.step)));
        out
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        let step = reader.get_u64("step")?;
        let names: Vec<(String, String)> = self.names.iter().map(|n| (format!("m.{n}"), format!("v.{n}"))).collect();
        let mut pairs: Vec<(&str, &mut Tensor)> = Vec::with_capacity(2 * names.len());
        for (((mn, vn), m), v) in names.iter().zip(self.m.iter_mut()).zip(self.v.iter_mut()) {
            pairs.push((mn, m));
            pairs.push((vn, v));
        }
        reader.copy_all(&mut pairs)?;
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn state_round_trips_and_errors_name_the_tensor() {
        let vs = nn::VarStore::new(Device::Cpu);
        let w = vs.root().randn("w", &[3, 2], 0.0, 1.0);
        let mut a = Adam::new(&vs, AdamConfig::default());
        a.backward_step(&(&w * &w).sum(Kind::Float));
        a.backward_step(&w.sum(Kind::Float));
        let state = || -> Vec<(String, Tensor)> {
            a.state_tensors().into_iter().map(|(n, t)| (format!("opt.{n}"), t)).collect()
        };
        let vs2 = nn::VarStore::new(Device::Cpu);
        let _ = vs2.root().randn("w", &[3, 2], 0.0, 1.0);
        let mut b = Adam::new(&vs2, AdamConfig::default());
        let path = std::path::Path::new("ckpt.safetensors");
        let mut r = StateReader::new(path, state());
        r.scoped("opt.", |r| b.load_state(r)).unwrap();
        assert_eq!(b.step_count(), 2);
        assert!(b.m[0].equal(&a.m[0]) && b.v[0].equal(&a.v[0]));
        let mut r = StateReader::new(path, state().into_iter().skip(1).collect());
        let e = r.scoped("opt.", |r| b.load_state(r)).unwrap_err().to_string();
        assert!(e.contains("opt.m.w") && e.contains("ckpt.safetensors"), "{e}");
    }

    #[test]
    fn fused_cpu_pass_equals_the_tensor_ops() {
        // One draw shared by both paths: torch's RNG is global and the tests beside this one
        // draw from it too, so reseeding per path would race (it did, in CI).
        // w is above PARALLEL_MIN_LEN, so with two threads its update is split over torch's
        // OpenMP team; b stays on the inline path.
        tch::set_num_threads(2);
        let w0 = Tensor::randn([64, 533], (Kind::Float, Device::Cpu));
        assert!(w0.numel() >= PARALLEL_MIN_LEN);
        let b0 = Tensor::randn([533], (Kind::Float, Device::Cpu));
        let x = Tensor::randn([16, 64], (Kind::Float, Device::Cpu)) * 0.2;
        let run = |fused: bool| {
            let vs = nn::VarStore::new(Device::Cpu);
            let w = vs.root().var_copy("w", &w0);
            let b = vs.root().var_copy("b", &b0);
            let mut opt = Adam::new(&vs, AdamConfig { lr: 1e-2, weight_decay: 0.1, ..Default::default() });
            opt.fused_cpu = fused;
            for _ in 0..4 {
                opt.backward_step(&(x.matmul(&w) + &b).tanh().square().sum(Kind::Float));
            }
            (w.copy(), b.copy(), opt.v_flat.copy())
        };
        let (a, b) = (run(true), run(false));
        for (x, y) in [(&a.0, &b.0), (&a.1, &b.1), (&a.2, &b.2)] {
            let d = (x - y).abs().max().double_value(&[]);
            assert!(d < 1e-6, "paths differ by {d}");
        }
    }

    #[test]
    fn flattened_parameters_stay_shared_with_the_var_store() {
        let vs = nn::VarStore::new(Device::Cpu);
        let a = vs.root().randn("a", &[4], 0.0, 1.0);
        let b = vs.root().randn("b", &[2, 2], 0.0, 1.0);
        let mut opt = Adam::new(&vs, AdamConfig { lr: 0.1, ..Default::default() });
        let before = vs.variables()["b"].copy();
        opt.backward_step(&((&a * 2.0).sum(Kind::Float) + (&b * &b).sum(Kind::Float)));
        // The update reached the tensors the VarStore hands out and the originals.
        let after = &vs.variables()["b"];
        assert!(!after.equal(&before));
        assert!(after.equal(&b));
        // A parameter that never had a gradient: the per-parameter path leaves it untouched.
        let vs = nn::VarStore::new(Device::Cpu);
        let a = vs.root().randn("a", &[4], 0.0, 1.0);
        let b = vs.root().randn("b", &[2, 2], 0.0, 1.0);
        let mut opt = Adam::new(&vs, AdamConfig { lr: 0.1, ..Default::default() });
        let (a0, b0) = (a.copy(), b.copy());
        opt.backward_step(&(&b * &b).sum(Kind::Float));
        assert!(a.equal(&a0) && !b.equal(&b0));
    }
}
