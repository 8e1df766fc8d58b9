//! Input checks: NaN/∞ and the time step.

use nalgebra::{SMatrix, SVector};

use crate::error::{Quantity, UkfError};

/// Reject NaN/∞ in a vector.
pub(crate) fn check_finite<const D: usize>(
    v: &SVector<f64, D>,
    what: Quantity,
) -> Result<(), UkfError> {
    if all_finite(v.as_slice()) {
        Ok(())
    } else {
        Err(UkfError::NonFinite(what))
    }
}

/// Whether every value is finite.
///
/// The fast path sums the values: a NaN or ±∞ anywhere makes the sum NaN or
/// ±∞, so a finite sum proves every value finite, at one add per value on a
/// contiguous slice with no early exit to defeat vectorisation. A sum that is
/// not finite is checked again by `Σ 0·xᵢ`, which is 0 unless some `xᵢ` is
/// NaN or ±∞ (`0·∞` is NaN), so finite values whose sum overflows still
/// pass. Pass a matrix as `m.as_slice()`.
///
/// # Example
///
/// ```
/// assert!(ukf_core::all_finite(&[1.0, -2.0, 1e300, 0.0]));
/// assert!(ukf_core::all_finite(&[f64::MAX, f64::MAX, -f64::MAX]));
/// assert!(!ukf_core::all_finite(&[1.0, f64::NAN]));
/// assert!(!ukf_core::all_finite(&[f64::NEG_INFINITY, 1.0, 2.0]));
/// ```
#[inline]
pub fn all_finite(v: &[f64]) -> bool {
    // `s · 0` is ±0 for finite `s`, NaN for NaN or ±∞ (one multiply and a
    // compare; `is_finite` measured more in some of its inlined copies).
    pair_sum(v, |x| x) * 0.0 == 0.0 || pair_sum(v, |x| x * 0.0) == 0.0
}

/// `Σ f(xᵢ)` in four independent sums, so pairs go through packed adds in
/// two chains of a quarter of the length each (the sum's latency, not its
/// adds, is what a check right after the values are written waits on).
#[inline(always)]
fn pair_sum(v: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0_f64; 4];
    let mut quads = v.chunks_exact(4);
    for q in &mut quads {
        for (a, x) in acc.iter_mut().zip(q) {
            *a += f(*x);
        }
    }
    for (a, x) in acc.iter_mut().zip(quads.remainder()) {
        *a += f(*x);
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3])
}

/// Reject NaN/∞ and non-positive `dt`.
pub(crate) fn check_dt(dt: f64) -> Result<(), UkfError> {
    if !dt.is_finite() {
        return Err(UkfError::NonFinite(Quantity::TimeStep));
    }
    if dt <= 0.0 {
        return Err(UkfError::NonPositiveTimeStep { dt });
    }
    Ok(())
}

/// Reject NaN/∞ in a matrix.
pub(crate) fn check_finite_mat<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    what: Quantity,
) -> Result<(), UkfError> {
    if all_finite(m.as_slice()) {
        Ok(())
    } else {
        Err(UkfError::NonFinite(what))
    }
}

#[cfg(test)]
mod tests {
    use super::all_finite;
    use proptest::prelude::*;

    /// Values from every class: small, huge (their sums overflow), zeros,
    /// subnormals, and the non-finite ones.
    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -1e3..1e3_f64,
            2 => prop_oneof![Just(f64::MAX), Just(-f64::MAX), Just(1.7e308), Just(-1.7e308)],
            1 => prop_oneof![Just(0.0), Just(-0.0), Just(f64::MIN_POSITIVE / 4.0)],
            1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        ]
    }

    proptest! {
        /// The sum's fast path and its fallback agree with the definition
        /// for every length (odd lengths take the remainder).
        #[test]
        fn all_finite_is_every_value_finite(v in prop::collection::vec(value(), 0..40)) {
            prop_assert_eq!(all_finite(&v), v.iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn overflowing_finite_sums_pass_and_cancelling_infinities_fail() {
        assert!(all_finite(&[f64::MAX; 7]));
        assert!(all_finite(&[f64::MAX, -f64::MAX, f64::MAX, f64::MAX]));
        assert!(!all_finite(&[f64::INFINITY, f64::NEG_INFINITY]));
        assert!(!all_finite(&[f64::MAX, f64::MAX, f64::NAN]));
        assert!(all_finite(&[]));
    }
}
