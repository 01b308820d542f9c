//! The arithmetic precision of a network's matmuls (issue 20): fp32, or bf16 on the CPU's
//! AMX units with fp32 master weights, and the run-time check for those units.
//!
//! bf16 keeps fp32's exponent range with an 8-bit significand (unit roundoff 2⁻⁸), so it
//! needs no loss scaling; on a CPU it only pays where the matrix units are (AMX: a batched
//! 256 × 256 matmul is 4–5× faster than fp32). Without AMX, bf16 falls back to fp32.

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;
use tch::{Device, Kind, Tensor};

/// Unit roundoff of bf16 (round to nearest, 8 significant bits): |fl(x) − x| ≤ u·|x|.
pub const BF16_UNIT_ROUNDOFF: f64 = 1.0 / 256.0;

/// Unit roundoff of fp32 (the accumulators of the AMX dot products).
pub const FP32_UNIT_ROUNDOFF: f64 = 1.0 / 16_777_216.0;

/// The expected normwise relative error ‖ŷ − y‖ / ‖y‖ of a quantity that passes through
/// `roundings` independent roundings to bf16 on its way from fp32 inputs, with dot products
/// of length `reduction_len` accumulated in fp32 (AMX's TDPBF16PS; oneDNN).
///
/// Model (docs/precision.md): each rounding is x(1 + δ), δ independent, zero-mean, uniform
/// on [−u, u], so E δ² = u²/3; a rounding anywhere on the path reaches the output with gain
/// ≈ 1 (dense layers with random-sign weights, ReLU and LayerNorm keep relative errors), so
/// the variances add. A K-long dot product's rounding errors grow like √K, but so does its
/// value when the terms have random signs: K only enters through the fp32 accumulation
/// (√K·u₃₂, negligible). It would be √K·u if the accumulator were bf16, which it is not.
pub fn bf16_rms_relative_error(roundings: usize, reduction_len: usize) -> f64 {
    let (u, a) = (BF16_UNIT_ROUNDOFF, FP32_UNIT_ROUNDOFF);
    ((roundings as f64 * u * u + reduction_len as f64 * a * a) / 3.0).sqrt()
}

/// The normwise relative error that a ReLU (or a clip) adds to a gradient passing it when its
/// input carries a relative error `input_error` = ρ. Where the input z is near the kink the
/// mask flips: for z ~ N(0, σ²) and an error of RMS ρσ a fraction ≈ ρ/π of the units flip
/// (E|Δz| = ρσ√(2/π) times the density 1/(σ√(2π)) at 0), each passing its whole gradient or
/// none, against the half that pass it: √(2ρ/π). So a gradient's error scales like √u, not u:
/// ~7 % for ρ = 0.7 %, where the rounding alone gives ~1 %.
pub fn kink_gradient_relative_error(input_error: f64) -> f64 {
    (2.0 * input_error / std::f64::consts::PI).sqrt()
}

/// What the matmuls compute in. Weights, optimiser state and checkpoints are fp32 in both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in fp32 (the reference, and the default).
    #[default]
    Fp32,
    /// bf16 matmuls (weights cast from their fp32 masters at every forward), fp32 losses.
    Bf16,
}

impl Precision {
    /// The dtype of the matmul operands.
    pub fn kind(self) -> Kind {
        match self {
            Precision::Fp32 => Kind::Float,
            Precision::Bf16 => Kind::BFloat16,
        }
    }

    /// For `skip_serializing_if`: an fp32 config saves as it did before the key existed.
    pub fn is_fp32(&self) -> bool {
        *self == Precision::Fp32
    }

    /// The config name (`"fp32"`, `"bf16"`).
    pub fn name(self) -> &'static str {
        match self {
            Precision::Fp32 => "fp32",
            Precision::Bf16 => "bf16",
        }
    }

    /// The precision that will run on `device`: bf16 on a CPU without AMX-BF16 becomes fp32
    /// (bf16 arithmetic there is emulated and slower than fp32). `key` names the config key
    /// in the note printed, once per process, when that happens.
    pub fn resolve(self, device: Device, key: &str) -> Precision {
        let (effective, note) = self.resolve_with(device, key, amx_bf16_available());
        if let Some(note) = note {
            static ONCE: std::sync::Once = std::sync::Once::new();
            // No logging crate down here: one line on stderr, as the log would print it.
            ONCE.call_once(|| eprintln!(" WARN mosaud_nn::precision: {note}"));
        }
        effective
    }

    /// [`Precision::resolve`] with the AMX answer given: `(effective, why it fell back)`.
    pub fn resolve_with(self, device: Device, key: &str, amx: bool) -> (Precision, Option<String>) {
        match (self, device) {
            (Precision::Bf16, Device::Cpu) if !amx => (
                Precision::Fp32,
                Some(format!(
                    "`{key}` = \"bf16\" but this CPU has no AMX-BF16 units (no `amx_bf16` and `amx_tile` in /proc/cpuinfo): running in fp32"
                )),
            ),
            _ => (self, None),
        }
    }
}

/// `t` in `kind`: itself (no copy) when it already is, else a cast that autograd follows, so
/// gradients of a bf16 copy reach its fp32 master.
pub fn cast(t: &Tensor, kind: Kind) -> Tensor {
    if t.kind() == kind { t.shallow_clone() } else { t.to_kind(kind) }
}

/// `x·wᵀ + b` with `x`, `w` and `b` cast to `kind` (autograd follows the casts); the result
/// stays in `kind`, so layers can chain without casting back. In f32 it is exactly
/// `x.linear(w, b)`: the casts are no-ops.
pub fn linear_in(x: &Tensor, w: &Tensor, b: Option<&Tensor>, kind: Kind) -> Tensor {
    cast(x, kind).linear(&cast(w, kind), b.map(|b| cast(b, kind)))
}

/// `a · b` (`mm` for rank 2, `bmm` for rank 3) with both operands cast to `kind` and the
/// product cast to f32. In bf16, torch 2.15's CPU matmuls give bf16 operands no f32 output,
/// so the product is rounded once to bf16 (oneDNN accumulates in f32 before that). In f32 it
/// is exactly `a.mm(b)` / `a.bmm(b)`.
pub fn matmul_in(a: &Tensor, b: &Tensor, kind: Kind) -> Tensor {
    let (a, b) = (cast(a, kind), cast(b, kind));
    let p = if a.dim() == 2 { a.mm(&b) } else { a.bmm(&b) };
    cast(&p, Kind::Float)
}

/// Whether this CPU has AMX tiles with bf16 and the kernel enabled them (checked once).
/// `is_x86_feature_detected!("amx-bf16")` is still unstable (rustc 1.95), so this reads the
/// `flags` line of `/proc/cpuinfo`; the kernel lists `amx_tile` only when it has enabled the
/// tile state. Other systems: false.
pub fn amx_bf16_available() -> bool {
    static AMX: OnceLock<bool> = OnceLock::new();
    *AMX.get_or_init(|| std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|t| cpuinfo_has_amx_bf16(&t)))
}

/// `amx_bf16` and `amx_tile` in the first `flags` line of a `/proc/cpuinfo` text.
pub fn cpuinfo_has_amx_bf16(cpuinfo: &str) -> bool {
    let Some(flags) = cpuinfo.lines().find(|l| l.starts_with("flags")) else { return false };
    let flags = flags.split_once(':').map_or("", |(_, f)| f);
    let has = |flag: &str| flags.split_whitespace().any(|w| w == flag);
    has("amx_bf16") && has("amx_tile")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_unknown_ones_are_refused() {
        #[derive(Deserialize)]
        struct C {
            p: Precision,
        }
        assert_eq!(toml::from_str::<C>("p = \"bf16\"").unwrap().p, Precision::Bf16);
        assert_eq!(toml::from_str::<C>("p = \"fp32\"").unwrap().p, Precision::Fp32);
        let e = toml::from_str::<C>("p = \"fp16\"").err().unwrap().to_string();
        assert!(e.contains("fp16") && e.contains("bf16"), "{e}");
        assert_eq!((Precision::Bf16.kind(), Precision::Fp32.name()), (Kind::BFloat16, "fp32"));
    }

    #[test]
    fn bf16_falls_back_without_amx_on_the_cpu_only() {
        let (p, note) = Precision::Bf16.resolve_with(Device::Cpu, "sac.precision", false);
        assert_eq!(p, Precision::Fp32);
        assert!(note.unwrap().contains("`sac.precision`"));
        assert_eq!(Precision::Bf16.resolve_with(Device::Cpu, "k", true), (Precision::Bf16, None));
        assert_eq!(Precision::Bf16.resolve_with(Device::Cuda(0), "k", false), (Precision::Bf16, None));
        assert_eq!(Precision::Fp32.resolve_with(Device::Cpu, "k", false), (Precision::Fp32, None));
    }

    #[test]
    fn cpuinfo_flags_are_read_word_by_word() {
        let amx = "processor\t: 0\nflags\t\t: fpu avx512f amx_bf16 avx512_fp16 amx_tile amx_int8\n";
        assert!(cpuinfo_has_amx_bf16(amx));
        assert!(!cpuinfo_has_amx_bf16("flags\t\t: fpu avx512f avx512_bf16 amx_tile\n"));
        assert!(!cpuinfo_has_amx_bf16("flags\t\t: fpu amx_bf16x amx_tile\n"));
        assert!(!cpuinfo_has_amx_bf16("processor\t: 0\n"));
    }

    #[test]
    fn a_cast_to_the_same_kind_is_the_tensor_itself_and_gradients_reach_the_master() {
        let w = Tensor::from_slice(&[1.5f32, -2.0]).set_requires_grad(true);
        assert_eq!(cast(&w, Kind::Float).data_ptr(), w.data_ptr());
        let b = cast(&w, Kind::BFloat16);
        assert_eq!(b.kind(), Kind::BFloat16);
        (b * 3.0).to_kind(Kind::Float).sum(Kind::Float).backward();
        assert_eq!(w.grad().kind(), Kind::Float);
        assert!(w.grad().equal(&Tensor::from_slice(&[3.0f32, 3.0])));
    }
}
