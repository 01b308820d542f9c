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
//! Speed: each layer does its input projection for all T steps and both directions in one
//! `bmm` (on the input and its time-reversed copy), then per step one batched `bmm` for both
//! directions; the first step skips the
//! recurrent matmul (h = 0). Slicing uses unbind/split/chunk, whose backward passes are
//! single stack/cat ops (measured in torch eager on this machine: 172 ms vs 231 ms for
//! `nn.GRU`'s forward+backward at B = 256, noisy shared machine, best of 8).

use mosaud_nn::{gru_cell, Init};
use std::cell::RefCell;
use tch::{nn, Device, Kind, Tensor};

/// One layer's parameters, both directions stacked on dim 0.
#[derive(Debug)]
struct Layer {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hn: Tensor,
}

/// What [`BiGru::forward_taped`] keeps for [`BiGru::backward_taped`].
#[derive(Debug)]
pub struct GruTape {
    layers: Vec<LayerTape>,
}

#[derive(Debug)]
struct LayerTape {
    /// The layer's input `[B·T, in]`.
    x: Tensor,
    /// h after each step, `[2, T, B, H]` (step order: direction 1's step k is time T−1−k).
    states: Tensor,
    /// r, z, n and hn = W_hn h + b_hn per step, each `[2, T, B, H]`.
    saved: [Tensor; 4],
}

/// Adds `g` into `p`'s gradient, creating it on first use (as `backward()` accumulates).
fn add_to_grad(p: &Tensor, g: &Tensor) {
    let mut grad = p.grad();
    if grad.defined() {
        tch::no_grad(|| {
            let _ = grad.g_add_(g);
        });
    } else {
        // tch cannot set `.grad` directly; a backward of ⟨p, g⟩ creates it equal to g.
        (p * g.detach()).sum(Kind::Float).backward();
    }
}

/// Row-disjoint mutable access to a contiguous f32 CPU tensor from several threads.
#[derive(Clone, Copy)]
struct RawRows {
    base: *mut f32,
    len: usize,
}

// SAFETY: only ever used through `row`, whose callers guarantee disjoint rows per thread.
unsafe impl Send for RawRows {}
unsafe impl Sync for RawRows {}

impl RawRows {
    fn new(t: &mut Tensor) -> Self {
        let s = f32s_mut(t);
        Self { base: s.as_mut_ptr(), len: s.len() }
    }

    /// # Safety
    /// No other live reference may overlap `[off, off + len)` while the slice lives, and the
    /// tensor must outlive it.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row<'a>(&self, off: usize, len: usize) -> &'a mut [f32] {
        assert!(off + len <= self.len, "row out of bounds");
        // SAFETY: in bounds (checked); exclusivity is the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.base.add(off), len) }
    }
}

/// Runs `f(bi)` for every batch row, on this thread. Splitting the rows over two threads was
/// measured slower (70 vs 57 ms per VAE step): libtorch's OpenMP worker keeps spinning on the
/// second core for a while after each BLAS call.
fn for_each_row(rows: usize, f: &dyn Fn(usize)) {
    (0..rows).for_each(f);
}

/// The memory of a contiguous f32 CPU tensor.
fn f32s(t: &Tensor) -> &[f32] {
    assert!(t.is_contiguous() && t.kind() == Kind::Float && t.device() == Device::Cpu, "fused GRU: tensor must be contiguous f32 on the CPU");
    // SAFETY: checked contiguous f32 CPU memory of `numel` elements; the borrow of `t` keeps the
    // handle alive, and the fused GRU code holds no other mutable view of it meanwhile.
    unsafe { std::slice::from_raw_parts(t.data_ptr() as *const f32, t.numel()) }
}

/// Mutable memory of a contiguous f32 CPU tensor that the caller owns exclusively.
fn f32s_mut(t: &mut Tensor) -> &mut [f32] {
    assert!(t.is_contiguous() && t.kind() == Kind::Float && t.device() == Device::Cpu, "fused GRU: tensor must be contiguous f32 on the CPU");
    // SAFETY: as `f32s`; the tensors passed here are freshly allocated by the fused GRU and not
    // shared with any other handle while the slice lives.
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut f32, t.numel()) }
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
                        let q = tch::nn::init::init(tch::nn::Init::Orthogonal { gain: 1.0 }, &[hidden, hidden], w_hh.device());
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
        let mut x = x.shallow_clone();
        for layer in &self.layers {
            x = self.layer_forward(layer, &x);
        }
        x
    }

    fn layer_forward(&self, l: &Layer, x: &Tensor) -> Tensor {
        let (b, t, input) = x.size3().expect("BiGru::forward: input must be [B, T, in]");
        let (hd, h3) = (self.hidden, 3 * self.hidden);
        // The backward direction reads time reversed: reverse its copy of the (small) input
        // once, then one bmm gives both directions' input gates for every step, already in
        // step order: gates[k] = [fwd at t = k, bwd at t = T−1−k].
        let x2 = Tensor::stack(&[x.shallow_clone(), x.flip([1])], 0).reshape([2, b * t, input]);
        let gi = x2.bmm(&l.w_ih.transpose(1, 2)) + l.b_ih.unsqueeze(1); // [2, B·T, 3H]
        // unbind/split/chunk rather than select/narrow: their backward is one stack/cat,
        // where select/narrow would materialise a zero tensor of the full input per slice.
        let steps = gi.view([2, b, t, h3]).unbind(2); // T × [2, B, 3H]
        let w_hh_t = l.w_hh.transpose(1, 2); // [2, H, 3H]
        let b_hn = l.b_hn.unsqueeze(1); // [2, 1, H]
        let t = t as usize;
        let mut h: Option<Tensor> = None;
        let (mut fwd, mut bwd) = (Vec::with_capacity(t), Vec::with_capacity(t));
        for k in 0..t {
            let g = steps[k].split_with_sizes([2 * hd, hd], 2);
            let (g_rz, g_n) = (&g[0], &g[1]);
            let new_h = match &h {
                None => {
                    // h = 0: W_h·h vanishes, only b_hn remains.
                    let rz = g_rz.sigmoid().chunk(2, 2);
                    let n = (g_n + &rz[0] * &b_hn).tanh();
                    (1.0 - &rz[1]) * n
                }
                Some(h) => {
                    let gh = h.bmm(&w_hh_t).split_with_sizes([2 * hd, hd], 2); // [2, B, 3H]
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

    /// An f32 CPU buffer of `shape` from the pool (contents arbitrary), or a new one.
    fn take(&self, shape: &[i64]) -> Tensor {
        let mut pool = self.pool.borrow_mut();
        match pool.iter().position(|t| t.size() == shape) {
            Some(i) => pool.swap_remove(i),
            None => Tensor::empty(shape, (Kind::Float, Device::Cpu)),
        }
    }

    /// Returns work buffers to the pool (bounded: one step's worth per layer).
    fn give(&self, buffers: impl IntoIterator<Item = Tensor>) {
        let mut pool = self.pool.borrow_mut();
        for t in buffers {
            if pool.len() < 16 * self.layers.len() {
                pool.push(t);
            }
        }
    }

    /// Whether [`BiGru::forward_taped`] can run on `x` (contiguous f32 on the CPU: its cell
    /// kernels read the tensors' memory directly). Elsewhere use [`BiGru::forward`] under
    /// autograd.
    pub fn fused_supported(x: &Tensor) -> bool {
        x.device() == Device::Cpu && x.kind() == Kind::Float
    }

    /// The same function as [`BiGru::forward`] without autograd: matmuls in BLAS, each step's
    /// elementwise cell one fused pass ([`mosaud_nn::gru_cell`]). Returns the output
    /// `[B, T, 2H]` (no gradient history) and the tape [`BiGru::backward_taped`] needs.
    /// CPU, f32 only ([`BiGru::fused_supported`]).
    pub fn forward_taped(&self, x: &Tensor) -> (Tensor, GruTape) {
        assert!(Self::fused_supported(x), "BiGru::forward_taped needs an f32 CPU input");
        tch::no_grad(|| {
            let mut x = x.detach().contiguous();
            let mut layers = Vec::with_capacity(self.layers.len());
            for layer in &self.layers {
                let (y, tape) = self.layer_forward_taped(layer, &x);
                layers.push(tape);
                x = y;
            }
            (x, GruTape { layers })
        })
    }

    /// Back-propagates `dy = ∂L/∂y [B, T, 2H]` through a [`BiGru::forward_taped`] call:
    /// **adds** the parameter gradients into the parameters' `.grad()` (as `backward()`
    /// would) and returns `∂L/∂x [B, T, in]`.
    pub fn backward_taped(&self, tape: GruTape, dy: &Tensor) -> Tensor {
        let mut dy = dy.detach().contiguous();
        let mut grads = Vec::with_capacity(self.layers.len());
        tch::no_grad(|| {
            for (layer, lt) in self.layers.iter().zip(tape.layers).rev() {
                let (dx, g) = self.layer_backward_taped(layer, lt, &dy);
                grads.push((layer, g));
                dy = dx;
            }
        });
        for (layer, g) in grads {
            for (p, g) in [(&layer.w_ih, &g[0]), (&layer.w_hh, &g[1]), (&layer.b_ih, &g[2]), (&layer.b_hn, &g[3])] {
                add_to_grad(p, g);
            }
        }
        dy
    }

    fn layer_forward_taped(&self, l: &Layer, x: &Tensor) -> (Tensor, LayerTape) {
        let (b, t, input) = x.size3().expect("BiGru::forward_taped: input must be [B, T, in]");
        let (hd, h3) = (self.hidden as usize, 3 * self.hidden as usize);
        let (bu, tu) = (b as usize, t as usize);
        let x2 = x.reshape([b * t, input]);
        // Both directions' input gates for every step in one matmul: row (b, t) holds
        // [fwd gates ‖ bwd gates] of input step t (the backward direction reads time t at
        // its step T−1−t, so nothing is flipped).
        let gi = self.take(&[b * t, 2 * h3 as i64]);
        let gi = l.b_ih.view([-1]).addmm_out(&gi, &x2, &l.w_ih.view([-1, input]).tr()); // [B·T, 2·3H]
        let mut states = self.take(&[2, t, b, hd as i64]); // h after step k
        let mut saved: [Tensor; 4] = std::array::from_fn(|_| self.take(&[2, t, b, hd as i64])); // r, z, n, hn
        let mut y = Tensor::empty([b, t, 2 * hd as i64], (Kind::Float, Device::Cpu)); // every row written below
        let w_hh_t = l.w_hh.transpose(1, 2); // [2, H, 3H]
        let b_hn = l.b_hn.contiguous();
        let (zeros_g, zeros_h) = (vec![0.0f32; h3], vec![0.0f32; hd]);
        let (gi_s, b_hn_s) = (f32s(&gi), f32s(&b_hn));
        let (st, y_w) = (RawRows::new(&mut states), RawRows::new(&mut y));
        let [r, z, n, hn] = &mut saved;
        let (r, z, n, hn) = (RawRows::new(r), RawRows::new(z), RawRows::new(n), RawRows::new(hn));
        for k in 0..tu {
            // h = 0 at the first step: no recurrent matmul.
            let gh = (k > 0).then(|| states.select(1, k as i64 - 1).bmm(&w_hh_t)); // [2, B, 3H]
            let gh_s = gh.as_ref().map(f32s);
            for_each_row(bu, &|bi| {
                for d in 0..2 {
                    let tt = if d == 0 { k } else { tu - 1 - k };
                    let off = ((d * tu + k) * bu + bi) * hd; // row (d, k, bi) of [2, T, B, H]
                    let gi_row = &gi_s[((bi * tu + tt) * 2 + d) * h3..][..h3];
                    let gh_row = gh_s.map_or(&zeros_g[..], |g| &g[(d * bu + bi) * h3..][..h3]);
                    // SAFETY: row `off` (and `off − B·H`, step k − 1) is touched by this `bi`
                    // only, in this step only; the previous step's row is only read.
                    unsafe {
                        let hp_row = if k > 0 { &*st.row(off - bu * hd, hd) } else { &zeros_h[..] };
                        let sm = gru_cell::SavedMut { r: r.row(off, hd), z: z.row(off, hd), n: n.row(off, hd), hn: hn.row(off, hd) };
                        let h_new = st.row(off, hd);
                        gru_cell::forward_row(gi_row, gh_row, &b_hn_s[d * hd..(d + 1) * hd], hp_row, sm, h_new);
                        // Output t = [fwd_t ‖ bwd_t]: direction 1's state for time tt.
                        y_w.row((bi * tu + tt) * 2 * hd + d * hd, hd).copy_from_slice(h_new);
                    }
                }
            });
        }
        self.give([gi]);
        (y, LayerTape { x: x2, states, saved })
    }

    /// Returns `∂L/∂x` and the gradients `[w_ih, w_hh, b_ih, b_hn]`.
    fn layer_backward_taped(&self, l: &Layer, tape: LayerTape, dy: &Tensor) -> (Tensor, [Tensor; 4]) {
        let LayerTape { x: x2, states, saved } = tape;
        let (hd, h3) = (self.hidden as usize, 3 * self.hidden as usize);
        let (bt, input) = x2.size2().expect("tape input is [B·T, in]");
        let t = states.size()[1];
        let (b, tu) = (bt / t, t as usize);
        let bu = b as usize;
        // Every entry of these is written below before it is read.
        let mut dgi = self.take(&[bt, 2 * h3 as i64]);
        let mut dgh_all = self.take(&[2, t, b, h3 as i64]); // ∂L/∂gh per step
        let mut dh_prev = self.take(&[2, b, hd as i64]);
        let mut dh_next = Tensor::zeros([2, b, hd as i64], (Kind::Float, Device::Cpu)); // ∂L/∂h arriving from step k + 1
        let zeros_h = vec![0.0f32; hd];
        let (dy_s, st_s) = (f32s(dy), f32s(&states));
        let [r, z, n, hn] = &saved;
        let (r_s, z_s, n_s, hn_s) = (f32s(r), f32s(z), f32s(n), f32s(hn));
        let (dgi_w, dgh_w, dhp_w) = (RawRows::new(&mut dgi), RawRows::new(&mut dgh_all), RawRows::new(&mut dh_prev));
        for k in (0..tu).rev() {
            let dhn_s = f32s(&dh_next);
            for_each_row(bu, &|bi| {
                for d in 0..2 {
                    let tt = if d == 0 { k } else { tu - 1 - k };
                    let off = ((d * tu + k) * bu + bi) * hd;
                    let sv = gru_cell::Saved { r: &r_s[off..off + hd], z: &z_s[off..off + hd], n: &n_s[off..off + hd], hn: &hn_s[off..off + hd] };
                    let hp_row = if k > 0 { &st_s[off - bu * hd..][..hd] } else { &zeros_h[..] };
                    let row = (d * bu + bi) * hd;
                    // SAFETY: the rows written (dgi (bi, tt, d), dgh (d, k, bi), dh_prev (d, bi))
                    // belong to this `bi` alone.
                    let g = unsafe {
                        gru_cell::Grads { dgi: dgi_w.row(((bi * tu + tt) * 2 + d) * h3, h3), dgh: dgh_w.row(((d * tu + k) * bu + bi) * h3, h3), dh_prev: dhp_w.row(row, hd) }
                    };
                    gru_cell::backward_row(&dhn_s[row..row + hd], &dy_s[(bi * tu + tt) * 2 * hd + d * hd..][..hd], &sv, hp_row, g);
                }
            });
            if k > 0 {
                // ∂L/∂h_{k−1} = z ⊙ dh (direct) + dgh_k · W_hh
                dh_next = dh_prev.baddbmm(&dgh_all.select(1, k as i64), &l.w_hh, 1.0, 1.0);
            }
        }
        // Parameter gradients, each one matmul or reduction over all steps.
        let n_rec = (t - 1) * b;
        let dw_hh = dgh_all.narrow(1, 1, t - 1).reshape([2, n_rec, h3 as i64]).transpose(1, 2).bmm(&states.narrow(1, 0, t - 1).reshape([2, n_rec, hd as i64]));
        let db_hn = dgh_all.narrow(3, 2 * hd as i64, hd as i64).sum_dim_intlist([1i64, 2].as_slice(), false, Kind::Float);
        let dw_ih = dgi.tr().mm(&x2).view([2, h3 as i64, input]);
        let db_ih = dgi.sum_dim_intlist([0i64].as_slice(), false, Kind::Float).view([2, h3 as i64]);
        let dx = dgi.mm(&l.w_ih.view([-1, input])).view([b, t, input]);
        let [r, z, n, hn] = saved;
        self.give([dgi, dgh_all, dh_prev, states, r, z, n, hn]);
        (dx, [dw_ih, dw_hh, db_ih, db_hn])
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
                let folded = &b_ih + Tensor::cat(&[b_hh.narrow(0, 0, 2 * hd), Tensor::zeros([hd], (Kind::Float, b_hh.device()))], 0);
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
        let _ = tch::set_num_threads(1);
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
        let params_of = |g: &BiGru| -> Vec<Tensor> { g.layers.iter().flat_map(|l| [&l.w_ih, &l.w_hh, &l.b_ih, &l.b_hn]).map(|p| p.shallow_clone()).collect() };
        let ref_grads: Vec<Tensor> = params_of(&g_ref).iter().map(|p| p.grad()).collect();
        let dx_ref = x.grad();
        let params = params_of(&g);
        assert!(params.iter().all(|p| !p.grad().defined()));
        // Fused.
        let (y, tape) = g.forward_taped(&x);
        let max_diff = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
        assert!(max_diff(&y, &y_ref) < 1e-6, "forward differs by {}", max_diff(&y, &y_ref));
        let dx = g.backward_taped(tape, &w);
        assert!(max_diff(&dx, &dx_ref) < 1e-5, "dx differs by {}", max_diff(&dx, &dx_ref));
        for (k, (p, want)) in params.iter().zip(&ref_grads).enumerate() {
            let d = max_diff(&p.grad(), want);
            assert!(d < 1e-5, "parameter {k} gradient differs by {d}");
        }
        // A second backward accumulates, as autograd does.
        let (_, tape) = g.forward_taped(&x);
        let _ = g.backward_taped(tape, &w);
        assert!(max_diff(&params[1].grad(), &(&ref_grads[1] * 2.0)) < 2e-5);
    }
}
