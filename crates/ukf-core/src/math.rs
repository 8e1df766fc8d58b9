//! Float functions for the hot paths of this crate and its users (the slip
//! model's `wmr-slip`). Every one is correctly rounded (IEEE 754 requires it of
//! the square root; `floor` is exact), so results are bit-identical with and
//! without `std` and across platforms; only `ln` goes through `libm`, whose
//! result is the same everywhere.
//!
//! The square root is the hot one (two Cholesky factors a step). libm 0.2.16
//! computes it on x86 with inline assembly that emits the legacy SSE
//! `sqrtsd`; built for a CPU with AVX (`-C target-cpu=native`, x86-64-v3)
//! that instruction, mixed into VEX code, made a predict+update 2–3× slower
//! (`docs/performance.md`). So: with `std`, `f64::sqrt` (LLVM's `sqrt`,
//! which it encodes for the target: `vsqrtsd` under AVX); without `std` on
//! x86-64, the SSE2 intrinsic, which LLVM encodes the same way; elsewhere,
//! libm (its aarch64 and generic paths have no such issue).

/// The square root, correctly rounded, encoded for the target CPU.
///
/// # Example
///
/// ```
/// assert_eq!(ukf_core::math::sqrt(2.25), 1.5);
/// assert!(ukf_core::math::sqrt(-1.0).is_nan());
/// ```
///
/// # References
///
/// IEEE 754-2019 §5.4.1 (squareRoot is correctly rounded).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(all(not(feature = "std"), target_arch = "x86_64"))]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_sd, _mm_sqrt_pd};
        // SAFETY: SSE2 is part of the x86-64 baseline, so these intrinsics
        // are available on every x86-64 target; they touch no memory.
        unsafe { _mm_cvtsd_f64(_mm_sqrt_pd(_mm_set_sd(x))) }
    }
    #[cfg(all(not(feature = "std"), not(target_arch = "x86_64")))]
    {
        libm::sqrt(x)
    }
}

/// The floor (exact), through `libm`.
#[inline]
pub(crate) fn floor(x: f64) -> f64 {
    libm::floor(x)
}

/// The natural logarithm, through `libm` (the same result everywhere).
#[inline]
pub(crate) fn ln(x: f64) -> f64 {
    libm::log(x)
}

#[cfg(test)]
mod tests {
    /// The square root equals libm's (both are correctly rounded) bit for
    /// bit over 1e-300..1e300, and takes the special values as IEEE 754
    /// does.
    #[test]
    fn the_square_root_is_libms_bit_for_bit() {
        let mut x = 1e-300_f64;
        while x < 1e300 {
            for y in [x, x * 1.000_000_1, x * 3.7, x * 9.999] {
                assert_eq!(super::sqrt(y).to_bits(), libm::sqrt(y).to_bits(), "{y}");
            }
            x *= 7.3;
        }
        assert_eq!(super::sqrt(0.0), 0.0);
        assert!(super::sqrt(-1.0).is_nan());
        assert_eq!(super::sqrt(f64::INFINITY), f64::INFINITY);
    }
}
