//! `exp`, `sigmoid` and `tanh` for f32 that the compiler can vectorise.
//!
//! Why: the fused GRU kernels ([`crate::gru_cell`]) apply three of these per hidden unit.
//! `f32::exp` is a libm call per element, which LLVM does not vectorise; these are branch-free
//! polynomials that become SSE/AVX code inside a loop over a slice.
//!
//! Accuracy (tested over ±88 and near 0 against f64): `exp` within 2 ulp (relative 2.4e-7),
//! `sigmoid` within 1.5e-7 absolute, `tanh` within 2.5e-7 absolute, the same order as
//! torch's own vectorised (Sleef) versions, so golden tests at 1e-5 hold.

/// Inputs are clamped to this range: below, `exp` would be subnormal (returned as ≈ 1.2e-38);
/// above, it would overflow.
const EXP_LO: f32 = -87.33;
const EXP_HI: f32 = 88.37;

/// e^x: Cody–Waite reduction x = n·ln2 + r, |r| ≤ ln2/2, then the Cephes `expf` polynomial,
/// then scaling by 2^n through the exponent bits.
#[inline(always)]
#[allow(clippy::excessive_precision)] // the Cephes constants as published
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_375;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 · 2^23: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let x = x.clamp(EXP_LO, EXP_HI);
    // Plain `*` and `+`, not `mul_add`: without the FMA target feature `mul_add` is a libm call.
    let shifted = x * LOG2E + MAGIC;
    let n = shifted - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.987_569_1e-4_f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 5.000_000_1e-1;
    let er = (p * (r * r) + r) + 1.0;
    // The integer n sits in the low bits of `shifted` (offset 0x4B40_0000); 2^n is n + 127 in
    // the exponent field. Wrapping ops: they cannot overflow here, and overflow checks (on in
    // the dev profile) would stop the loop from being vectorised.
    let biased = shifted.to_bits().wrapping_sub(0x4B40_0000 - 127);
    let scale = f32::from_bits(biased << 23);
    er * scale
}

/// 1 / (1 + e^−x).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// tanh x = sign(x) · (1 − e^−2|x|) / (1 + e^−2|x|).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let e = exp(-2.0 * x.abs());
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> impl Iterator<Item = f32> {
        // Dense near 0 (where tanh/sigmoid have their slope) and across the whole range; under
        // Miri (an interpreter) every 97th point, which still spans both.
        let step = if cfg!(miri) { 97 } else { 1 };
        let near_zero = (-20_000..=20_000).step_by(step).map(|i| i as f32 * 1e-3);
        near_zero.chain((-8800..=8800).step_by(step).map(|i| i as f32 * 1e-2))
    }

    #[test]
    fn exp_is_within_two_ulp() {
        for x in grid().filter(|x| (EXP_LO..=EXP_HI).contains(x)) {
            let want = f64::from(x).exp();
            let got = f64::from(exp(x));
            let rel = ((got - want) / want).abs();
            assert!(rel < 2.4e-7, "exp({x}) = {got}, want {want} (rel {rel:e})");
        }
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-1000.0) > 0.0 && exp(-1000.0) < 1.3e-38);
        assert!(exp(1000.0).is_finite());
    }

    #[test]
    fn sigmoid_and_tanh_match_f64() {
        for x in grid() {
            let s = 1.0 / (1.0 + (-f64::from(x)).exp());
            assert!((f64::from(sigmoid(x)) - s).abs() < 1.5e-7, "sigmoid({x})");
            let t = f64::from(x).tanh();
            assert!((f64::from(tanh(x)) - t).abs() < 2.5e-7, "tanh({x}): {} vs {t}", tanh(x));
        }
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(-50.0), -1.0);
        assert_eq!(sigmoid(-200.0).min(1e-30), sigmoid(-200.0));
    }
}
