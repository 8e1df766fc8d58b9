//! A guard around any scheme: the adapted noise stays within a factor of
//! the nominal noise ([`Bounded`]).

use nalgebra::SMatrix;

use crate::adapter::{Noise, NoiseAdapter, Observation};
use crate::error::AdaptError;
use crate::guard::{Bounds, clip_eigenvalues};

/// `a` with the generalized eigenvalues of `(a, nominal)` clipped into
/// `[1/ratio, ratio]`: with `nominal = L Lᵀ`, the eigenvalues of
/// `L⁻¹ a L⁻ᵀ` are clipped and the result mapped back, so that
/// `nominal / ratio ≼ result ≼ ratio · nominal` in every direction and in
/// every unit. `l` is the lower Cholesky factor of the nominal matrix.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_adaptive::clip_relative;
/// let nominal = Matrix2::new(4.0, 0.0, 0.0, 1e-4);
/// let l = nominal.cholesky().unwrap().l();
/// let inflated = Matrix2::new(400.0, 0.0, 0.0, 1e-4);
/// let c = clip_relative(&inflated, &l, 10.0);
/// assert!((c[(0, 0)] - 40.0).abs() < 1e-9 && (c[(1, 1)] - 1e-4).abs() < 1e-15);
/// ```
pub fn clip_relative<const D: usize>(
    a: &SMatrix<f64, D, D>,
    l: &SMatrix<f64, D, D>,
    ratio: f64,
) -> SMatrix<f64, D, D> {
    let Some(l_inv) = l.try_inverse() else {
        return *a;
    };
    let whitened = l_inv * a * l_inv.transpose();
    let bounds = Bounds {
        floor: 1.0 / ratio,
        ceiling: ratio,
    };
    let clipped = clip_eigenvalues(&whitened, bounds);
    ukf_core::symmetrize(&(l * clipped * l.transpose()))
}

/// Any scheme whose proposed noise is kept within a factor `ratio` of the
/// nominal noise it started from ([`clip_relative`]), so that on data the
/// model does not fit (a real robot's unmodelled errors) a residual-matched
/// `R` cannot inflate until the filter stops following its measurements,
/// nor `Q` collapse or explode. A nominal `Q` that is not positive definite
/// (a frozen state) leaves `Q` as the scheme proposes it.
///
/// The inner scheme keeps its own, unclipped estimate; the filter gets the
/// clipped one. With [`with_consistency`](Self::with_consistency) the
/// guard also falls back to the nominal noise while that noise is
/// consistent with the innovations (a NIS test), so that the scheme acts
/// only where the fixed noise demonstrably fails.
///
/// # Example
///
/// ```
/// use nalgebra::{Matrix1, Matrix2, Vector1};
/// use ukf_adaptive::{AdaptOptions, Bounded, InnovationMatching, NoiseAdapter};
/// let (q, r) = (Matrix2::identity() * 1e-3, Matrix1::new(0.01));
/// let inner = InnovationMatching::<2, 1, 8>::new(4, q, r, AdaptOptions::default()).unwrap();
/// let b = Bounded::new(inner, 10.0).unwrap();
/// assert_eq!(b.noise().r, r);
/// assert!(Bounded::new(InnovationMatching::<2, 1, 8>::new(4, q, r, AdaptOptions::default()).unwrap(), 0.5).is_err());
/// ```
///
/// # References
///
/// - A. H. Mohamed, K. P. Schwarz, "Adaptive Kalman filtering for
///   INS/GPS", Journal of Geodesy 73, 1999 (bounded adaptation of the
///   matched covariances).
/// - D.-J. Jwo, T.-S. Cho, "A practical note on evaluating Kalman filter
///   performance optimality and degradation", Applied Mathematics and
///   Computation 193, 2007 (divergence of adaptive filters on mismodelled
///   data).
#[derive(Clone, Debug)]
pub struct Bounded<A, const N: usize, const M: usize> {
    inner: A,
    ratio: f64,
    q_l: Option<SMatrix<f64, N, N>>,
    r_l: SMatrix<f64, M, M>,
    nominal: Noise<N, M>,
    noise: Noise<N, M>,
    consistency: Option<Consistency>,
}

/// The NIS-consistency test of [`Bounded::with_consistency`]: an
/// exponential moving average of `NIS₀ / M` (the NIS under the nominal
/// noise, per dimension) over an effective window `W`, and its acceptance
/// band `1 ± z √(2 / (M (2W − 1)))` (the EMA of `χ²_M / M` draws has mean
/// 1 and that variance).
#[derive(Clone, Copy, Debug)]
struct Consistency {
    window: usize,
    band: f64,
    mean: f64,
    seen: usize,
}

impl Consistency {
    /// Fold in one NIS₀ and say whether the nominal noise is still
    /// consistent.
    fn consistent(&mut self, nis_per_dim: f64) -> bool {
        self.seen += 1;
        let w = self.seen.min(self.window) as f64;
        self.mean += (nis_per_dim - self.mean) / w;
        self.seen < self.window || (self.mean - 1.0).abs() <= self.band
    }
}

impl<A: NoiseAdapter<N, M>, const N: usize, const M: usize> Bounded<A, N, M> {
    /// Guard `inner` with the factor `ratio` (> 1) around its starting
    /// noise.
    ///
    /// # Errors
    ///
    /// [`AdaptError::InvalidBound`] for a ratio that is not > 1 (∞ is
    /// allowed: no bound) or a nominal `R` that is not positive definite.
    pub fn new(inner: A, ratio: f64) -> Result<Self, AdaptError> {
        let bad = |value| AdaptError::InvalidBound {
            which: "ratio",
            value,
        };
        if ratio.is_nan() || ratio <= 1.0 {
            return Err(bad(ratio));
        }
        let noise = *inner.noise();
        let r_l = noise
            .r
            .cholesky()
            .ok_or(AdaptError::InvalidBound {
                which: "R",
                value: noise.r[(0, 0)],
            })?
            .l();
        let q_l = noise.q.cholesky().map(|c| c.l());
        Ok(Self {
            inner,
            ratio,
            q_l,
            r_l,
            nominal: noise,
            noise,
            consistency: None,
        })
    }

    /// Fall back to the nominal noise while it is consistent with the
    /// innovations: the scheme's noise is used only when the moving average
    /// of the NIS under the nominal noise (`νᵀ (spread + R₀)⁻¹ ν / M`, an
    /// effective window of `window` updates) leaves its two-sided
    /// acceptance band at standard-normal quantile `z` (1.96: 95 %).
    ///
    /// # Errors
    ///
    /// [`AdaptError::ZeroWindow`] for a window of 0;
    /// [`AdaptError::InvalidBound`] for a `z` that is not > 0.
    pub fn with_consistency(mut self, window: usize, z: f64) -> Result<Self, AdaptError> {
        if window == 0 {
            return Err(AdaptError::ZeroWindow);
        }
        if !(z > 0.0 && z.is_finite()) {
            return Err(AdaptError::InvalidBound {
                which: "z",
                value: z,
            });
        }
        let dof = (M * (2 * window - 1)) as f64;
        self.consistency = Some(Consistency {
            window,
            band: z * libm::sqrt(2.0 / dof),
            mean: 1.0,
            seen: 0,
        });
        Ok(self)
    }

    /// The NIS of the observation's innovation under the nominal `R`.
    fn nominal_nis(&self, obs: &Observation<'_, N, M>) -> Option<f64> {
        let s0 = obs.record.measurement_spread + self.nominal.r;
        let nu = obs.record.innovation;
        s0.cholesky().map(|c| nu.dot(&c.solve(&nu)))
    }

    /// The scheme inside.
    pub fn inner(&self) -> &A {
        &self.inner
    }
}

impl<A: NoiseAdapter<N, M>, const N: usize, const M: usize> NoiseAdapter<N, M>
    for Bounded<A, N, M>
{
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError> {
        let proposed = *self.inner.observe(obs)?;
        if let Some(nis) = self.consistency.and_then(|_| self.nominal_nis(obs)) {
            let test = self.consistency.as_mut();
            if test.is_some_and(|c| c.consistent(nis / M as f64)) {
                self.noise = self.nominal;
                return Ok(&self.noise);
            }
        }
        if self.ratio.is_infinite() {
            self.noise = proposed;
            return Ok(&self.noise);
        }
        self.noise.r = clip_relative(&proposed.r, &self.r_l, self.ratio);
        self.noise.q = match &self.q_l {
            Some(l) => clip_relative(&proposed.q, l, self.ratio),
            None => proposed.q,
        };
        Ok(&self.noise)
    }

    fn noise(&self) -> &Noise<N, M> {
        &self.noise
    }

    fn steps(&self) -> usize {
        self.inner.steps()
    }

    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn needs_posterior_spread(&self) -> bool {
        self.inner.needs_posterior_spread()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn the_clip_holds_in_every_direction() {
        let nominal = Matrix3::new(2.0, 0.3, 0.0, 0.3, 1.0, 0.01, 0.0, 0.01, 1e-3);
        let l = nominal.cholesky().unwrap().l();
        let a = Matrix3::new(900.0, -4.0, 0.2, -4.0, 1e-6, 0.0, 0.2, 0.0, 5.0);
        let c = clip_relative(&a, &l, 10.0);
        // ratio·nominal − c and c − nominal/ratio are PSD.
        for m in [nominal * 10.0 - c, c - nominal / 10.0] {
            let e = m.symmetric_eigen().eigenvalues;
            assert!(e.min() > -1e-9, "{e}");
        }
        // A matrix already inside is kept.
        let inside = nominal * 3.0;
        approx::assert_relative_eq!(clip_relative(&inside, &l, 10.0), inside, epsilon = 1e-12);
    }
}
