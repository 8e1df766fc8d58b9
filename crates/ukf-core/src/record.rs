//! The per-step record every filter exposes, and the consistency measures.

use nalgebra::{SMatrix, SVector};

use crate::chol::{CholeskyPolicy, Repair, cholesky, factor_repairing, llt_solve, symmetrize};
use crate::error::{Quantity, UkfError};
use crate::model::Manifold;
use crate::sigma::SigmaWeights;
use crate::transform::{cross_covariance, deviations, moments};

/// Options shared by all filters.
///
/// # Example
///
/// ```
/// use ukf_core::{CholeskyPolicy, FilterOptions, SigmaFamily, SigmaRedraw};
/// let o = FilterOptions { cholesky: CholeskyPolicy::JITTER, ..FilterOptions::default() };
/// assert_eq!(o.family, SigmaFamily::PAPER);
/// assert_eq!(o.redraw, SigmaRedraw::Redraw);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FilterOptions {
    /// Sigma-point family (default: the paper's α=1, β=2, κ=0).
    pub family: crate::SigmaFamily,
    /// Whether the update redraws sigma points from the prior (default).
    pub redraw: SigmaRedraw,
    /// What to do when a Cholesky factorisation fails (default: error).
    pub cholesky: CholeskyPolicy,
}

/// Whether the measurement update draws fresh sigma points from the predicted
/// `N(x⁻, P⁻)` or reuses the propagated points `f(𝒳ᵢ)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum SigmaRedraw {
    /// Redraw `𝒳_{k+1,k}` from `(x⁻, P⁻)` as eq 15 does. With additive noise
    /// this makes the update see `Q`; on a linear model the filter then
    /// equals the Kalman filter exactly. The default. Costs one Cholesky.
    #[default]
    Redraw,
    /// Reuse the propagated points. Saves a Cholesky and keeps odd moments
    /// of the propagated cloud, but with additive noise the points do not
    /// carry `Q`, so `P_xy` misses it (not equal to the KF on linear models).
    /// In the augmented form the points do carry `Q` and the KF is matched.
    Reuse,
}

/// Everything one predict+update produced: what adaptive schemes and
/// diagnostics need. A plain `Copy` struct of fixed-size matrices; filling it
/// allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord<const N: usize, const M: usize> {
    /// Prior mean `x⁻` (eq 15).
    pub prior_mean: SVector<f64, N>,
    /// Prior covariance `P⁻` (eq 15, including `Q`).
    pub prior_cov: SMatrix<f64, N, N>,
    /// Posterior mean `x⁺` (eq 18).
    pub posterior_mean: SVector<f64, N>,
    /// Posterior covariance `P⁺ = P⁻ − K P_yy Kᵀ` (eq 18), computed as
    /// `P⁻ − P_xy Kᵀ` on the lower triangle and mirrored: exactly symmetric.
    pub posterior_cov: SMatrix<f64, N, N>,
    /// Predicted measurement `ŷ⁻ = Σ Wᵐ 𝒴ᵢ`.
    pub predicted_measurement: SVector<f64, M>,
    /// Innovation `ν = z ⊖ ŷ⁻` (prior).
    pub innovation: SVector<f64, M>,
    /// Residual `ε = z ⊖ h(x⁺, u)` (posterior).
    pub residual: SVector<f64, M>,
    /// The sigma-point spread of the predicted measurement,
    /// `Σ Wᶜ (𝒴ᵢ − ŷ⁻)(𝒴ᵢ − ŷ⁻)ᵀ`, i.e. `P_yy − R` in the additive form
    /// (the sum in eq 19).
    pub measurement_spread: SMatrix<f64, M, M>,
    /// Innovation covariance `P_yy` (eq 18, including `R`).
    pub innovation_cov: SMatrix<f64, M, M>,
    /// Cross covariance `P_xy` (eq 18).
    pub cross_cov: SMatrix<f64, N, M>,
    /// Gain `K = P_xy P_yy⁻¹` (eq 18).
    pub gain: SMatrix<f64, N, M>,
    /// The `Q` used in this step's prediction.
    pub process_noise: SMatrix<f64, N, N>,
    /// The `R` used in this step's update.
    pub measurement_noise: SMatrix<f64, M, M>,
    /// Normalised innovation squared `νᵀ P_yy⁻¹ ν` (χ²_M under consistency).
    pub nis: f64,
    /// Gaussian log-likelihood `−½(NIS + ln det(2π P_yy))` of the measurement.
    pub log_likelihood: f64,
    /// `false` if the update was skipped (missing measurement).
    pub measured: bool,
    /// Repair applied to `P` when drawing the prediction's sigma points.
    pub predict_repair: Repair,
    /// Repair applied to `P⁻` (redraw) or `P_yy` in the update.
    pub update_repair: Repair,
}

impl<const N: usize, const M: usize> StepRecord<N, M> {
    pub(crate) fn new(x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Self {
        Self {
            prior_mean: x,
            prior_cov: p,
            posterior_mean: x,
            posterior_cov: p,
            predicted_measurement: SVector::zeros(),
            innovation: SVector::zeros(),
            residual: SVector::zeros(),
            measurement_spread: SMatrix::zeros(),
            innovation_cov: SMatrix::zeros(),
            cross_cov: SMatrix::zeros(),
            gain: SMatrix::zeros(),
            process_noise: SMatrix::zeros(),
            measurement_noise: SMatrix::zeros(),
            nis: 0.0,
            log_likelihood: 0.0,
            measured: false,
            predict_repair: Repair::None,
            update_repair: Repair::None,
        }
    }

    /// The state correction `K ν` applied in the update.
    pub fn correction(&self) -> SVector<f64, N> {
        self.gain * self.innovation
    }

    /// A skipped update of another sensor: prior and posterior are the
    /// current estimate, the prediction's `Q` and repair come from `prior`.
    pub(crate) fn set_skipped_after<const M2: usize>(
        &mut self,
        x: SVector<f64, N>,
        p: SMatrix<f64, N, N>,
        prior: &StepRecord<N, M2>,
    ) {
        self.prior_mean = x;
        self.prior_cov = p;
        self.process_noise = prior.process_noise;
        self.predict_repair = prior.predict_repair;
        self.set_skipped(x, p);
    }

    pub(crate) fn set_skipped(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) {
        self.posterior_mean = x;
        self.posterior_cov = p;
        self.innovation = SVector::zeros();
        self.residual = SVector::zeros();
        self.gain = SMatrix::zeros();
        self.nis = 0.0;
        self.log_likelihood = 0.0;
        self.measured = false;
        self.update_repair = Repair::None;
    }
}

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
        y[i] = s / l[(i, i)];
        nis += y[i] * y[i];
    }
    (nis, log_likelihood(nis, m, ln_det_of(l, m)))
}

/// `ln det(L Lᵀ) = 2 ln Π Lᵢᵢ` for a lower factor with a positive diagonal:
/// one logarithm of the product when it is a normal number, the sum of
/// logarithms only when the product under- or overflows.
pub(crate) fn ln_det_of<L>(l: &L, m: usize) -> f64
where
    L: core::ops::Index<(usize, usize), Output = f64> + ?Sized,
{
    let mut prod = 1.0;
    for i in 0..m {
        prod *= l[(i, i)];
    }
    if prod.is_normal() {
        return 2.0 * crate::math::ln(prod);
    }
    let mut s = 0.0;
    for i in 0..m {
        s += crate::math::ln(l[(i, i)]);
    }
    2.0 * s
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
    Ok(crate::chol::forward_substitute(&f.l, error).norm_squared())
}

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

/// Two step records, one current and one being written: a step fills the
/// pending one and flips only on success, so a failed step leaves the
/// current record (and the filter) untouched without copying records.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Records<const N: usize, const M: usize> {
    slots: [StepRecord<N, M>; 2],
    cur: usize,
}

impl<const N: usize, const M: usize> Records<N, M> {
    pub(crate) fn new(x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Self {
        let r = StepRecord::new(x, p);
        Self {
            slots: [r, r],
            cur: 0,
        }
    }
    pub(crate) fn current(&self) -> &StepRecord<N, M> {
        &self.slots[self.cur]
    }
    pub(crate) fn pending(&mut self) -> &mut StepRecord<N, M> {
        &mut self.slots[1 - self.cur]
    }
    /// The current record and the pending one, for an update that reads the
    /// prediction's record while writing the next.
    pub(crate) fn split(&mut self) -> (&StepRecord<N, M>, &mut StepRecord<N, M>) {
        let [a, b] = &mut self.slots;
        if self.cur == 0 { (a, b) } else { (b, a) }
    }
    /// Make the pending record current.
    pub(crate) fn commit(&mut self) -> &StepRecord<N, M> {
        self.cur = 1 - self.cur;
        &self.slots[self.cur]
    }
    /// A skipped update: the pending record is the current one, marked unmeasured.
    pub(crate) fn skip(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> &StepRecord<N, M> {
        let cur = self.slots[self.cur];
        let pend = self.pending();
        *pend = cur;
        pend.set_skipped(x, p);
        self.commit()
    }
}

/// Sigma-point correction shared by the additive and augmented filters,
/// written into `rec` (the pending record):
/// `P_yy = Σ Wᶜ dz dzᵀ + add_noise`, `P_xy = Σ Wᶜ dx dzᵀ`, `K = P_xy P_yy⁻¹`,
/// `x⁺ = x⁻ ⊕ K (z ⊖ ŷ)`, `P⁺ = P⁻ − K P_yy Kᵀ`; `h_at` evaluates `h` at the
/// posterior mean for the residual. Prior fields and the noise fields are
/// the caller's.
#[allow(clippy::too_many_arguments)]
pub(crate) fn correct<const N: usize, const M: usize, const S: usize, X, Z>(
    space: &X,
    zspace: &Z,
    x: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
    pts: &SMatrix<f64, N, S>,
    ys: &SMatrix<f64, M, S>,
    w: &SigmaWeights<S>,
    z: &SVector<f64, M>,
    add_noise: &SMatrix<f64, M, M>,
    policy: CholeskyPolicy,
    h_at: impl FnOnce(&SVector<f64, N>) -> SVector<f64, M>,
    rec: &mut StepRecord<N, M>,
) -> Result<(), UkfError>
where
    X: Manifold<N> + ?Sized,
    Z: Manifold<M> + ?Sized,
{
    let mut dy = SMatrix::<f64, M, S>::zeros();
    let (ym, spread) = moments(ys, w, zspace, &mut dy);
    let mut dx = SMatrix::<f64, N, S>::zeros();
    deviations(pts, x, w.count, space, &mut dx);
    let pxy = cross_covariance(&dx, &dy, w);
    // The spread is exactly symmetric; R is symmetric to 1e-9 (validated).
    let mut pyy = symmetrize(&(spread + add_noise));
    let (ly, repair) = factor_repairing(&mut pyy, policy, Quantity::InnovationCovariance)?;
    let gain = llt_solve(&ly, &pxy.transpose()).transpose();
    let nu = zspace.residual(z, &ym);
    let xp = space.add(x, &(gain * nu));
    // P⁺ = P⁻ − K P_yy Kᵀ = P⁻ − P_xy Kᵀ, symmetric by construction.
    let pp = crate::transform::sym_update(p, &pxy, &gain);
    check_finite(&xp, Quantity::State)?;
    check_finite_mat(&pp, Quantity::StateCovariance)?;
    let zp = h_at(&xp);
    check_finite(&zp, Quantity::MeasurementModelOutput)?;
    let (nis, ll) = nis_and_loglik(&nu, &ly);
    rec.prior_mean = *x;
    rec.prior_cov = *p;
    rec.posterior_mean = xp;
    rec.posterior_cov = pp;
    rec.predicted_measurement = ym;
    rec.innovation = nu;
    rec.residual = zspace.residual(z, &zp);
    rec.measurement_spread = spread;
    rec.innovation_cov = pyy;
    rec.cross_cov = pxy;
    rec.gain = gain;
    rec.nis = nis;
    rec.log_likelihood = ll;
    rec.measured = true;
    rec.update_repair = repair;
    Ok(())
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
