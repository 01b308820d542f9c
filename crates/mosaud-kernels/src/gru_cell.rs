//! Fused GRU cell kernels: the elementwise part of one GRU step, forward and backward, for one
//! row (one batch element of one direction), over plain f32 slices.
//!
//! Gate equations (torch `nn.GRU` / Flax `GRUCell`, gate order r, z, n):
//!
//! ```text
//! r = σ(gi_r + gh_r)     z = σ(gi_z + gh_z)     hn = gh_n + b_hn
//! n = tanh(gi_n + r ⊙ hn)                        h' = n + z ⊙ (h − n)
//! ```
//!
//! where `gi = W_i x + b_i` and `gh = W_h h` (no bias) come from matmuls done by the caller.
//! Why a kernel: under autograd each step is about a dozen elementwise tensor ops forward and
//! twice as many backward, each a separate memory pass; here the whole cell is one pass each
//! way, with r, z, n and hn saved for the backward. The matmuls stay in BLAS.
//!
//! Every slice of width H must have length `h`, every gate slice `3h`; the functions panic
//! otherwise (checked once per row, so the loops run without bounds checks).

use crate::fast_math::{sigmoid, tanh};

/// The activations one step saves per row for its backward, each `[H]`.
#[derive(Debug)]
pub struct Saved<'a> {
    pub r: &'a [f32],
    pub z: &'a [f32],
    pub n: &'a [f32],
    /// `gh_n + b_hn`, the term r multiplies.
    pub hn: &'a [f32],
}

/// Where [`forward_row`] writes them.
#[derive(Debug)]
pub struct SavedMut<'a> {
    pub r: &'a mut [f32],
    pub z: &'a mut [f32],
    pub n: &'a mut [f32],
    pub hn: &'a mut [f32],
}

/// One row's forward. `gi`, `gh` `[3H]` (pass zeros for `gh` and `h_prev` when h = 0),
/// `b_hn`, `h_prev` `[H]`; writes the saved activations and `h_new [H]`.
pub fn forward_row(gi: &[f32], gh: &[f32], b_hn: &[f32], h_prev: &[f32], saved: SavedMut<'_>, h_new: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { forward_row_avx512(gi, gh, b_hn, h_prev, saved, h_new) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { forward_row_avx2(gi, gh, b_hn, h_prev, saved, h_new) };
        }
    }
    forward_row_portable(gi, gh, b_hn, h_prev, saved, h_new);
}

// The same code compiled for AVX-512 (16 lanes) and AVX2 (8 lanes) instead of SSE2's 4,
// chosen at run time (the wider versions are measurably faster). Plain `*` and `+` only (no
// FMA contraction), so every version gives the same bits. Under Miri the run-time detection
// reports neither feature, so the portable version runs.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn forward_row_avx512(
    gi: &[f32],
    gh: &[f32],
    b_hn: &[f32],
    h_prev: &[f32],
    saved: SavedMut<'_>,
    h_new: &mut [f32],
) {
    forward_row_portable(gi, gh, b_hn, h_prev, saved, h_new);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn forward_row_avx2(
    gi: &[f32],
    gh: &[f32],
    b_hn: &[f32],
    h_prev: &[f32],
    saved: SavedMut<'_>,
    h_new: &mut [f32],
) {
    forward_row_portable(gi, gh, b_hn, h_prev, saved, h_new);
}

#[inline(always)]
fn forward_row_portable(gi: &[f32], gh: &[f32], b_hn: &[f32], h_prev: &[f32], saved: SavedMut<'_>, h_new: &mut [f32]) {
    let h = h_new.len();
    let (gi_r, gi_z, gi_n) = (&gi[..h], &gi[h..2 * h], &gi[2 * h..3 * h]);
    let (gh_r, gh_z, gh_n) = (&gh[..h], &gh[h..2 * h], &gh[2 * h..3 * h]);
    let (b_hn, h_prev) = (&b_hn[..h], &h_prev[..h]);
    let SavedMut { r, z, n, hn } = saved;
    let (r, z, n, hn) = (&mut r[..h], &mut z[..h], &mut n[..h], &mut hn[..h]);
    for j in 0..h {
        let rj = sigmoid(gi_r[j] + gh_r[j]);
        let zj = sigmoid(gi_z[j] + gh_z[j]);
        let hnj = gh_n[j] + b_hn[j];
        let nj = tanh(gi_n[j] + rj * hnj);
        r[j] = rj;
        z[j] = zj;
        hn[j] = hnj;
        n[j] = nj;
        h_new[j] = nj + zj * (h_prev[j] - nj);
    }
}

/// Gradients one row's backward produces.
#[derive(Debug)]
pub struct Grads<'a> {
    /// `[3H]`, overwritten: ∂L/∂gi (also ∂L/∂(W_i x + b_i)).
    pub dgi: &'a mut [f32],
    /// `[3H]`, overwritten: ∂L/∂gh (the recurrent matmul's output); its n part is also this
    /// row's share of ∂L/∂b_hn (the caller sums it over rows and steps).
    pub dgh: &'a mut [f32],
    /// `[H]`, overwritten: the direct part of ∂L/∂h_prev, z ⊙ dh (the caller adds dgh·W_h).
    pub dh_prev: &'a mut [f32],
}

/// One row's backward. `dh_next` is the recurrent gradient arriving from the next step and
/// `dy` the gradient of this step's output (their sum is ∂L/∂h_new); `h_prev` as in the
/// forward (zeros when h = 0).
pub fn backward_row(dh_next: &[f32], dy: &[f32], saved: &Saved<'_>, h_prev: &[f32], grads: Grads<'_>) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { backward_row_avx512(dh_next, dy, saved, h_prev, grads) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { backward_row_avx2(dh_next, dy, saved, h_prev, grads) };
        }
    }
    backward_row_portable(dh_next, dy, saved, h_prev, grads);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn backward_row_avx512(dh_next: &[f32], dy: &[f32], saved: &Saved<'_>, h_prev: &[f32], grads: Grads<'_>) {
    backward_row_portable(dh_next, dy, saved, h_prev, grads);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn backward_row_avx2(dh_next: &[f32], dy: &[f32], saved: &Saved<'_>, h_prev: &[f32], grads: Grads<'_>) {
    backward_row_portable(dh_next, dy, saved, h_prev, grads);
}

#[inline(always)]
fn backward_row_portable(dh_next: &[f32], dy: &[f32], saved: &Saved<'_>, h_prev: &[f32], grads: Grads<'_>) {
    let h = dy.len();
    let (dh_next, h_prev) = (&dh_next[..h], &h_prev[..h]);
    let (r, z, n, hn) = (&saved.r[..h], &saved.z[..h], &saved.n[..h], &saved.hn[..h]);
    let Grads { dgi, dgh, dh_prev } = grads;
    let (dgi_r, rest) = dgi[..3 * h].split_at_mut(h);
    let (dgi_z, dgi_n) = rest.split_at_mut(h);
    let (dgh_r, rest) = dgh[..3 * h].split_at_mut(h);
    let (dgh_z, dgh_n) = rest.split_at_mut(h);
    let dh_prev = &mut dh_prev[..h];
    for j in 0..h {
        let dh = dh_next[j] + dy[j];
        let (rj, zj, nj) = (r[j], z[j], n[j]);
        // h' = n + z (h − n)
        let dn = dh * (1.0 - zj);
        let dz = dh * (h_prev[j] - nj);
        // n = tanh(a), a = gi_n + r·hn
        let da = dn * (1.0 - nj * nj);
        let dr = da * hn[j];
        let dr_pre = dr * rj * (1.0 - rj);
        let dz_pre = dz * zj * (1.0 - zj);
        dgi_r[j] = dr_pre;
        dgi_z[j] = dz_pre;
        dgi_n[j] = da;
        dgh_r[j] = dr_pre;
        dgh_z[j] = dz_pre;
        dgh_n[j] = da * rj;
        dh_prev[j] = dh * zj;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell in f64 with libm functions: h_new as a function of (gi, gh, b_hn, h_prev).
    fn cell_f64(gi: &[f64], gh: &[f64], b_hn: &[f64], hp: &[f64]) -> Vec<f64> {
        let h = hp.len();
        (0..h)
            .map(|j| {
                let r = 1.0 / (1.0 + (-(gi[j] + gh[j])).exp());
                let z = 1.0 / (1.0 + (-(gi[h + j] + gh[h + j])).exp());
                let n = (gi[2 * h + j] + r * (gh[2 * h + j] + b_hn[j])).tanh();
                n + z * (hp[j] - n)
            })
            .collect()
    }

    fn pseudo(n: usize, seed: u64, scale: f32) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
            })
            .collect()
    }

    #[test]
    fn forward_and_backward_match_f64_finite_differences() {
        let h = 13;
        let (gi, gh, b_hn, hp) = (pseudo(3 * h, 1, 2.0), pseudo(3 * h, 2, 2.0), pseudo(h, 3, 0.5), pseudo(h, 4, 0.9));
        let dy = pseudo(h, 5, 1.0);
        let dh_next = pseudo(h, 6, 1.0);
        let (mut r, mut z, mut n, mut hn, mut h_new) =
            (vec![0.0; h], vec![0.0; h], vec![0.0; h], vec![0.0; h], vec![0.0; h]);
        forward_row(&gi, &gh, &b_hn, &hp, SavedMut { r: &mut r, z: &mut z, n: &mut n, hn: &mut hn }, &mut h_new);
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let want = cell_f64(&f(&gi), &f(&gh), &f(&b_hn), &f(&hp));
        for j in 0..h {
            assert!((f64::from(h_new[j]) - want[j]).abs() < 1e-6, "h_new[{j}]");
        }
        let (mut dgi, mut dgh, mut dh_prev) = (vec![0.0; 3 * h], vec![0.0; 3 * h], vec![0.0; h]);
        let saved = Saved { r: &r, z: &z, n: &n, hn: &hn };
        backward_row(&dh_next, &dy, &saved, &hp, Grads { dgi: &mut dgi, dgh: &mut dgh, dh_prev: &mut dh_prev });
        // L = Σ_j (dy_j + dh_next_j) h_new_j; central differences in f64.
        let w: Vec<f64> = (0..h).map(|j| f64::from(dy[j] + dh_next[j])).collect();
        let loss = |gi: &[f64], gh: &[f64], b: &[f64], hp: &[f64]| {
            cell_f64(gi, gh, b, hp).iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()
        };
        let eps = 1e-6;
        let fd = |which: usize, k: usize| {
            let mut a = [f(&gi), f(&gh), f(&b_hn), f(&hp)];
            a[which][k] += eps;
            let up = loss(&a[0], &a[1], &a[2], &a[3]);
            a[which][k] -= 2.0 * eps;
            let down = loss(&a[0], &a[1], &a[2], &a[3]);
            (up - down) / (2.0 * eps)
        };
        for k in 0..3 * h {
            assert!((f64::from(dgi[k]) - fd(0, k)).abs() < 1e-5, "dgi[{k}] {} vs {}", dgi[k], fd(0, k));
            assert!((f64::from(dgh[k]) - fd(1, k)).abs() < 1e-5, "dgh[{k}]");
        }
        for j in 0..h {
            // ∂L/∂b_hn = the n part of ∂L/∂gh.
            assert!((f64::from(dgh[2 * h + j]) - fd(2, j)).abs() < 1e-5, "db_hn[{j}]");
            // Only the direct path z ⊙ dh; the caller adds dgh · W_h.
            assert!((f64::from(dh_prev[j]) - fd(3, j)).abs() < 1e-5, "dh_prev[{j}]");
        }
    }

    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let h = 37;
        let (gi, gh, b_hn, hp) =
            (pseudo(3 * h, 11, 3.0), pseudo(3 * h, 12, 3.0), pseudo(h, 13, 0.5), pseudo(h, 14, 0.9));
        let run = |f: &dyn Fn(SavedMut<'_>, &mut [f32])| {
            let mut v = vec![vec![0.0f32; h]; 5];
            let [r, z, n, hn, out] = v.get_disjoint_mut([0, 1, 2, 3, 4]).unwrap();
            f(SavedMut { r, z, n, hn }, out);
            v
        };
        let want = run(&|s, o| forward_row_portable(&gi, &gh, &b_hn, &hp, s, o));
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: feature checked.
                assert_eq!(run(&|s, o| unsafe { forward_row_avx2(&gi, &gh, &b_hn, &hp, s, o) }), want);
            }
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: feature checked.
                assert_eq!(run(&|s, o| unsafe { forward_row_avx512(&gi, &gh, &b_hn, &hp, s, o) }), want);
            }
        }
        assert_eq!(run(&|s, o| forward_row(&gi, &gh, &b_hn, &hp, s, o)), want);
    }
}
