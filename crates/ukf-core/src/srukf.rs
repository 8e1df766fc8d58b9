//! The square-root UKF (van der Merwe & Wan 2001), additive noise.

use nalgebra::{SMatrix, SVector};

use crate::chol::{
    Repair, back_substitute_transposed, check_psd, check_spd, chol_downdate, cholesky,
    forward_substitute, psd_sqrt,
};
use crate::error::{Quantity, UkfError};
use crate::math;
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::record::{
    FilterOptions, Records, SigmaRedraw, StepRecord, check_dt, check_finite, nees,
};
use crate::sigma::SigmaWeights;
use crate::transform::{Euclidean, cross_covariance, deviations, map_points};

/// The square-root UKF: it propagates a lower-triangular `S` with
/// `P = S Sᵀ` instead of `P`, so `P` stays symmetric positive semi-definite
/// by construction and the per-step Cholesky of `P` disappears.
///
/// Prediction: `S⁻ = qr([√W₁ᶜ(𝒳*₁:₂ₙ − x⁻), √Q])` followed by
/// `cholupdate(S⁻, 𝒳*₀ − x⁻, W₀ᶜ)`. The QR is a Householder QR of the
/// compound matrix held as two fixed-size blocks; when `W₀ᶜ ≥ 0` (the paper's
/// setting) the centre point joins the QR and only a negative `W₀ᶜ` needs a
/// rank-1 downdate ([`chol_downdate`](crate::chol_downdate)). Update: `S_y` likewise from `√R`,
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
pub struct SquareRootUkf<
    const N: usize,
    const M: usize,
    const U: usize,
    const S: usize,
    X = Euclidean,
> {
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
    records: Records<N, M>,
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

/// Lower-triangular `T` with `T Tᵀ = Aᵀᵀ Aᵀ + B Bᵀ`, i.e. `T = Rᵀ` where
/// `R` is the triangular factor of `qr([Bᵀ; Aᵀ])` (van der Merwe & Wan's
/// `qr([√W(𝒳 − x̄), √Q]ᵀ)`), by Householder reflections on the columns of
/// the stacked matrix. The stack is held as two fixed-size blocks because its
/// height `D + count` is not a const; only the first `count` rows of `at` are
/// used, and `at` is overwritten.
fn qr_lower<const D: usize, const S: usize>(
    at: &mut SMatrix<f64, S, D>,
    count: usize,
    b: &SMatrix<f64, D, D>,
) -> SMatrix<f64, D, D> {
    let mut bt = b.transpose();
    let count = count.min(S);
    for k in 0..D {
        // Householder vector from column k, rows k.. of Bᵀ and all of Aᵀ.
        let (x0, sq) = {
            let bc = &bt.as_slice()[k * D..(k + 1) * D];
            let ac = &at.as_slice()[k * S..k * S + count];
            let mut sq = 0.0;
            for v in &bc[k..] {
                sq += v * v;
            }
            for v in ac {
                sq += v * v;
            }
            (bc[k], sq)
        };
        if sq == 0.0 {
            continue;
        }
        let norm = math::sqrt(sq);
        let alpha = if x0 >= 0.0 { -norm } else { norm };
        let v0 = x0 - alpha;
        let beta = sq - x0 * x0 + v0 * v0;
        if beta == 0.0 {
            continue;
        }
        let mut vb = SVector::<f64, D>::zeros();
        vb.as_mut_slice()[k..].copy_from_slice(&bt.as_slice()[k * D + k..(k + 1) * D]);
        vb[k] = v0;
        let mut va = SVector::<f64, S>::zeros();
        va.as_mut_slice()[..count].copy_from_slice(&at.as_slice()[k * S..k * S + count]);
        let scale = 2.0 / beta;
        for r in k..D {
            let bc = &mut bt.as_mut_slice()[r * D..(r + 1) * D];
            let ac = &mut at.as_mut_slice()[r * S..r * S + count];
            let mut s = 0.0;
            for (x, v) in bc[k..].iter().zip(&vb.as_slice()[k..]) {
                s += x * v;
            }
            for (x, v) in ac.iter().zip(&va.as_slice()[..count]) {
                s += x * v;
            }
            let f = scale * s;
            for (x, v) in bc[k..].iter_mut().zip(&vb.as_slice()[k..]) {
                *x -= f * v;
            }
            for (x, v) in ac.iter_mut().zip(&va.as_slice()[..count]) {
                *x -= f * v;
            }
        }
        // Positive diagonal: flip row k of R (final from here on).
        if bt[(k, k)] < 0.0 {
            for r in k..D {
                bt[(k, r)] = -bt[(k, r)];
            }
        }
    }
    // T = Rᵀ; clear the rounding-level strictly lower part of R.
    let mut t = bt.transpose();
    for j in 1..D {
        for i in 0..j {
            t[(i, j)] = 0.0;
        }
    }
    t
}

/// Lower-triangular `T` with `T Tᵀ = B Bᵀ + Σ Wᵢᶜ dᵢ dᵢᵀ`: one QR over the
/// non-negative weights, then a rank-1 downdate per negative weight (e.g. a
/// negative `W₀ᶜ`).
fn triangular_sqrt<const D: usize, const S: usize>(
    base: &SMatrix<f64, D, D>,
    dev: &SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    what: Quantity,
) -> Result<SMatrix<f64, D, D>, UkfError> {
    let mut at = SMatrix::<f64, S, D>::zeros();
    for i in 0..w.count {
        if w.cov[i] > 0.0 {
            let c = math::sqrt(w.cov[i]);
            for k in 0..D {
                at[(i, k)] = dev[(k, i)] * c;
            }
        }
    }
    let mut t = qr_lower(&mut at, w.count, base);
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
            records: Records::new(x0, p0),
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
        self.records.current()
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
        let mut prop = SMatrix::<f64, N, S>::zeros();
        map_points(
            &pts,
            w.count,
            |x| f.transition(x, u, dt),
            Quantity::ProcessModelOutput,
            &mut prop,
        )?;
        let xm = self.space.mean(&prop, &w.mean, w.count);
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        let mut dev = SMatrix::<f64, N, S>::zeros();
        deviations(&prop, &xm, w.count, &self.space, &mut dev);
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
        let pm = sm * sm.transpose();
        let rec = self.records.pending();
        rec.prior_mean = xm;
        rec.prior_cov = pm;
        rec.posterior_mean = xm;
        rec.posterior_cov = pm;
        rec.process_noise = self.q;
        rec.predict_repair = repair;
        rec.update_repair = Repair::None;
        rec.measured = false;
        self.x = xm;
        self.s = sm;
        if self.options.redraw == SigmaRedraw::Reuse {
            self.propagated = prop;
        }
        self.fresh = true;
        Ok(self.records.commit())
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
            self.fresh = false;
            return Ok(self.records.skip(self.x, p));
        };
        check_finite(z, Quantity::Measurement)?;
        let (r, r_sqrt) = match r {
            Some(r) => (*r, check_spd(r, Quantity::MeasurementNoise)?),
            None => (self.r, self.r_sqrt),
        };
        let w = &self.weights;
        let mut drawn = SMatrix::<f64, N, S>::zeros();
        let pts = if self.fresh && self.options.redraw == SigmaRedraw::Reuse {
            &self.propagated
        } else {
            w.points(&self.x, &self.s, &self.space, &mut drawn);
            &drawn
        };
        let mut ys = SMatrix::<f64, M, S>::zeros();
        map_points(
            pts,
            w.count,
            |x| h.measure(x, u),
            Quantity::MeasurementModelOutput,
            &mut ys,
        )?;
        let ym = h.mean(&ys, &w.mean, w.count);
        let mut dy = SMatrix::<f64, M, S>::zeros();
        deviations(&ys, &ym, w.count, h, &mut dy);
        let mut dx = SMatrix::<f64, N, S>::zeros();
        deviations(pts, &self.x, w.count, &self.space, &mut dx);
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
        let ll = -0.5 * (nis + (M as f64) * crate::record::LN_2PI + ln_det);
        let pyy = sy * sy.transpose();
        let prior_cov = self.s * self.s.transpose();
        let process_noise = self.records.current().process_noise;
        let predict_repair = self.records.current().predict_repair;
        let rec = self.records.pending();
        rec.process_noise = process_noise;
        rec.predict_repair = predict_repair;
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
        Ok(self.records.commit())
    }

    /// The sigma-point spread of `h` at the current estimate (`H P⁺ Hᵀ`
    /// after an update); see [`Ukf::measurement_spread`](crate::Ukf::measurement_spread).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `u`, a non-finite `h`.
    pub fn measurement_spread<H: MeasurementModel<N, M, U> + ?Sized>(
        &self,
        h: &H,
        u: &SVector<f64, U>,
    ) -> Result<SMatrix<f64, M, M>, UkfError> {
        check_finite(u, Quantity::Input)?;
        let w = &self.weights;
        let mut pts = SMatrix::<f64, N, S>::zeros();
        w.points(&self.x, &self.s, &self.space, &mut pts);
        let mut ys = SMatrix::<f64, M, S>::zeros();
        map_points(
            &pts,
            w.count,
            |x| h.measure(x, u),
            Quantity::MeasurementModelOutput,
            &mut ys,
        )?;
        let mut dy = SMatrix::<f64, M, S>::zeros();
        Ok(crate::transform::moments(&ys, w, h, &mut dy).1)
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, Matrix3x4};

    #[test]
    fn qr_matches_the_gram_matrix() {
        let a = Matrix3x4::new(1.0, -2.0, 0.5, 0.0, 0.3, 1.0, 4.0, 2.0, -1.0, 0.2, 0.1, 3.0);
        let a0 = a;
        let b = Matrix3::new(0.5, 0.1, 0.0, 2.0, -0.3, 0.0, 0.0, 1.0, 0.7);
        let mut at = a.transpose();
        let t = qr_lower(&mut at, 4, &b);
        assert_relative_eq!(
            t * t.transpose(),
            a0 * a0.transpose() + b * b.transpose(),
            epsilon = 1e-12
        );
        for i in 0..3 {
            assert!(t[(i, i)] > 0.0);
            for j in (i + 1)..3 {
                assert_eq!(t[(i, j)], 0.0);
            }
        }
        // Only `count` rows of Aᵀ are used.
        let mut at = a0.transpose();
        let t = qr_lower(&mut at, 2, &b);
        let a2 = a0.fixed_columns::<2>(0).into_owned();
        assert_relative_eq!(
            t * t.transpose(),
            a2 * a2.transpose() + b * b.transpose(),
            epsilon = 1e-12
        );
    }
}
