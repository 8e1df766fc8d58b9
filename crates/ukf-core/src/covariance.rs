//! A noise covariance checked once ([`CheckedCovariance`]): the filters
//! install it without checking it again.

use nalgebra::SMatrix;

use crate::chol::{check_psd, is_positive_definite, symmetrize};
use crate::error::{Quantity, UkfError};

/// A noise covariance (`Q` of eq 15, `R` of eq 18) known to be finite,
/// exactly symmetric and positive semi-definite, so that
/// [`SigmaFilter::set_checked_noise`](crate::SigmaFilter::set_checked_noise)
/// installs it without testing it again.
///
/// There are two ways to get one:
/// - [`new`](Self::new) runs the filters' own test, the one
///   [`SigmaFilter::set_process_noise`](crate::SigmaFilter::set_process_noise)
///   runs;
/// - [`lifted`](Self::lifted) adds a non-negative diagonal to a matrix whose
///   Cholesky factorisation has just succeeded. This is what an adaptive
///   scheme's guard does every step, so the step pays for one factorisation
///   instead of two.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_core::{CheckedCovariance, Quantity};
/// let spd = Matrix2::new(2.0, 1.0, 1.0, 2.0);
/// let q = CheckedCovariance::new(&spd, Quantity::ProcessNoise).unwrap();
/// assert_eq!(*q.matrix(), spd);
/// let indefinite = Matrix2::new(1.0, 2.0, 2.0, 1.0);
/// assert!(CheckedCovariance::new(&indefinite, Quantity::ProcessNoise).is_err());
/// let lifted = CheckedCovariance::lifted(&spd, 0.5).unwrap();
/// assert_eq!(*lifted.matrix(), spd + Matrix2::identity() * 0.5);
/// assert!(CheckedCovariance::lifted(&indefinite, 0.5).is_none());
/// // Only the lift proves definiteness (`new` accepts a singular matrix).
/// assert!(lifted.is_definite() && !q.is_definite());
/// ```
///
/// # References
///
/// Golub & Van Loan, *Matrix Computations*, 4th ed., §4.2 (a symmetric
/// matrix is positive definite iff its Cholesky factorisation exists;
/// adding a non-negative diagonal keeps it so).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CheckedCovariance<const D: usize> {
    m: SMatrix<f64, D, D>,
    /// Whether a successful Cholesky factorisation proved `m` positive
    /// definite (not just semi-definite).
    definite: bool,
}

impl<const D: usize> CheckedCovariance<D> {
    /// `a` if it passes the filters' test for a noise covariance: finite,
    /// symmetric to 1e-9 (relative), and `a + τI` factorises with
    /// `τ = 1e-12 · mean |aᵢᵢ|`. Kept as `(a + aᵀ)/2`, the matrix a filter
    /// would install.
    ///
    /// # Errors
    ///
    /// [`UkfError::NonFinite`], [`UkfError::NotSymmetric`] or
    /// [`UkfError::NotPositiveDefinite`], naming `what`.
    pub fn new(a: &SMatrix<f64, D, D>, what: Quantity) -> Result<Self, UkfError> {
        check_psd(a, what)?;
        Ok(Self {
            m: symmetrize(a),
            definite: false,
        })
    }

    /// `a + lift · I` when `a` is exactly symmetric and its Cholesky
    /// factorisation succeeds (every pivot positive and finite, which also
    /// makes `a` finite), `lift` is finite and non-negative, and the lifted
    /// diagonal is finite. Otherwise `None`.
    ///
    /// The rounded sum `aᵢᵢ + lift` is never below `aᵢᵢ`, so the result is
    /// `a` plus a non-negative diagonal: positive definite.
    pub fn lifted(a: &SMatrix<f64, D, D>, lift: f64) -> Option<Self> {
        let proven =
            (0.0..f64::INFINITY).contains(&lift) && exactly_symmetric(a) && is_positive_definite(a);
        if !proven {
            return None;
        }
        let mut m = *a;
        for i in 0..D {
            m[(i, i)] += lift;
            if !(m[(i, i)] < f64::INFINITY) {
                return None;
            }
        }
        Some(Self { m, definite: true })
    }

    /// The matrix.
    pub fn matrix(&self) -> &SMatrix<f64, D, D> {
        &self.m
    }

    /// Whether the matrix is proven positive definite: true for
    /// [`lifted`](Self::lifted) (a factorisation succeeded and a
    /// non-negative diagonal was added), false for [`new`](Self::new),
    /// whose test admits a singular matrix. A filter that needs `R`
    /// definite but not its factor (the additive [`Ukf`](crate::Ukf))
    /// installs a definite one without factorising it again.
    pub fn is_definite(&self) -> bool {
        self.definite
    }
}

/// Whether `a` equals its transpose entry for entry (NaN never does).
fn exactly_symmetric<const D: usize>(a: &SMatrix<f64, D, D>) -> bool {
    let s = a.as_slice();
    let mut same = true;
    for j in 0..D {
        for i in j + 1..D {
            same &= s[j * D + i] == s[i * D + j];
        }
    }
    same
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn spd() -> Matrix3<f64> {
        Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0)
    }

    #[test]
    fn lifting_refuses_what_it_cannot_prove() {
        assert!(CheckedCovariance::lifted(&spd(), 0.0).is_some());
        assert!(CheckedCovariance::lifted(&spd(), 1e-9).is_some());
        for lift in [-1e-300, f64::NAN, f64::INFINITY] {
            assert!(CheckedCovariance::lifted(&spd(), lift).is_none(), "{lift}");
        }
        // Asymmetric by one ulp above and below the diagonal.
        for (i, j) in [(1, 0), (0, 2), (2, 1)] {
            let mut a = spd();
            a[(i, j)] = f64::from_bits(a[(i, j)].to_bits() + 1);
            assert!(CheckedCovariance::lifted(&a, 0.0).is_none(), "({i}, {j})");
        }
        // Singular, indefinite, non-finite anywhere.
        let singular = Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(CheckedCovariance::lifted(&singular, 0.0).is_none());
        assert!(CheckedCovariance::lifted(&-spd(), 0.0).is_none());
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for (i, j) in [(0, 0), (1, 0), (2, 2), (2, 0)] {
                let mut a = spd();
                a[(i, j)] = v;
                a[(j, i)] = v;
                assert!(
                    CheckedCovariance::lifted(&a, 0.0).is_none(),
                    "{v} at ({i}, {j})"
                );
            }
        }
        // A diagonal that overflows when lifted.
        let huge = Matrix3::from_diagonal_element(f64::MAX);
        assert!(CheckedCovariance::lifted(&huge, 0.0).is_some());
        assert!(CheckedCovariance::lifted(&huge, f64::MAX).is_none());
    }

    #[test]
    fn new_is_the_filters_test_and_keeps_the_symmetrized_matrix() {
        let mut a = spd();
        a[(1, 0)] += 1e-12;
        let c = CheckedCovariance::new(&a, Quantity::ProcessNoise).unwrap();
        assert_eq!(*c.matrix(), symmetrize(&a));
        assert_eq!(
            CheckedCovariance::new(&-spd(), Quantity::MeasurementNoise).unwrap_err(),
            UkfError::NotPositiveDefinite(Quantity::MeasurementNoise)
        );
        // PSD but singular passes, as for `set_process_noise`.
        assert!(CheckedCovariance::new(&Matrix3::zeros(), Quantity::ProcessNoise).is_ok());
    }
}
