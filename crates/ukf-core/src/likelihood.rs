//! The consistency measures: NIS, the innovation log-likelihood and
//! NEES.

use nalgebra::{SMatrix, SVector};

use crate::chol::{CholeskyPolicy, cholesky, forward_substitute};
use crate::error::{Quantity, UkfError};
use crate::finite::all_finite;

/// NIS and log-likelihood from the innovation and a factor of `P_yy`.
pub(crate) fn nis_and_loglik<const M: usize>(
    nu: &SVector<f64, M>,
    l: &SMatrix<f64, M, M>,
) -> (f64, f64) {
    let mut y = SVector::<f64, M>::zeros();
    nis_and_loglik_of(l, nu.as_slice(), y.as_mut_slice())
}

/// NIS `νᵀ (L Lᵀ)⁻¹ ν = ‖L⁻¹ ν‖²` (forward substitution into `y`) and the
/// log-likelihood, for a lower factor `L` in any `(row, col)`-indexed
/// storage: the one implementation the static filters (nalgebra) and the
/// dynamic filter (faer) share.
pub(crate) fn nis_and_loglik_of<L>(l: &L, nu: &[f64], y: &mut [f64]) -> (f64, f64)
where
    L: core::ops::Index<(usize, usize), Output = f64> + ?Sized,
{
    let m = nu.len().min(y.len());
    let mut nis = 0.0;
    for i in 0..m {
        let mut s = nu[i];
        for (j, yj) in y[..i].iter().enumerate() {
            s -= l[(i, j)] * yj;
        }
        y[i] = s * (1.0 / l[(i, i)]);
        nis += y[i] * y[i];
    }
    (nis, log_likelihood(nis, m, crate::chol::ln_det_of(l, m)))
}

/// The Gaussian log-likelihood `−½(NIS + m ln 2π + ln det P_yy)` of an
/// `m`-dimensional innovation: the one formula every filter reports.
pub(crate) fn log_likelihood(nis: f64, m: usize, ln_det: f64) -> f64 {
    -0.5 * (nis + (m as f64) * LN_2PI + ln_det)
}

/// Normalised estimation error squared `(x ⊖ truth)ᵀ P⁻¹ (x ⊖ truth)` given
/// an already-computed error (χ²_N under consistency).
///
/// # Errors
///
/// [`UkfError::NotPositiveDefinite`] if `P` is not PD,
/// [`UkfError::NonFinite`] for NaN/∞ input.
///
/// # Example
///
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// let e = Vector2::new(1.0, 2.0);
/// let p = Matrix2::new(1.0, 0.0, 0.0, 4.0);
/// assert!((ukf_core::nees(&e, &p).unwrap() - 2.0).abs() < 1e-15);
/// ```
pub fn nees<const N: usize>(
    error: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
) -> Result<f64, UkfError> {
    if !all_finite(error.as_slice()) {
        return Err(UkfError::NonFinite(Quantity::State));
    }
    let f = cholesky(p, CholeskyPolicy::Fail, Quantity::StateCovariance)?;
    Ok(forward_substitute(&f.l, error).norm_squared())
}

/// `ln(2π)`.
pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_5;

#[cfg(test)]
mod tests {
    #[test]
    fn ln_2pi_constant() {
        assert!((super::LN_2PI - (2.0 * core::f64::consts::PI).ln()).abs() < 1e-15);
    }
}
