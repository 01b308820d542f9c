//! One function compiled for AVX-512 and AVX2 as well as the baseline (SSE2), the best chosen
//! at run time: the row kernels are plain loops that the compiler vectorises for whatever
//! target features the function is compiled with.
//!
//! Each version runs the same code with plain `*` and `+` (no `mul_add`, which is a libm call
//! without FMA) and the same partial sums, so all give the same bits; under Miri the
//! detection reports neither feature and the baseline runs.

/// `multiversioned! { /// docs
///     pub fn name<T: Lane>(args…) -> Ret => body_fn }` defines `name`, which calls the
/// `#[inline(always)]` generic `body_fn` compiled under the best available target feature.
macro_rules! multiversioned {
    ($(#[$meta:meta])* pub fn $name:ident<T: Lane>($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty => $body:ident) => {
        $(#[$meta])*
        pub fn $name<T: Lane>($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512<T: Lane>($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2<T: Lane>($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                if std::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F (checked just above).
                    return unsafe { avx512($($arg),*) };
                }
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2 (checked just above).
                    return unsafe { avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use multiversioned;
