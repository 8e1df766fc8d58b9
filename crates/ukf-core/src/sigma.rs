//! Sigma-point families: where the points go and how they are weighted.

use nalgebra::{SMatrix, SVector};

use crate::columns::put_column;
use crate::error::UkfError;
use crate::math;
use crate::model::Manifold;

/// Number of sigma points a `2n + 1` family needs at dimension `n`; use it to
/// size the const-generic capacity `S` of the filters, e.g.
/// `Ukf<6, 3, 2, { ukf_core::sigma_count(6) }>`.
///
/// # Example
///
/// ```
/// assert_eq!(ukf_core::sigma_count(6), 13);
/// ```
pub const fn sigma_count(n: usize) -> usize {
    2 * n + 1
}

/// A sigma-point family. Each variant documents its points `𝒳ᵢ`, weights and
/// the constraint it enforces.
///
/// All families match the first two moments of `N(x, P)` exactly, so the
/// unscented transform of a linear map is exact for every family.
///
/// # Example
///
/// The paper's setting (section 5.1: α=1, β=2, κ=0) at n=6:
///
/// ```
/// use ukf_core::SigmaFamily;
/// let w = SigmaFamily::PAPER.weights::<13>(6).unwrap();
/// assert_eq!(w.mean[0], 0.0);
/// assert_eq!(w.cov[0], 2.0);
/// assert!((w.mean[1] - 1.0 / 12.0).abs() < 1e-15);
/// ```
///
/// # References
///
/// - R. van der Merwe, *Sigma-Point Kalman Filters for Probabilistic Inference
///   in Dynamic State-Space Models*, PhD thesis, OHSU, 2004.
/// - S. J. Julier, J. K. Uhlmann, "A new extension of the Kalman filter to
///   nonlinear systems", SPIE AeroSense, 1997.
/// - S. J. Julier, "The spherical simplex unscented transformation", ACC 2003;
///   the `n + 1` point construction follows FilterPy's `SimplexSigmaPoints`.
/// - I. Arasaratnam, S. Haykin, "Cubature Kalman filters", IEEE TAC 54(6), 2009.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum SigmaFamily {
    /// Van der Merwe's scaled points (eqs 14, 16, 17):
    /// `λ = α²(n+κ) − n`, `γ = √(n+λ)`, `𝒳₀ = x`, `𝒳ᵢ = x ± γ √P`,
    /// `W₀ᵐ = λ/(n+λ)`, `W₀ᶜ = W₀ᵐ + 1 − α² + β`, `Wᵢ = 1/(2(n+λ))`.
    /// `2n + 1` points. Requires `α > 0`, finite `β`, and `n + λ > 0`.
    MerweScaled {
        /// Spread α (paper's α_F).
        alpha: f64,
        /// Prior-knowledge term β (paper's β_F; 2 is optimal for Gaussians).
        beta: f64,
        /// Secondary scaling κ.
        kappa: f64,
    },
    /// Julier & Uhlmann's original points: `γ = √(n+κ)`,
    /// `W₀ = κ/(n+κ)`, `Wᵢ = 1/(2(n+κ))` (mean and covariance weights equal).
    /// `2n + 1` points. Requires `n + κ > 0`.
    Julier {
        /// κ (`n + κ = 3` is the classic Gaussian choice).
        kappa: f64,
    },
    /// `n + 1` simplex points with equal weights `1/(n+1)`:
    /// `𝒳ⱼ = x + √P · √n · I*ⱼ`, where row `d` of `I*` has `d` entries
    /// `1/√(λ d(d+1))`, then `−d/√(λ d(d+1))`, then zeros, with `λ = n/(n+1)`.
    /// The cheapest family; its points are not symmetric, so third moments
    /// are not matched.
    Simplex,
    /// The third-degree spherical-radial cubature rule: `2n` points
    /// `x ± √n √P`, all weights `1/(2n)`, no centre point.
    SphericalCubature,
}

impl Default for SigmaFamily {
    /// The paper's setting, [`SigmaFamily::PAPER`].
    fn default() -> Self {
        Self::PAPER
    }
}

/// Weights (and the scale γ) of a sigma-point family at one dimension, stored
/// in a fixed capacity `S`; slots past `count` are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SigmaWeights<const S: usize> {
    /// Mean weights `Wᵢᵐ`; they sum to 1.
    pub mean: SVector<f64, S>,
    /// Covariance weights `Wᵢᶜ`.
    pub cov: SVector<f64, S>,
    /// Number of points in use.
    pub count: usize,
    /// The scale `γ` that multiplies the columns of `√P` (symmetric families).
    pub gamma: f64,
    /// The family these weights belong to.
    pub family: SigmaFamily,
    /// The dimension `n` they were computed for.
    pub dim: usize,
}

impl SigmaFamily {
    /// The paper's setting: van der Merwe with α=1, β=2, κ=0 (section 5.1).
    /// (The paper also prints "γ = 0", which is inconsistent with eq 17,
    /// `γ = √(n+λ)`; we read it as κ = 0, see `docs/reproduction.md`.)
    pub const PAPER: SigmaFamily = SigmaFamily::MerweScaled {
        alpha: 1.0,
        beta: 2.0,
        kappa: 0.0,
    };

    /// Number of sigma points at dimension `n`.
    ///
    /// # Example
    ///
    /// ```
    /// use ukf_core::SigmaFamily;
    /// assert_eq!(SigmaFamily::Simplex.num_points(6), 7);
    /// assert_eq!(SigmaFamily::SphericalCubature.num_points(6), 12);
    /// assert_eq!(SigmaFamily::PAPER.num_points(6), 13);
    /// ```
    pub fn num_points(&self, n: usize) -> usize {
        match self {
            SigmaFamily::MerweScaled { .. } | SigmaFamily::Julier { .. } => 2 * n + 1,
            SigmaFamily::Simplex => n + 1,
            SigmaFamily::SphericalCubature => 2 * n,
        }
    }

    /// `λ` of the scaled families (`None` for simplex and cubature).
    pub fn lambda(&self, n: usize) -> Option<f64> {
        let nf = n as f64;
        match *self {
            SigmaFamily::MerweScaled { alpha, kappa, .. } => {
                Some(alpha * alpha * (nf + kappa) - nf)
            }
            SigmaFamily::Julier { kappa } => Some(kappa),
            _ => None,
        }
    }

    /// Compute the weights at dimension `n` into capacity `S`.
    ///
    /// # Errors
    ///
    /// [`UkfError::InvalidSigmaParameters`] if `n = 0`, a parameter is not
    /// finite, `α ≤ 0`, or `n + λ ≤ 0`; [`UkfError::SigmaCapacity`] if `S` is
    /// smaller than [`num_points`](Self::num_points).
    ///
    /// # Example
    ///
    /// α=1, β=2, κ=1 at n=3: λ=1, γ=2, W₀ᵐ=0.25, W₀ᶜ=2.25, Wᵢ=0.125.
    ///
    /// ```
    /// use ukf_core::SigmaFamily;
    /// let w = SigmaFamily::MerweScaled { alpha: 1.0, beta: 2.0, kappa: 1.0 }
    ///     .weights::<7>(3)
    ///     .unwrap();
    /// assert_eq!((w.gamma, w.mean[0], w.cov[0], w.mean[1]), (2.0, 0.25, 2.25, 0.125));
    /// assert!(SigmaFamily::Julier { kappa: -3.0 }.weights::<7>(3).is_err());
    /// ```
    pub fn weights<const S: usize>(&self, n: usize) -> Result<SigmaWeights<S>, UkfError> {
        if n == 0 {
            return Err(UkfError::InvalidSigmaParameters {
                reason: "state dimension n must be at least 1",
            });
        }
        let count = self.num_points(n);
        if count > S {
            return Err(UkfError::SigmaCapacity {
                needed: count,
                capacity: S,
            });
        }
        let mut mean = SVector::<f64, S>::zeros();
        let mut cov = SVector::<f64, S>::zeros();
        let gamma = self.fill_weights(
            n,
            &mut mean.as_mut_slice()[..count],
            &mut cov.as_mut_slice()[..count],
        )?;
        Ok(SigmaWeights {
            mean,
            cov,
            count,
            gamma,
            family: *self,
            dim: n,
        })
    }

    /// Validate the parameters at dimension `n ≥ 1` and write the mean and
    /// covariance weights into `mean` and `cov` (length
    /// [`num_points`](Self::num_points)); returns `γ`. Shared by the static
    /// and the dynamic filters.
    pub(crate) fn fill_weights(
        &self,
        n: usize,
        mean: &mut [f64],
        cov: &mut [f64],
    ) -> Result<f64, UkfError> {
        let nf = n as f64;
        let (gamma, w0m, w0c, wi) = match *self {
            SigmaFamily::MerweScaled { alpha, beta, kappa } => {
                if !(alpha.is_finite() && beta.is_finite() && kappa.is_finite()) {
                    return Err(UkfError::InvalidSigmaParameters {
                        reason: "alpha, beta and kappa must be finite",
                    });
                }
                if alpha <= 0.0 {
                    return Err(UkfError::InvalidSigmaParameters {
                        reason: "alpha must be > 0",
                    });
                }
                let lambda = alpha * alpha * (nf + kappa) - nf;
                let c = nf + lambda;
                if c <= 0.0 {
                    return Err(UkfError::InvalidSigmaParameters {
                        reason: "n + lambda must be > 0 (increase kappa or alpha)",
                    });
                }
                (
                    math::sqrt(c),
                    lambda / c,
                    lambda / c + (1.0 - alpha * alpha + beta),
                    1.0 / (2.0 * c),
                )
            }
            SigmaFamily::Julier { kappa } => {
                if !kappa.is_finite() {
                    return Err(UkfError::InvalidSigmaParameters {
                        reason: "kappa must be finite",
                    });
                }
                let c = nf + kappa;
                if c <= 0.0 {
                    return Err(UkfError::InvalidSigmaParameters {
                        reason: "n + kappa must be > 0",
                    });
                }
                (math::sqrt(c), kappa / c, kappa / c, 1.0 / (2.0 * c))
            }
            SigmaFamily::Simplex => {
                let w = 1.0 / (nf + 1.0);
                (math::sqrt(nf), w, w, w)
            }
            SigmaFamily::SphericalCubature => {
                let w = 1.0 / (2.0 * nf);
                (math::sqrt(nf), w, w, w)
            }
        };
        mean.fill(wi);
        cov.fill(wi);
        if let (Some(m0), Some(c0)) = (mean.first_mut(), cov.first_mut()) {
            *m0 = w0m;
            *c0 = w0c;
        }
        Ok(gamma)
    }
}

/// Entry `(d, c)` (row `d` 1-based, column `c` 0-based) of the unit simplex
/// matrix `I*` of [`SigmaFamily::Simplex`]: `1/√(λ d(d+1))` for `c < d`,
/// `−d/√(λ d(d+1))` for `c = d`, 0 after, with `λ = n/(n+1)`.
pub(crate) fn simplex_entry(n: usize, d: usize, c: usize) -> f64 {
    let (nf, df) = (n as f64, d as f64);
    let a = 1.0 / math::sqrt(nf / (nf + 1.0) * df * (df + 1.0));
    match c.cmp(&d) {
        core::cmp::Ordering::Less => a,
        core::cmp::Ordering::Equal => -df * a,
        core::cmp::Ordering::Greater => 0.0,
    }
}

impl<const S: usize> SigmaWeights<S> {
    /// Write the sigma points of `N(x, L Lᵀ)` into the first `count` columns
    /// of `out`, using the manifold's `add` hook: `𝒳ᵢ = x ⊕ γ Lᵢ` (eq 14).
    ///
    /// `sqrt_cov` is any square root `L` with `P = L Lᵀ` (the filters pass the
    /// lower Cholesky factor). Slots past `count` are left untouched.
    ///
    /// # Example
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{Manifold, SigmaFamily};
    /// struct E;
    /// impl Manifold<2> for E {}
    /// let w = SigmaFamily::SphericalCubature.weights::<4>(2).unwrap();
    /// let mut pts = SMatrix::<f64, 2, 4>::zeros();
    /// w.points(&SVector::<f64, 2>::new(1.0, 0.0), &SMatrix::<f64, 2, 2>::identity(), &E, &mut pts);
    /// assert!((pts[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-15);
    /// ```
    pub fn points<const D: usize, Sp: Manifold<D> + ?Sized>(
        &self,
        x: &SVector<f64, D>,
        sqrt_cov: &SMatrix<f64, D, D>,
        space: &Sp,
        out: &mut SMatrix<f64, D, S>,
    ) {
        self.place(sqrt_cov, |i, dx| match dx {
            None => put_column(out, i, x),
            Some(dx) => put_column(out, i, &space.add(x, dx)),
        });
    }

    /// The offsets `γ Lₖ`, `−γ Lₖ` (or `γ L I*_c`) of [`points`](Self::points)
    /// themselves, zero at the centre: on a [`Manifold::LINEAR`] space they
    /// are the exact deviations `𝒳ᵢ − x` of the drawn points, so the
    /// redraw update needs no subtraction (and no rounding of one).
    pub(crate) fn offsets<const D: usize>(
        &self,
        sqrt_cov: &SMatrix<f64, D, D>,
        out: &mut SMatrix<f64, D, S>,
    ) {
        self.place(sqrt_cov, |i, dx| match dx {
            None => put_column(out, i, &SVector::zeros()),
            Some(dx) => put_column(out, i, dx),
        });
    }

    /// Hand `put` every slot below `count` with its offset from the mean
    /// (`None` at the centre), in the order of `SigmaFamily::offset` (the dynamic filter's rule):
    /// the symmetric families' centre (if any) at `first − 1`, `+γ Lₖ` at
    /// `first + k`, `−γ Lₖ` at `first + n + k`. One column of `γ L` is
    /// scaled per `k` (`−(γ Lₖ)` is exactly `Lₖ · (−γ)`), with no per-point
    /// dispatch on the family.
    #[inline]
    fn place<const D: usize>(
        &self,
        sqrt_cov: &SMatrix<f64, D, D>,
        mut put: impl FnMut(usize, Option<&SVector<f64, D>>),
    ) {
        let n = self.dim.min(D);
        let count = self.count.min(S);
        let first = match self.family {
            SigmaFamily::MerweScaled { .. } | SigmaFamily::Julier { .. } => 1,
            SigmaFamily::SphericalCubature => 0,
            SigmaFamily::Simplex => {
                for c in 0..count {
                    let unit = SVector::<f64, D>::from_fn(|d, _| {
                        if d < n {
                            simplex_entry(n, d + 1, c)
                        } else {
                            0.0
                        }
                    });
                    put(c, Some(&(sqrt_cov * unit * self.gamma)));
                }
                return;
            }
        };
        if first == 1 && count > 0 {
            put(0, None);
        }
        // The full set (every slot, every state) with its sizes as
        // constants, so the slot tests fold and the loop unrolls.
        if n == D && count == S {
            self.place_pairs(D, S, first, sqrt_cov, &mut put);
        } else {
            self.place_pairs(n, count, first, sqrt_cov, &mut put);
        }
    }

    /// The `±γ Lₖ` pairs of [`place`](Self::place) for the first `n`
    /// columns, into the slots below `count`.
    #[inline(always)]
    fn place_pairs<const D: usize>(
        &self,
        n: usize,
        count: usize,
        first: usize,
        sqrt_cov: &SMatrix<f64, D, D>,
        put: &mut impl FnMut(usize, Option<&SVector<f64, D>>),
    ) {
        for k in 0..n {
            let c: SVector<f64, D> = sqrt_cov.column(k) * self.gamma;
            if first + k < count {
                put(first + k, Some(&c));
            }
            if first + n + k < count {
                put(first + n + k, Some(&(-c)));
            }
        }
    }
}

/// Where sigma point `i` sits relative to the mean, in units of `γ` and the
/// columns of `√P`: the one placement rule the static and the dynamic filters
/// share.
#[cfg(any(feature = "dynamic", test))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Offset {
    /// The mean itself.
    Centre,
    /// `± γ Lₖ` (`sign` is ±1).
    Column {
        /// Column of the square root.
        k: usize,
        /// +1 or −1.
        sign: f64,
    },
    /// `γ L I*_c`, column `c` of the unit simplex ([`simplex_entry`]).
    Simplex {
        /// Simplex column.
        c: usize,
    },
}

#[cfg(any(feature = "dynamic", test))]
impl SigmaFamily {
    /// The placement of point `i` (`< num_points(n)`) at dimension `n`.
    pub(crate) fn offset(&self, n: usize, i: usize) -> Offset {
        match self {
            SigmaFamily::MerweScaled { .. } | SigmaFamily::Julier { .. } => match i {
                0 => Offset::Centre,
                i if i <= n => Offset::Column {
                    k: i - 1,
                    sign: 1.0,
                },
                i => Offset::Column {
                    k: i - 1 - n,
                    sign: -1.0,
                },
            },
            SigmaFamily::SphericalCubature => {
                if i < n {
                    Offset::Column { k: i, sign: 1.0 }
                } else {
                    Offset::Column {
                        k: i - n,
                        sign: -1.0,
                    }
                }
            }
            SigmaFamily::Simplex => Offset::Simplex { c: i },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn golden_weights_merwe_n3() {
        let w = SigmaFamily::MerweScaled {
            alpha: 1.0,
            beta: 2.0,
            kappa: 1.0,
        }
        .weights::<7>(3)
        .unwrap();
        assert_eq!(
            SigmaFamily::MerweScaled {
                alpha: 1.0,
                beta: 2.0,
                kappa: 1.0
            }
            .lambda(3),
            Some(1.0)
        );
        assert_relative_eq!(w.gamma, 2.0, epsilon = 1e-15);
        assert_relative_eq!(w.mean[0], 0.25, epsilon = 1e-15);
        assert_relative_eq!(w.cov[0], 2.25, epsilon = 1e-15);
        for i in 1..7 {
            assert_relative_eq!(w.mean[i], 0.125, epsilon = 1e-15);
            assert_relative_eq!(w.cov[i], 0.125, epsilon = 1e-15);
        }
        assert_relative_eq!(w.mean.sum(), 1.0, epsilon = 1e-15);
    }

    #[test]
    fn golden_weights_paper_n6() {
        let w = SigmaFamily::PAPER.weights::<13>(6).unwrap();
        assert_eq!(w.count, 13);
        assert_relative_eq!(w.mean[0], 0.0, epsilon = 1e-15);
        assert_relative_eq!(w.cov[0], 2.0, epsilon = 1e-15);
        assert_relative_eq!(w.gamma, 6f64.sqrt(), epsilon = 1e-15);
        for i in 1..13 {
            assert_relative_eq!(w.mean[i], 1.0 / 12.0, epsilon = 1e-15);
        }
        assert_relative_eq!(w.mean.sum(), 1.0, epsilon = 1e-14);
    }

    #[test]
    fn golden_weights_other_families() {
        let j = SigmaFamily::Julier { kappa: 0.0 }.weights::<7>(3).unwrap();
        assert_relative_eq!(j.mean[0], 0.0);
        assert_relative_eq!(j.mean[1], 1.0 / 6.0, epsilon = 1e-15);
        assert_relative_eq!(j.gamma, 3f64.sqrt(), epsilon = 1e-15);
        let j = SigmaFamily::Julier { kappa: 2.0 }.weights::<7>(1).unwrap();
        assert_eq!(j.count, 3);
        assert_relative_eq!(j.mean[0], 2.0 / 3.0, epsilon = 1e-15);
        let s = SigmaFamily::Simplex.weights::<7>(3).unwrap();
        assert_eq!(s.count, 4);
        assert_relative_eq!(s.mean[3], 0.25);
        assert_eq!(s.mean[4], 0.0);
        let c = SigmaFamily::SphericalCubature.weights::<7>(3).unwrap();
        assert_eq!(c.count, 6);
        assert_relative_eq!(c.mean[5], 1.0 / 6.0, epsilon = 1e-15);
        assert_relative_eq!(c.gamma, 3f64.sqrt(), epsilon = 1e-15);
        for w in [j.mean.sum(), s.mean.sum(), c.mean.sum()] {
            assert_relative_eq!(w, 1.0, epsilon = 1e-14);
        }
    }

    #[test]
    fn rejects_nonpositive_n_plus_lambda() {
        let bad = [
            SigmaFamily::MerweScaled {
                alpha: 1.0,
                beta: 2.0,
                kappa: -3.0,
            },
            SigmaFamily::MerweScaled {
                alpha: 0.0,
                beta: 2.0,
                kappa: 0.0,
            },
            SigmaFamily::MerweScaled {
                alpha: f64::NAN,
                beta: 2.0,
                kappa: 0.0,
            },
            SigmaFamily::Julier { kappa: -3.5 },
        ];
        for f in bad {
            assert!(matches!(
                f.weights::<7>(3),
                Err(UkfError::InvalidSigmaParameters { .. })
            ));
        }
        assert!(matches!(
            SigmaFamily::PAPER.weights::<5>(3),
            Err(UkfError::SigmaCapacity {
                needed: 7,
                capacity: 5
            })
        ));
        assert!(SigmaFamily::Simplex.weights::<5>(0).is_err());
    }

    struct E;
    impl Manifold<4> for E {}

    #[test]
    fn every_family_matches_two_moments() {
        let x = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 3.0);
        let a = SMatrix::<f64, 4, 4>::new(
            2.0, 0.1, 0.0, 0.3, 0.1, 1.5, 0.2, 0.0, 0.0, 0.2, 1.0, 0.1, 0.3, 0.0, 0.1, 0.8,
        );
        let p = a * a.transpose();
        let l = p.cholesky().unwrap().l();
        for fam in [
            SigmaFamily::PAPER,
            SigmaFamily::MerweScaled {
                alpha: 1e-3,
                beta: 2.0,
                kappa: 0.0,
            },
            SigmaFamily::Julier { kappa: -1.0 },
            SigmaFamily::Simplex,
            SigmaFamily::SphericalCubature,
        ] {
            let w = fam.weights::<9>(4).unwrap();
            let mut pts = SMatrix::<f64, 4, 9>::zeros();
            w.points(&x, &l, &E, &mut pts);
            let m = crate::model::linear_mean(&pts, &w.mean, w.count);
            assert_relative_eq!(m, x, epsilon = 1e-9);
            let mut c = SMatrix::<f64, 4, 4>::zeros();
            for i in 0..w.count {
                let d = pts.column(i) - x;
                c += d * d.transpose() * w.cov[i];
            }
            // Covariance weights add (1 - α² + β) to W0c, which multiplies a zero deviation.
            assert_relative_eq!(c, p, epsilon = 1e-9, max_relative = 1e-9);
        }
    }

    #[test]
    fn points_follow_the_offset_rule_bit_for_bit() {
        // `points` places each family's points without `offset`; the dynamic
        // filter uses `offset`. Both must put the same bits in every slot.
        let x = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 3.0);
        let l = SMatrix::<f64, 4, 4>::new(
            1.3, 0.0, 0.0, 0.0, 0.1, 0.7, 0.0, 0.0, -0.2, 0.3, 0.9, 0.0, 0.05, 0.0, 0.1, 0.4,
        );
        for fam in [
            SigmaFamily::PAPER,
            SigmaFamily::Julier { kappa: 1.0 },
            SigmaFamily::Simplex,
            SigmaFamily::SphericalCubature,
        ] {
            let w = fam.weights::<9>(4).unwrap();
            let mut pts = SMatrix::<f64, 4, 9>::repeat(7.0);
            w.points(&x, &l, &E, &mut pts);
            for i in 0..9 {
                let want: SVector<f64, 4> = if i >= w.count {
                    SVector::repeat(7.0)
                } else {
                    match fam.offset(4, i) {
                        Offset::Centre => x,
                        Offset::Column { k, sign } => x + l.column(k) * (sign * w.gamma),
                        Offset::Simplex { c } => {
                            let unit =
                                SVector::<f64, 4>::from_fn(|d, _| simplex_entry(4, d + 1, c));
                            x + l * unit * w.gamma
                        }
                    }
                };
                assert_eq!(pts.column(i), want, "{fam:?} point {i}");
            }
        }
    }
}
