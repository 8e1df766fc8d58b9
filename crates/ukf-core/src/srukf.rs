//! The square-root UKF (van der Merwe & Wan 2001), additive noise.

use nalgebra::{SMatrix, SVector};

use crate::chol::{
    back_substitute_transposed, check_psd, check_spd, chol_downdate, chol_update, cholesky,
    forward_substitute, psd_sqrt, Repair,
};
use crate::error::{Quantity, UkfError};
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::record::{check_dt, check_finite, nees, FilterOptions, SigmaRedraw, StepRecord};
use crate::sigma::SigmaWeights;
use crate::transform::{cross_covariance, deviations, map_points, Euclidean};
use crate::math;

/// The square-root UKF: it propagates a lower-triangular `S` with
/// `P = S Sᵀ` instead of `P`, so `P` stays symmetric positive semi-definite
/// by construction and the per-step Cholesky of `P` disappears.
///
/// Prediction: `S⁻ = qr([√W₁ᶜ(𝒳*₁:₂ₙ − x⁻), √Q])` followed by
/// `cholupdate(S⁻, 𝒳*₀ − x⁻, W₀ᶜ)` (a downdate when `W₀ᶜ < 0`). The QR is
/// computed row by row with Givens rotations ([`chol_update`]), which is
/// exactly the triangularisation of the compound matrix without a buffer of
/// dynamic width. Update: `S_y` likewise from `√R`,
/// `K = (P_xy / S_yᵀ) / S_y`, and `S⁺ = cholupdate(S⁻, K S_y, −1)` (one
/// downdate per column of `K S_y`).
///
/// A downdate that would lose definiteness is handled by the
/// [`CholeskyPolicy`](crate::CholeskyPolicy): `Fail` returns
/// [`UkfError::NotPositiveDefinite`]; the repair policies rebuild `S` from
/// the full covariance with that repair and report it in the record.
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SquareRootUkf};
/// struct Walk;
/// impl Manifold<1> for Walk {}
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// impl MeasurementModel<1, 1, 1> for Walk {
///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
/// }
/// let mut f = SquareRootUkf::<1, 1, 1, 3>::new(
///     SVector::zeros(), SMatrix::identity(), SMatrix::identity() * 0.01,
///     SMatrix::identity() * 0.1, FilterOptions::default(),
/// ).unwrap();
/// let u = SVector::<f64, 1>::zeros();
/// f.predict(&Walk, &u, 0.1).unwrap();
/// let rec = f.update(&Walk, &SVector::<f64, 1>::new(1.0), &u).unwrap();
/// assert!((rec.posterior_mean[0] - 1.01 / 1.11).abs() < 1e-12);
/// ```
///
/// # References
///
/// R. van der Merwe, E. A. Wan, "The square-root unscented Kalman filter for
/// state and parameter-estimation", ICASSP 2001.
#[derive(Clone, Debug)]
pub struct SquareRootUkf<const N: usize, const M: usize, const U: usize, const S: usize, X = Euclidean>
{
    space: X,
    x: SVector<f64, N>,
    s: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    q_sqrt: SMatrix<f64, N, N>,
    r: SMatrix<f64, M, M>,
    r_sqrt: SMatrix<f64, M, M>,
    options: FilterOptions,
    weights: SigmaWeights<S>,
    propagated: SMatrix<f64, N, S>,
    fresh: bool,
    record: StepRecord<N, M>,
}

impl<const N: usize, const M: usize, const U: usize, const S: usize>
    SquareRootUkf<N, M, U, S, Euclidean>
{
    /// Create a filter on a Euclidean state.
    ///
    /// # Errors
    ///
    /// As [`with_space`](Self::with_space).
    pub fn new(
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        Self::with_space(Euclidean, x0, p0, q, r, options)
    }
}

/// Build a lower-triangular `T` with `T Tᵀ = B Bᵀ + Σ wᵢ dᵢ dᵢᵀ` from any
/// square root `B` and weighted deviations (QR by Givens rows; negative
/// weights are applied last, as downdates).
fn triangular_sqrt<const D: usize, const S: usize>(
    base: &SMatrix<f64, D, D>,
    dev: &SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    what: Quantity,
) -> Result<SMatrix<f64, D, D>, UkfError> {
    let mut t = SMatrix::<f64, D, D>::zeros();
    for j in 0..D {
        chol_update(&mut t, &base.column(j).into_owned());
    }
    for i in 0..w.count {
        if w.cov[i] > 0.0 {
            chol_update(&mut t, &(dev.column(i) * math::sqrt(w.cov[i])));
        }
    }
    for i in 0..w.count {
        if w.cov[i] < 0.0 && !chol_downdate(&mut t, &(dev.column(i) * math::sqrt(-w.cov[i]))) {
            return Err(UkfError::NotPositiveDefinite(what));
        }
    }
    Ok(t)
}

impl<const N: usize, const M: usize, const U: usize, const S: usize, X: Manifold<N>>
    SquareRootUkf<N, M, U, S, X>
{
    /// Create a filter with state hooks `space` at `x0 ~ N(x0, p0)`.
    ///
    /// # Errors
    ///
    /// Non-finite, non-symmetric or non-PD `p0`/`r`, non-PSD `q`, invalid
    /// sigma parameters, capacity or Cholesky policy.
    pub fn with_space(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        check_finite(&x0, Quantity::State)?;
        let s = check_spd(&p0, Quantity::StateCovariance)?;
        check_psd(&q, Quantity::ProcessNoise)?;
        let q_sqrt = psd_sqrt(&q, Quantity::ProcessNoise)?;
        let r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        options.cholesky.validate()?;
        let weights = options.family.weights::<S>(N)?;
        Ok(Self {
            space,
            x: x0,
            s,
            q,
            q_sqrt,
            r,
            r_sqrt,
            options,
            weights,
            propagated: SMatrix::zeros(),
            fresh: false,
            record: StepRecord::new(x0, p0),
        })
    }

    /// Current state mean.
    pub fn state(&self) -> &SVector<f64, N> {
        &self.x
    }
    /// Lower-triangular square root `S` of the covariance.
    pub fn sqrt_covariance(&self) -> &SMatrix<f64, N, N> {
        &self.s
    }
    /// The covariance `P = S Sᵀ`.
    pub fn covariance(&self) -> SMatrix<f64, N, N> {
        self.s * self.s.transpose()
    }
    /// Process noise `Q`.
    pub fn process_noise(&self) -> &SMatrix<f64, N, N> {
        &self.q
    }
    /// Measurement noise `R`.
    pub fn measurement_noise(&self) -> &SMatrix<f64, M, M> {
        &self.r
    }
    /// The record of the most recent predict/update.
    pub fn last_step(&self) -> &StepRecord<N, M> {
        &self.record
    }

    /// Replace `Q`.
    ///
    /// # Errors
    ///
    /// Unless `q` is finite, symmetric and PSD.
    pub fn set_process_noise(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        check_psd(&q, Quantity::ProcessNoise)?;
        let s = psd_sqrt(&q, Quantity::ProcessNoise)?;
        self.q = q;
        self.q_sqrt = s;
        Ok(())
    }

    /// Replace `R`.
    ///
    /// # Errors
    ///
    /// Unless `r` is finite, symmetric and positive definite.
    pub fn set_measurement_noise(&mut self, r: SMatrix<f64, M, M>) -> Result<(), UkfError> {
        let s = check_spd(&r, Quantity::MeasurementNoise)?;
        self.r = r;
        self.r_sqrt = s;
        Ok(())
    }

    /// Rebuild a lower factor from a full covariance under the filter's
    /// policy (used only when a downdate loses definiteness).
    fn refactor(&self, p: &SMatrix<f64, N, N>) -> Result<(SMatrix<f64, N, N>, Repair), UkfError> {
        let f = cholesky(p, self.options.cholesky, Quantity::SqrtCovariance)?;
        Ok((f.l, f.repair))
    }

    /// Prediction: sigma points straight from `S` (no Cholesky), propagated
    /// through `f`, `S⁻` by QR + rank-1 update.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `u`/`dt`, `dt ≤ 0`, non-finite `f`, or a failed downdate
    /// (negative `W₀ᶜ`) that the policy does not repair.
    pub fn predict<F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_dt(dt)?;
        check_finite(u, Quantity::Input)?;
        let w = &self.weights;
        let mut pts = SMatrix::<f64, N, S>::zeros();
        w.points(&self.x, &self.s, &self.space, &mut pts);
        let prop = map_points(&pts, w.count, |x| f.transition(x, u, dt), Quantity::ProcessModelOutput)?;
        let xm = self.space.mean(&prop, &w.mean, w.count);
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        let dev = deviations(&prop, &xm, w.count, &self.space);
        let (sm, repair) = match triangular_sqrt(&self.q_sqrt, &dev, w, Quantity::SqrtCovariance) {
            Ok(t) => (t, Repair::None),
            Err(e) => {
                if self.options.cholesky == crate::CholeskyPolicy::Fail {
                    return Err(e);
                }
                self.refactor(&(cross_covariance(&dev, &dev, w) + self.q))?
            }
        };
        if sm.iter().any(|v| !v.is_finite()) {
            return Err(UkfError::NonFinite(Quantity::SqrtCovariance));
        }
        self.x = xm;
        self.s = sm;
        self.propagated = prop;
        self.fresh = true;
        let pm = sm * sm.transpose();
        let rec = &mut self.record;
        rec.prior_mean = xm;
        rec.prior_cov = pm;
        rec.posterior_mean = xm;
        rec.posterior_cov = pm;
        rec.process_noise = self.q;
        rec.predict_repair = repair;
        rec.measured = false;
        Ok(&self.record)
    }

    /// Measurement update with the filter's `R`.
    ///
    /// # Errors
    ///
    /// See [`update_with`](Self::update_with).
    pub fn update<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: &SVector<f64, M>,
        u: &SVector<f64, U>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.update_with(h, Some(z), u, None)
    }

    /// Measurement update in square-root form; `z = None` skips it, `r`
    /// overrides `R` for this call.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `z`, `u`, `r`; non-SPD `r`; non-finite `h`; a failed
    /// downdate the policy does not repair. The filter is unchanged on error.
    pub fn update_with<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, M, M>>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_finite(u, Quantity::Input)?;
        let Some(z) = z else {
            let p = self.covariance();
            self.record.set_skipped(self.x, p);
            self.fresh = false;
            return Ok(&self.record);
        };
        check_finite(z, Quantity::Measurement)?;
        let (r, r_sqrt) = match r {
            Some(r) => (*r, check_spd(r, Quantity::MeasurementNoise)?),
            None => (self.r, self.r_sqrt),
        };
        let w = &self.weights;
        let pts = if self.fresh && self.options.redraw == SigmaRedraw::Reuse {
            self.propagated
        } else {
            let mut pts = SMatrix::<f64, N, S>::zeros();
            w.points(&self.x, &self.s, &self.space, &mut pts);
            pts
        };
        let ys = map_points(&pts, w.count, |x| h.measure(x, u), Quantity::MeasurementModelOutput)?;
        let ym = h.mean(&ys, &w.mean, w.count);
        let dy = deviations(&ys, &ym, w.count, h);
        let dx = deviations(&pts, &self.x, w.count, &self.space);
        let pxy = cross_covariance(&dx, &dy, w);
        let mut repair = Repair::None;
        let sy = match triangular_sqrt(&r_sqrt, &dy, w, Quantity::InnovationCovariance) {
            Ok(t) => t,
            Err(e) => {
                if self.options.cholesky == crate::CholeskyPolicy::Fail {
                    return Err(e);
                }
                let f = cholesky(
                    &(cross_covariance(&dy, &dy, w) + r),
                    self.options.cholesky,
                    Quantity::InnovationCovariance,
                )?;
                repair = f.repair;
                f.l
            }
        };
        // K = (P_xy / S_yᵀ) / S_y  <=>  S_y S_yᵀ Kᵀ = P_xyᵀ.
        let kt = back_substitute_transposed(&sy, &forward_substitute(&sy, &pxy.transpose()));
        let gain = kt.transpose();
        let nu = h.residual(z, &ym);
        let xp = self.space.add(&self.x, &(gain * nu));
        check_finite(&xp, Quantity::State)?;
        let uk = gain * sy;
        let mut sp = self.s;
        let mut ok = true;
        for j in 0..M {
            if !chol_downdate(&mut sp, &uk.column(j).into_owned()) {
                ok = false;
                break;
            }
        }
        if !ok {
            if self.options.cholesky == crate::CholeskyPolicy::Fail {
                return Err(UkfError::NotPositiveDefinite(Quantity::SqrtCovariance));
            }
            let p = self.s * self.s.transpose() - uk * uk.transpose();
            let (l, rep) = self.refactor(&crate::chol::symmetrize(&p))?;
            sp = l;
            repair = repair.or(rep);
        }
        if sp.iter().any(|v| !v.is_finite()) {
            return Err(UkfError::NonFinite(Quantity::SqrtCovariance));
        }
        let zp = h.measure(&xp, u);
        check_finite(&zp, Quantity::MeasurementModelOutput)?;
        let ny = forward_substitute(&sy, &nu);
        let nis = ny.norm_squared();
        let mut ln_det = 0.0;
        for i in 0..M {
            ln_det += 2.0 * math::ln(sy[(i, i)].abs());
        }
        let ll = -0.5 * (nis + (M as f64) * math::ln(2.0 * core::f64::consts::PI) + ln_det);
        let pyy = sy * sy.transpose();
        let prior_cov = self.s * self.s.transpose();
        let rec = &mut self.record;
        rec.prior_mean = self.x;
        rec.prior_cov = prior_cov;
        rec.posterior_mean = xp;
        rec.posterior_cov = sp * sp.transpose();
        rec.predicted_measurement = ym;
        rec.innovation = nu;
        rec.residual = h.residual(z, &zp);
        rec.measurement_spread = pyy - r;
        rec.innovation_cov = pyy;
        rec.cross_cov = pxy;
        rec.gain = gain;
        rec.measurement_noise = r;
        rec.nis = nis;
        rec.log_likelihood = ll;
        rec.measured = true;
        rec.update_repair = repair;
        self.x = xp;
        self.s = sp;
        self.fresh = false;
        Ok(&self.record)
    }

    /// NEES of the current estimate against `truth`.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `truth`, or a singular `S`.
    pub fn nees(&self, truth: &SVector<f64, N>) -> Result<f64, UkfError> {
        check_finite(truth, Quantity::State)?;
        nees(&self.space.residual(&self.x, truth), &self.covariance())
    }
}
