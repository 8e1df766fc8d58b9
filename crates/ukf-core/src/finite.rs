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

/// Whether every value is finite: `Σ 0·xᵢ` is 0 unless some `xᵢ` is NaN or
/// ±∞ (`0·∞` is NaN, and NaN propagates), one multiply-add per value on a
/// contiguous slice, with no early exit to defeat vectorisation. Pass a
/// matrix as `m.as_slice()`.
///
/// # Example
///
/// ```
/// assert!(ukf_core::all_finite(&[1.0, -2.0, 1e300, 0.0]));
/// assert!(!ukf_core::all_finite(&[1.0, f64::NAN]));
/// assert!(!ukf_core::all_finite(&[f64::NEG_INFINITY, 1.0, 2.0]));
/// ```
#[inline]
pub fn all_finite(v: &[f64]) -> bool {
    // Two independent sums, so pairs go through one packed multiply-add.
    let (mut a, mut b) = (0.0_f64, 0.0_f64);
    let mut pairs = v.chunks_exact(2);
    for p in &mut pairs {
        a += p[0] * 0.0;
        b += p[1] * 0.0;
    }
    for x in pairs.remainder() {
        a += x * 0.0;
    }
    a + b == 0.0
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
