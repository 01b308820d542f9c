//! bf16 values as their bits: the upper half of an IEEE f32 (8 exponent bits, 7 stored
//! significand bits), the layout of torch's `BFloat16`. Conversions in plain integer
//! arithmetic so that loops over rows vectorise.

/// One bf16 value, as torch stores it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(transparent)]
pub struct Bf16(pub u16);

impl Bf16 {
    /// The exact f32 value (bf16 → f32 widens the significand with zeros).
    #[inline(always)]
    pub fn to_f32(self) -> f32 {
        f32::from_bits(u32::from(self.0) << 16)
    }

    /// `x` rounded to the nearest bf16, ties to even (as torch's conversion); NaN stays a
    /// (quiet) NaN; values past the largest finite bf16 round to infinity.
    #[inline(always)]
    pub fn from_f32(x: f32) -> Self {
        let bits = x.to_bits();
        let rounded = bits.wrapping_add(0x7FFF + ((bits >> 16) & 1)) >> 16;
        let nan = (bits >> 16) | 0x0040;
        Bf16((if x.is_nan() { nan } else { rounded }) as u16)
    }
}

/// An element type the row kernels read and write: computed in f32 either way.
pub trait Lane: Copy + Send + Sync {
    fn load(self) -> f32;
    fn store(x: f32) -> Self;
}

impl Lane for f32 {
    #[inline(always)]
    fn load(self) -> f32 {
        self
    }
    #[inline(always)]
    fn store(x: f32) -> Self {
        x
    }
}

impl Lane for Bf16 {
    #[inline(always)]
    fn load(self) -> f32 {
        self.to_f32()
    }
    #[inline(always)]
    fn store(x: f32) -> Self {
        Bf16::from_f32(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_to_nearest_even_and_keep_specials() {
        for x in [0.0f32, -0.0, 1.0, -2.5, 0.1, 3.0e38, 1.0e-30, f32::INFINITY, f32::NEG_INFINITY] {
            let b = Bf16::from_f32(x);
            let err = (b.to_f32() - x).abs();
            assert!(err <= x.abs() / 256.0 || (x.is_infinite() && b.to_f32() == x), "{x}: {}", b.to_f32());
        }
        // 1 + 2⁻⁸ is halfway between 1 and 1 + 2⁻⁷: ties to the even significand (1).
        assert_eq!(Bf16::from_f32(1.0 + 1.0 / 256.0).to_f32(), 1.0);
        // 1 + 3·2⁻⁸ is halfway between 1 + 2⁻⁷ and 1 + 2⁻⁶: ties up to the even one.
        assert_eq!(Bf16::from_f32(1.0 + 3.0 / 256.0).to_f32(), 1.0 + 4.0 / 256.0);
        assert_eq!(Bf16::from_f32(1.0 + 1.1 / 256.0).to_f32(), 1.0 + 2.0 / 256.0);
        assert!(Bf16::from_f32(f32::NAN).to_f32().is_nan());
        assert!(Bf16::from_f32(f32::from_bits(0x7F80_0001)).to_f32().is_nan(), "a NaN with low payload bits");
        assert_eq!(Bf16::from_f32(f32::MAX).to_f32(), f32::INFINITY, "past the largest bf16");
        assert_eq!(Bf16(0x3F80).to_f32(), 1.0);
    }
}
