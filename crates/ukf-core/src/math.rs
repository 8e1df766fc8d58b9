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
//!
//! The one exception is opt-in: with the `fma` feature, on a target with
//! hardware fused multiply-add, the sums of products round once per term
//! ([`madd`]), and the last bits differ from every other build.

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

/// `c + a·b`: one multiply and one add, each rounded, unless the `fma`
/// feature is on and the target has fused multiply-add (`-C
/// target-cpu=native` on a CPU with FMA, x86-64-v3, aarch64), where it is
/// one fused multiply-add, rounded once.
///
/// The covariance products, the Cholesky factors' column updates, the
/// triangular solves and the means add their terms as it does (through
/// this module's `add_product!` and `sub_product!`). Off (the default), every build
/// computes the same bits; on, a build with FMA gives other last bits (and
/// a shorter dependency chain per product: `docs/performance.md`), so it
/// does not reproduce the committed results bit for bit.
///
/// # Example
///
/// ```
/// // 0.1 · 10 − 1 is 2⁻⁵⁴ rounded once, 0 rounded twice.
/// let r = ukf_core::math::madd(0.1, 10.0, -1.0);
/// assert!(r == 0.0 || r == 5.551115123125783e-17);
/// ```
///
/// # References
///
/// IEEE 754-2019 §5.4.1 (fusedMultiplyAdd rounds once).
#[inline(always)]
pub fn madd(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(all(
        feature = "fma",
        feature = "std",
        any(target_feature = "fma", target_arch = "aarch64")
    ))]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(all(
        feature = "fma",
        feature = "std",
        any(target_feature = "fma", target_arch = "aarch64")
    )))]
    {
        c + a * b
    }
}

/// An operand of [`add_product`] and [`sub_product`]: a value or a
/// reference to one (the loops multiply references, as they did before).
pub(crate) trait Operand {
    /// The value.
    #[allow(dead_code)] // Read only by the fused expansions.
    fn value(self) -> f64;
}

impl Operand for f64 {
    #[inline(always)]
    fn value(self) -> f64 {
        self
    }
}

impl Operand for &f64 {
    #[inline(always)]
    fn value(self) -> f64 {
        *self
    }
}

/// `$acc += $a * $b` as [`madd`] computes it, written as the compound
/// assignment itself in a build that does not fuse, so such a build
/// compiles the very expression the loops had before the `fma` feature
/// (a call of `madd`, inlined, measured some tens of instructions a step
/// more: `docs/performance.md`).
macro_rules! add_product {
    ($acc:expr, $a:expr, $b:expr) => {{
        #[cfg(all(
            feature = "fma",
            feature = "std",
            any(target_feature = "fma", target_arch = "aarch64")
        ))]
        {
            $acc = $crate::math::Operand::value($a).mul_add($crate::math::Operand::value($b), $acc);
        }
        #[cfg(not(all(
            feature = "fma",
            feature = "std",
            any(target_feature = "fma", target_arch = "aarch64")
        )))]
        {
            $acc += $a * $b;
        }
    }};
}
pub(crate) use add_product;

/// `$acc -= $a * $b` as [`madd`] of `−$a` computes it (negation is
/// exact); in a build that does not fuse, the compound assignment itself
/// (as [`add_product`]).
macro_rules! sub_product {
    ($acc:expr, $a:expr, $b:expr) => {{
        #[cfg(all(
            feature = "fma",
            feature = "std",
            any(target_feature = "fma", target_arch = "aarch64")
        ))]
        {
            $acc =
                (-$crate::math::Operand::value($a)).mul_add($crate::math::Operand::value($b), $acc);
        }
        #[cfg(not(all(
            feature = "fma",
            feature = "std",
            any(target_feature = "fma", target_arch = "aarch64")
        )))]
        {
            $acc -= $a * $b;
        }
    }};
}
pub(crate) use sub_product;

/// Whether [`madd`] is fused in this build (the `fma` feature with `std`,
/// on a target with hardware fused multiply-add).
///
/// # Example
///
/// ```
/// let r = ukf_core::math::madd(0.1, 10.0, -1.0);
/// assert_eq!(r != 0.0, ukf_core::math::FUSED);
/// ```
pub const FUSED: bool = cfg!(all(
    feature = "fma",
    feature = "std",
    any(target_feature = "fma", target_arch = "aarch64")
));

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

    /// `madd` and the two macros are libm's software `fma` (rounded once)
    /// bit for bit when the build fuses, and the multiply then the add
    /// (rounded twice) otherwise, over products whose two roundings differ.
    #[test]
    fn madd_rounds_once_exactly_when_fused() {
        let mut differ = 0;
        for i in 1..2000 {
            let a = 0.1 + f64::from(i) * 1.000_000_7e-3;
            let b = 10.0 - f64::from(i) * 3.1e-3;
            let c = -(a * b);
            let got = super::madd(a, b, c);
            let fused = libm::fma(a, b, c);
            differ += usize::from(fused != c + a * b);
            let want = if super::FUSED { fused } else { c + a * b };
            assert_eq!(got.to_bits(), want.to_bits(), "{a} {b} {c}");
            let (mut sum, mut diff) = (c, -c);
            super::add_product!(sum, a, b);
            super::sub_product!(diff, a, b);
            assert_eq!(sum.to_bits(), want.to_bits(), "{a} {b} {c}");
            let want = if super::FUSED {
                libm::fma(-a, b, -c)
            } else {
                -c - a * b
            };
            assert_eq!(diff.to_bits(), want.to_bits(), "{a} {b} {c}");
        }
        assert!(differ > 1000, "{differ}");
    }

    /// With `UKF_CORE_EXPECT_FUSED` set (CI's build of the `fma` feature
    /// for x86-64-v3), the build must fuse: otherwise the test above
    /// checked the unfused arithmetic and said nothing of the fused.
    #[test]
    fn the_build_fuses_where_it_is_expected_to() {
        if std::env::var_os("UKF_CORE_EXPECT_FUSED").is_some() {
            let fused = core::hint::black_box(super::FUSED);
            assert!(fused, "the fma feature did not fuse in this build");
        }
    }
}
