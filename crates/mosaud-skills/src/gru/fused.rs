//! The fused CPU path of [`BiGru`]: the same function as `BiGru::forward` without autograd,
//! and its hand-written backward.
//!
//! Matmuls stay in BLAS (both directions' input projections in one `addmm`, one recurrent
//! `bmm` per step, each parameter gradient one matmul over all steps); each step's
//! elementwise cell is one pass of [`mosaud_nn::gru_cell`]. Work buffers are pooled across
//! steps. The cell rows of a step are split over libtorch's own OpenMP team
//! ([`mosaud_nn::omp`]); on separate std threads they were measurably slower (docs/log/), because
//! libtorch's OpenMP worker keeps spinning on the second core after each BLAS call.
//! Parameter gradients that exist already are accumulated by the matmuls themselves (β = 1).

use super::{BiGru, Layer};
use mosaud_nn::grad::add_to_grad;
use mosaud_nn::precision::{Precision, matmul_in};
use mosaud_nn::tensor_memory::{f32_slice, is_cpu_f32, raw_rows};
use mosaud_nn::{gru_cell, omp};
use tch::{Device, Kind, Tensor};

/// What [`BiGru::forward_taped`] keeps for [`BiGru::backward_taped`].
#[derive(Debug)]
pub struct GruTape {
    layers: Vec<LayerTape>,
    /// The matmuls' precision, the backward's as well as the forward's.
    precision: Precision,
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

impl BiGru {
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
        is_cpu_f32(x)
    }

    /// The same function as [`BiGru::forward`] without autograd: matmuls in BLAS, each step's
    /// elementwise cell one fused pass ([`mosaud_nn::gru_cell`]). Returns the output
    /// `[B, T, 2H]` (no gradient history) and the tape [`BiGru::backward_taped`] needs.
    /// CPU, f32 only ([`BiGru::fused_supported`]).
    pub fn forward_taped(&self, x: &Tensor) -> (Tensor, GruTape) {
        self.forward_taped_in(x, Precision::Fp32)
    }

    /// [`BiGru::forward_taped`] with the matmuls (here and in [`BiGru::backward_taped`]) in
    /// `precision` (runnable here). bf16: each matmul's operands are cast to bf16 and its
    /// product back to f32 ([`matmul_in`]); the cells, states, gates and gradient sums stay
    /// f32. fp32 is exactly `forward_taped`.
    pub fn forward_taped_in(&self, x: &Tensor, precision: Precision) -> (Tensor, GruTape) {
        assert!(Self::fused_supported(x), "BiGru::forward_taped needs an f32 CPU input");
        tch::no_grad(|| {
            let mut x = x.detach().contiguous();
            let mut layers = Vec::with_capacity(self.layers.len());
            for layer in &self.layers {
                let (y, tape) = self.layer_forward_taped(layer, &x, precision);
                layers.push(tape);
                x = y;
            }
            (x, GruTape { layers, precision })
        })
    }

    /// Back-propagates `dy = ∂L/∂y [B, T, 2H]` through a [`BiGru::forward_taped`] call:
    /// **adds** the parameter gradients into the parameters' `.grad()` (as `backward()`
    /// would) and returns `∂L/∂x [B, T, in]`.
    pub fn backward_taped(&self, tape: GruTape, dy: &Tensor) -> Tensor {
        let mut dy = dy.detach().contiguous();
        let mut fresh = Vec::new();
        tch::no_grad(|| {
            let precision = tape.precision;
            for (layer, lt) in self.layers.iter().zip(tape.layers).rev() {
                // Gradients that exist already are accumulated in place by the matmuls
                // themselves (β = 1): no temporaries, no extra pass.
                let existing = [&layer.w_ih, &layer.w_hh, &layer.b_ih, &layer.b_hn].map(Tensor::grad);
                let acc =
                    existing.iter().all(|g| g.defined() && is_cpu_f32(g) && g.is_contiguous()).then_some(existing);
                let (dx, g) = self.layer_backward_taped(layer, lt, &dy, acc, precision);
                if let Some(g) = g {
                    fresh.push((layer, g));
                }
                dy = dx;
            }
        });
        for (layer, g) in fresh {
            for (p, g) in [(&layer.w_ih, &g[0]), (&layer.w_hh, &g[1]), (&layer.b_ih, &g[2]), (&layer.b_hn, &g[3])] {
                add_to_grad(p, g);
            }
        }
        dy
    }

    fn layer_forward_taped(&self, l: &Layer, x: &Tensor, precision: Precision) -> (Tensor, LayerTape) {
        let (b, t, input) = x.size3().expect("BiGru::forward_taped: input must be [B, T, in]");
        let (hd, h3) = (self.hidden as usize, 3 * self.hidden as usize);
        let (bu, tu) = (b as usize, t as usize);
        let x2 = x.reshape([b * t, input]);
        // Both directions' input gates for every step in one matmul: row (b, t) holds
        // [fwd gates ‖ bwd gates] of input step t (the backward direction reads time t at
        // its step T−1−t, so nothing is flipped).
        let gi = self.take(&[b * t, 2 * h3 as i64]);
        let w_ih_t = l.w_ih.view([-1, input]).tr();
        let gi = match precision {
            Precision::Fp32 => l.b_ih.view([-1]).addmm_out(&gi, &x2, &w_ih_t), // [B·T, 2·3H]
            Precision::Bf16 => {
                let mut gi = gi;
                gi.copy_(&(matmul_in(&x2, &w_ih_t, Kind::BFloat16) + l.b_ih.view([-1])));
                gi
            }
        };
        let states = self.take(&[2, t, b, hd as i64]); // h after step k
        let saved: [Tensor; 4] = std::array::from_fn(|_| self.take(&[2, t, b, hd as i64])); // r, z, n, hn
        let y = Tensor::empty([b, t, 2 * hd as i64], (Kind::Float, Device::Cpu)); // every row written below
        let w_hh_t = l.w_hh.transpose(1, 2); // [2, H, 3H]
        let b_hn = l.b_hn.contiguous();
        let (zeros_g, zeros_h) = (vec![0.0f32; h3], vec![0.0f32; hd]);
        // SAFETY: `gi` is this call's work buffer and `b_hn` the bias (or a copy of it): below
        // they are only read, and nothing writes to them until the loop has ended.
        let (gi_s, b_hn_s) = unsafe { (f32_slice(&gi), f32_slice(&b_hn)) };
        let [r, z, n, hn] = &saved;
        // SAFETY: work buffers of this call (fresh or from the pool, so no other handle shares
        // their storage); below they are touched only through these rows until the loop ends
        // (`states.select(..).bmm` reads step k − 1 while no row of it is live), and they are
        // neither resized nor freed meanwhile.
        let (st, y_w, r, z, n, hn) =
            unsafe { (raw_rows(&states), raw_rows(&y), raw_rows(r), raw_rows(z), raw_rows(n), raw_rows(hn)) };
        for k in 0..tu {
            // h = 0 at the first step: no recurrent matmul.
            let gh = (k > 0).then(|| {
                let h = states.select(1, k as i64 - 1);
                match precision {
                    Precision::Fp32 => h.bmm(&w_hh_t),
                    Precision::Bf16 => matmul_in(&h, &w_hh_t, Kind::BFloat16),
                }
            }); // [2, B, 3H]
            // SAFETY: `gh` is this step's fresh matmul output, only read.
            let gh_s = gh.as_ref().map(|g| unsafe { f32_slice(g) });
            // Batch entries are independent: split them over torch's own OpenMP team.
            omp::parallel_chunks(bu, &|entries| {
                for bi in entries {
                    for d in 0..2 {
                        let tt = if d == 0 { k } else { tu - 1 - k };
                        let off = ((d * tu + k) * bu + bi) * hd; // row (d, k, bi) of [2, T, B, H]
                        let gi_row = &gi_s[((bi * tu + tt) * 2 + d) * h3..][..h3];
                        let gh_row = gh_s.map_or(&zeros_g[..], |g| &g[(d * bu + bi) * h3..][..h3]);
                        // SAFETY: row `off` (and `off − B·H`, step k − 1) is touched by this `bi`
                        // only, in this step only; the previous step's row is only read.
                        unsafe {
                            let hp_row = if k > 0 { &*st.row(off - bu * hd, hd) } else { &zeros_h[..] };
                            let sm = gru_cell::SavedMut {
                                r: r.row(off, hd),
                                z: z.row(off, hd),
                                n: n.row(off, hd),
                                hn: hn.row(off, hd),
                            };
                            let h_new = st.row(off, hd);
                            gru_cell::forward_row(gi_row, gh_row, &b_hn_s[d * hd..(d + 1) * hd], hp_row, sm, h_new);
                            // Output t = [fwd_t ‖ bwd_t]: direction 1's state for time tt.
                            y_w.row((bi * tu + tt) * 2 * hd + d * hd, hd).copy_from_slice(h_new);
                        }
                    }
                }
            });
        }
        self.give([gi]);
        (y, LayerTape { x: x2, states, saved })
    }

    /// Returns `∂L/∂x`, and the gradients `[w_ih, w_hh, b_ih, b_hn]`, or with `acc` (those
    /// parameters' existing `.grad()` tensors) adds them into `acc` and returns `None`.
    fn layer_backward_taped(
        &self,
        l: &Layer,
        tape: LayerTape,
        dy: &Tensor,
        acc: Option<[Tensor; 4]>,
        precision: Precision,
    ) -> (Tensor, Option<[Tensor; 4]>) {
        let (bf16, kind) = (precision == Precision::Bf16, precision.kind());
        let LayerTape { x: x2, states, saved } = tape;
        let (hd, h3) = (self.hidden as usize, 3 * self.hidden as usize);
        let (bt, input) = x2.size2().expect("tape input is [B·T, in]");
        let t = states.size()[1];
        let (b, tu) = (bt / t, t as usize);
        let bu = b as usize;
        // Every entry of these is written below before it is read.
        let dgi = self.take(&[bt, 2 * h3 as i64]);
        let dgh_all = self.take(&[2, t, b, h3 as i64]); // ∂L/∂gh per step
        let dh_prev = self.take(&[2, b, hd as i64]);
        let mut dh_next = Tensor::zeros([2, b, hd as i64], (Kind::Float, Device::Cpu)); // ∂L/∂h arriving from step k + 1
        let zeros_h = vec![0.0f32; hd];
        // SAFETY: `dy` (the incoming gradient, or a handle sharing it) is not written while this
        // call runs; the tape's `states` and saved activations were moved in (no caller holds
        // them) and are only read until the loop ends.
        let (dy_s, st_s) = unsafe { (f32_slice(dy), f32_slice(&states)) };
        let [r, z, n, hn] = &saved;
        // SAFETY: as above.
        let (r_s, z_s, n_s, hn_s) = unsafe { (f32_slice(r), f32_slice(z), f32_slice(n), f32_slice(hn)) };
        // SAFETY: work buffers of this call, written only through these rows in the step loop
        // (tensor ops read `dgh_all` and `dh_prev` only between the loop's parallel parts, when
        // no row is live), and neither resized nor freed meanwhile.
        let (dgi_w, dgh_w, dhp_w) = unsafe { (raw_rows(&dgi), raw_rows(&dgh_all), raw_rows(&dh_prev)) };
        for k in (0..tu).rev() {
            // SAFETY: `dh_next` is read during this step only; it is replaced (a new tensor,
            // not written in place) after the slice's last use.
            let dhn_s = unsafe { f32_slice(&dh_next) };
            omp::parallel_chunks(bu, &|entries| {
                for bi in entries {
                    for d in 0..2 {
                        let tt = if d == 0 { k } else { tu - 1 - k };
                        let off = ((d * tu + k) * bu + bi) * hd;
                        let sv = gru_cell::Saved {
                            r: &r_s[off..off + hd],
                            z: &z_s[off..off + hd],
                            n: &n_s[off..off + hd],
                            hn: &hn_s[off..off + hd],
                        };
                        let hp_row = if k > 0 { &st_s[off - bu * hd..][..hd] } else { &zeros_h[..] };
                        let row = (d * bu + bi) * hd;
                        // SAFETY: the rows written (dgi (bi, tt, d), dgh (d, k, bi), dh_prev (d, bi))
                        // belong to this `bi` alone.
                        let g = unsafe {
                            gru_cell::Grads {
                                dgi: dgi_w.row(((bi * tu + tt) * 2 + d) * h3, h3),
                                dgh: dgh_w.row(((d * tu + k) * bu + bi) * h3, h3),
                                dh_prev: dhp_w.row(row, hd),
                            }
                        };
                        gru_cell::backward_row(
                            &dhn_s[row..row + hd],
                            &dy_s[(bi * tu + tt) * 2 * hd + d * hd..][..hd],
                            &sv,
                            hp_row,
                            g,
                        );
                    }
                }
            });
            if k > 0 {
                // ∂L/∂h_{k−1} = z ⊙ dh (direct) + dgh_k · W_hh
                let dgh_k = dgh_all.select(1, k as i64);
                dh_next = if bf16 {
                    &dh_prev + matmul_in(&dgh_k, &l.w_hh, Kind::BFloat16)
                } else {
                    dh_prev.baddbmm(&dgh_k, &l.w_hh, 1.0, 1.0)
                };
            }
        }
        // Parameter gradients, each one matmul or reduction over all steps.
        let n_rec = (t - 1) * b;
        let dgh_t = dgh_all.narrow(1, 1, t - 1).reshape([2, n_rec, h3 as i64]).transpose(1, 2); // [2, 3H, (T−1)·B]
        let h_rec = states.narrow(1, 0, t - 1).reshape([2, n_rec, hd as i64]); // [2, (T−1)·B, H]
        let dgh_n = dgh_all.narrow(3, 2 * hd as i64, hd as i64);
        let grads = match acc {
            Some([g_w_ih, mut g_w_hh, g_b_ih, mut g_b_hn]) if bf16 => {
                let _ = g_w_ih.view([2 * h3 as i64, input]).g_add_(&matmul_in(&dgi.tr(), &x2, Kind::BFloat16));
                let _ = g_w_hh.g_add_(&matmul_in(&dgh_t, &h_rec, Kind::BFloat16));
                let _ = g_b_ih.view([-1]).g_add_(&dgi.sum_dim_intlist([0i64].as_slice(), false, Kind::Float));
                let _ = g_b_hn.g_add_(&dgh_n.sum_dim_intlist([1i64, 2].as_slice(), false, Kind::Float));
                None
            }
            Some([g_w_ih, mut g_w_hh, g_b_ih, mut g_b_hn]) => {
                let _ = g_w_ih.view([2 * h3 as i64, input]).addmm_(&dgi.tr(), &x2);
                let _ = g_w_hh.baddbmm_(&dgh_t, &h_rec);
                let _ = g_b_ih.view([-1]).g_add_(&dgi.sum_dim_intlist([0i64].as_slice(), false, Kind::Float));
                let _ = g_b_hn.g_add_(&dgh_n.sum_dim_intlist([1i64, 2].as_slice(), false, Kind::Float));
                None
            }
            None => Some([
                matmul_in(&dgi.tr(), &x2, kind).view([2, h3 as i64, input]),
                matmul_in(&dgh_t, &h_rec, kind),
                dgi.sum_dim_intlist([0i64].as_slice(), false, Kind::Float).view([2, h3 as i64]),
                dgh_n.sum_dim_intlist([1i64, 2].as_slice(), false, Kind::Float),
            ]),
        };
        let w_ih = l.w_ih.view([-1, input]);
        let dx = matmul_in(&dgi, &w_ih, kind).view([b, t, input]);
        let [r, z, n, hn] = saved;
        self.give([dgi, dgh_all, dh_prev, states, r, z, n, hn]);
        (dx, grads)
    }
}
