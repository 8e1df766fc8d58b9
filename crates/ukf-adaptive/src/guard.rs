//! The PSD guard: symmetrize and clip eigenvalues into `[floor, ceiling]`.

use nalgebra::SMatrix;
use ukf_core::CheckedCovariance;

use crate::error::AdaptError;

/// Eigenvalue bounds for an adapted covariance.
///
/// # Example
///
/// ```
/// use ukf_adaptive::Bounds;
/// assert!(Bounds::new(1e-6, 1e3).is_ok());
/// assert!(Bounds::new(1.0, 0.5).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Bounds {
    /// Smallest allowed eigenvalue.
    pub floor: f64,
    /// Largest allowed eigenvalue.
    pub ceiling: f64,
}

impl Bounds {
    /// Bounds `[floor, ceiling]`.
    ///
    /// # Errors
    ///
    /// [`AdaptError::InvalidBound`] for negative or NaN values,
    /// [`AdaptError::FloorAboveCeiling`] if `floor > ceiling`.
    pub fn new(floor: f64, ceiling: f64) -> Result<Self, AdaptError> {
        let b = Self { floor, ceiling };
        b.validate("bounds", false)?;
        Ok(b)
    }

    pub(crate) fn validate(
        &self,
        which: &'static str,
        strictly_positive: bool,
    ) -> Result<(), AdaptError> {
        let floor_ok = self.floor.is_finite() && self.floor >= 0.0;
        if !floor_ok || (strictly_positive && self.floor <= 0.0) {
            return Err(AdaptError::InvalidBound {
                which,
                value: self.floor,
            });
        }
        if self.ceiling.is_nan() || self.ceiling < 0.0 {
            return Err(AdaptError::InvalidBound {
                which,
                value: self.ceiling,
            });
        }
        if self.floor > self.ceiling {
            return Err(AdaptError::FloorAboveCeiling {
                which,
                floor: self.floor,
                ceiling: self.ceiling,
            });
        }
        Ok(())
    }
}

/// How the PSD guard enforces the eigenvalue bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum PsdGuard {
    /// Symmetrize and clip every eigenvalue into `[floor, ceiling]` exactly
    /// (`V clamp(Λ) Vᵀ`, the nearest such matrix in the Frobenius norm). Costs
    /// a Jacobi eigen decomposition whenever the matrix is not provably inside
    /// the bounds — about 2 µs at n = 6.
    Clip,
    /// Symmetrize; if the matrix is PSD (a Cholesky of `A + τI` with
    /// `τ = 1e-12·tr(A)/n` succeeds) lift it by `(floor + τ) I`, so every
    /// eigenvalue is at least the floor and none moves by more than
    /// `floor + τ`; otherwise (indefinite, or above the ceiling by the
    /// Gershgorin bound) fall back to [`Clip`](Self::Clip). The default:
    /// `K C Kᵀ` and `C + spread` are PSD by construction, so the common path
    /// costs one Cholesky instead of an eigen decomposition.
    #[default]
    Lift,
}

/// Enforce `bounds` on the eigenvalues of `a` with the chosen `guard`
/// (see [`PsdGuard`]). Non-finite input becomes `ceiling · I` if the ceiling
/// is finite, else `floor · I` (the guard never returns NaN).
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_adaptive::{guard_psd, Bounds, PsdGuard};
/// let rank_one = Matrix2::new(1.0, 1.0, 1.0, 1.0);
/// let m = guard_psd(&rank_one, Bounds { floor: 1e-6, ceiling: 10.0 }, PsdGuard::Lift);
/// let e = m.symmetric_eigen().eigenvalues;
/// assert!(e.min() >= 1e-6 && (m - rank_one).norm() < 2e-6);
/// ```
pub fn guard_psd<const D: usize>(
    a: &SMatrix<f64, D, D>,
    bounds: Bounds,
    guard: PsdGuard,
) -> SMatrix<f64, D, D> {
    match guard_checked(a, bounds, guard) {
        Guarded::Lifted(c) => *c.matrix(),
        Guarded::Clipped(m) => m,
    }
}

/// What [`guard_checked`] returns: the lifted matrix with its proof, or the
/// clipped one.
pub(crate) enum Guarded<const D: usize> {
    /// The [`PsdGuard::Lift`] path applied.
    Lifted(CheckedCovariance<D>),
    /// [`clip_eigenvalues`] (chosen, or the lift's fallback).
    Clipped(SMatrix<f64, D, D>),
}

/// [`guard_psd`], keeping the proof of the lift: the factorisation that
/// decides the lift is the one a filter would otherwise repeat.
pub(crate) fn guard_checked<const D: usize>(
    a: &SMatrix<f64, D, D>,
    bounds: Bounds,
    guard: PsdGuard,
) -> Guarded<D> {
    if let Some(c) = (guard == PsdGuard::Lift).then(|| lift(a, bounds)).flatten() {
        return Guarded::Lifted(c);
    }
    Guarded::Clipped(clip_eigenvalues(a, bounds))
}

/// The [`PsdGuard::Lift`] path: `sym(a) + τI` lifted by the floor, if it
/// factorises and the Gershgorin bound keeps the result under the ceiling.
fn lift<const D: usize>(a: &SMatrix<f64, D, D>, bounds: Bounds) -> Option<CheckedCovariance<D>> {
    if ukf_core::all_finite(a.as_slice()) {
        let sym = ukf_core::symmetrize(a);
        let mut upper = f64::NEG_INFINITY;
        let mut tr = 0.0;
        for i in 0..D {
            let mut radius = 0.0;
            for j in 0..D {
                if j != i {
                    radius += sym[(i, j)].abs();
                }
            }
            upper = upper.max(sym[(i, i)] + radius);
            tr += sym[(i, i)];
        }
        let tau = (1e-12 * tr.abs() / D.max(1) as f64).max(f64::MIN_POSITIVE);
        if upper + bounds.floor + tau <= bounds.ceiling {
            let mut shifted = sym;
            for i in 0..D {
                shifted[(i, i)] += tau;
            }
            // Exactly symmetric (mirrored sums plus a diagonal), so the
            // lift is refused only if the factorisation fails.
            return CheckedCovariance::lifted(&shifted, bounds.floor);
        }
    }
    None
}

/// Symmetrize `a` and clip its eigenvalues into `[bounds.floor,
/// bounds.ceiling]`: `V clamp(Λ) Vᵀ`. Non-finite input becomes
/// `ceiling · I` if the ceiling is finite, else `floor · I` (the guard never
/// returns NaN).
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_adaptive::{clip_eigenvalues, Bounds};
/// let m = clip_eigenvalues(&Matrix2::new(1.0, 2.0, 2.0, 1.0), Bounds { floor: 0.1, ceiling: 2.0 });
/// let e = m.symmetric_eigen().eigenvalues;
/// assert!(e.min() >= 0.1 - 1e-12 && e.max() <= 2.0 + 1e-12);
/// ```
pub fn clip_eigenvalues<const D: usize>(
    a: &SMatrix<f64, D, D>,
    bounds: Bounds,
) -> SMatrix<f64, D, D> {
    if !ukf_core::all_finite(a.as_slice()) {
        let v = if bounds.ceiling.is_finite() {
            bounds.ceiling
        } else {
            bounds.floor
        };
        return SMatrix::<f64, D, D>::identity() * v;
    }
    let sym = ukf_core::symmetrize(a);
    // Fast path: every Gershgorin disc inside the bounds means every
    // eigenvalue is, and no decomposition is needed.
    let mut inside = true;
    for i in 0..D {
        let mut radius = 0.0;
        for j in 0..D {
            if j != i {
                radius += sym[(i, j)].abs();
            }
        }
        let c = sym[(i, i)];
        if c - radius < bounds.floor || c + radius > bounds.ceiling {
            inside = false;
            break;
        }
    }
    if inside {
        return sym;
    }
    let (vals, vecs) = ukf_core::symmetric_eigen(&sym);
    let mut clipped = vals;
    let mut changed = false;
    for v in clipped.iter_mut() {
        let c = v.clamp(bounds.floor, bounds.ceiling);
        if c != *v {
            changed = true;
            *v = c;
        }
    }
    if !changed {
        return sym;
    }
    ukf_core::symmetrize(&(vecs * SMatrix::<f64, D, D>::from_diagonal(&clipped) * vecs.transpose()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn clips_into_bounds_and_keeps_inside_matrices() {
        let a = Matrix3::new(4.0, 1.0, 0.0, 1.0, -3.0, 0.5, 0.0, 0.5, 1e-9);
        let b = Bounds {
            floor: 1e-3,
            ceiling: 2.0,
        };
        let m = clip_eigenvalues(&a, b);
        let e = m.symmetric_eigen().eigenvalues;
        assert!(e.min() >= 1e-3 - 1e-12, "{e}");
        assert!(e.max() <= 2.0 + 1e-12, "{e}");
        assert_eq!(m, m.transpose());
        let inside = Matrix3::from_diagonal_element(0.5);
        assert_eq!(clip_eigenvalues(&inside, b), inside);
        let nan = Matrix3::from_diagonal_element(f64::NAN);
        assert_eq!(
            clip_eigenvalues(&nan, b),
            Matrix3::from_diagonal_element(2.0)
        );
    }
}
