//! The additive-noise UKF (eqs 12–18).

use nalgebra::{SMatrix, SVector};

use crate::chol::{Repair, check_psd, check_spd, lower_factor, symmetrize};
use crate::error::{Quantity, UkfError};
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::record::{
    FilterOptions, Records, SigmaRedraw, StepRecord, check_dt, check_finite, check_finite_mat,
    correct, nees,
};
use crate::sigma::SigmaWeights;
use crate::transform::{Euclidean, map_points, moments};

/// The additive-noise Unscented Kalman Filter of eqs 12–18:
/// `x_{k+1} = f(x_k, u_k, dt) + w_k`, `z_k = h(x_k, u_k) + v_k`,
/// `w ~ N(0, Q)`, `v ~ N(0, R)`.
///
/// Const parameters: state `N`, measurement `M`, input `U`, and the
/// sigma-point capacity `S` (at least the family's point count, `2N + 1` for
/// the scaled families; write `{ ukf_core::sigma_count(N) }`). `X` supplies
/// the state's residual/add/mean hooks ([`Euclidean`] by default; the
/// measurement's hooks come from each [`MeasurementModel`]). Every step runs
/// on the stack: nothing allocates.
///
/// Every method that changes the filter either succeeds with finite values or
/// returns an error and leaves the filter exactly as it was.
///
/// # Example
///
/// A scalar random walk observed directly:
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, Ukf};
/// struct Walk;
/// impl Manifold<1> for Walk {} // measurement hooks: linear
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// impl MeasurementModel<1, 1, 1> for Walk {
///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
/// }
/// let mut f = Ukf::<1, 1, 1, 3>::new(
///     SVector::zeros(), SMatrix::identity(), SMatrix::identity() * 0.01,
///     SMatrix::identity() * 0.1, FilterOptions::default(),
/// ).unwrap();
/// let u = SVector::<f64, 1>::zeros();
/// f.predict(&Walk, &u, 0.1).unwrap();
/// let rec = f.update(&Walk, &SVector::<f64, 1>::new(1.0), &u).unwrap();
/// // Scalar KF: P⁻ = 1.01, K = 1.01 / 1.11.
/// assert!((rec.posterior_mean[0] - 1.01 / 1.11).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct Ukf<const N: usize, const M: usize, const U: usize, const S: usize, X = Euclidean> {
    space: X,
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    r: SMatrix<f64, M, M>,
    options: FilterOptions,
    weights: SigmaWeights<S>,
    /// Propagated sigma points of the last prediction (for `SigmaRedraw::Reuse`).
    propagated: SMatrix<f64, N, S>,
    /// Whether `propagated` belongs to the current prior.
    fresh: bool,
    records: Records<N, M>,
}

impl<const N: usize, const M: usize, const U: usize, const S: usize> Ukf<N, M, U, S, Euclidean> {
    /// Create a filter on a Euclidean state at `x0 ~ N(x0, p0)` with noise
    /// covariances `q`, `r` (eq 12).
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

impl<const N: usize, const M: usize, const U: usize, const S: usize, X: Manifold<N>>
    Ukf<N, M, U, S, X>
{
    /// Create a filter whose state hooks are `space` (e.g. one that wraps a
    /// heading), at `x0 ~ N(x0, p0)` with noise covariances `q`, `r`.
    ///
    /// # Errors
    ///
    /// - [`UkfError::NonFinite`] for NaN/∞ anywhere;
    /// - [`UkfError::NotSymmetric`] / [`UkfError::NotPositiveDefinite`] unless
    ///   `p0` and `r` are symmetric positive definite and `q` symmetric PSD;
    /// - sigma-family and policy errors from [`SigmaFamily::weights`](crate::SigmaFamily::weights)
    ///   and [`CholeskyPolicy::validate`](crate::CholeskyPolicy::validate).
    pub fn with_space(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        check_finite(&x0, Quantity::State)?;
        check_spd(&p0, Quantity::StateCovariance)?;
        check_psd(&q, Quantity::ProcessNoise)?;
        check_spd(&r, Quantity::MeasurementNoise)?;
        options.cholesky.validate()?;
        let weights = options.family.weights::<S>(N)?;
        Ok(Self {
            space,
            x: x0,
            p: p0,
            q,
            r,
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
    /// Current state covariance.
    pub fn covariance(&self) -> &SMatrix<f64, N, N> {
        &self.p
    }
    /// Current process noise `Q`.
    pub fn process_noise(&self) -> &SMatrix<f64, N, N> {
        &self.q
    }
    /// Current measurement noise `R`.
    pub fn measurement_noise(&self) -> &SMatrix<f64, M, M> {
        &self.r
    }
    /// Options in force.
    pub fn options(&self) -> &FilterOptions {
        &self.options
    }
    /// Sigma-point weights in use.
    pub fn weights(&self) -> &SigmaWeights<S> {
        &self.weights
    }
    /// The record of the most recent predict/update.
    pub fn last_step(&self) -> &StepRecord<N, M> {
        self.records.current()
    }

    /// Replace `Q` (e.g. from an adaptive scheme).
    ///
    /// # Errors
    ///
    /// Unless `q` is finite, symmetric and PSD; the filter is unchanged then.
    pub fn set_process_noise(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        check_psd(&q, Quantity::ProcessNoise)?;
        self.q = q;
        Ok(())
    }

    /// Replace `R`.
    ///
    /// # Errors
    ///
    /// Unless `r` is finite, symmetric and positive definite.
    pub fn set_measurement_noise(&mut self, r: SMatrix<f64, M, M>) -> Result<(), UkfError> {
        check_spd(&r, Quantity::MeasurementNoise)?;
        self.r = r;
        Ok(())
    }

    /// Overwrite the state and covariance (e.g. after a reset).
    ///
    /// # Errors
    ///
    /// Unless `x` is finite and `p` symmetric positive definite.
    pub fn set_state(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        check_finite(&x, Quantity::State)?;
        check_spd(&p, Quantity::StateCovariance)?;
        self.x = x;
        self.p = p;
        self.fresh = false;
        Ok(())
    }

    /// Prediction step (eqs 14–15): draw sigma points from `(x, P)`,
    /// propagate them through `f`, and form
    /// `x⁻ = Σ Wᵐ 𝒳*ᵢ`, `P⁻ = Σ Wᶜ (𝒳*ᵢ ⊖ x⁻)(𝒳*ᵢ ⊖ x⁻)ᵀ + Q`.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `u` or `dt`, `dt ≤ 0`, a non-PD `P` under
    /// [`CholeskyPolicy::Fail`](crate::CholeskyPolicy::Fail), or a
    /// non-finite output of `f`. The filter is unchanged on error.
    pub fn predict<F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_dt(dt)?;
        check_finite(u, Quantity::Input)?;
        let (chol_p, repair_p) =
            lower_factor(&self.p, self.options.cholesky, Quantity::StateCovariance)?;
        let mut pts = SMatrix::<f64, N, S>::zeros();
        self.weights.points(&self.x, &chol_p, &self.space, &mut pts);
        let mut prop = SMatrix::<f64, N, S>::zeros();
        map_points(
            &pts,
            self.weights.count,
            |x| f.transition(x, u, dt),
            Quantity::ProcessModelOutput,
            &mut prop,
        )?;
        let mut dev = SMatrix::<f64, N, S>::zeros();
        let (xm, spread) = moments(&prop, &self.weights, &self.space, &mut dev);
        let pm = symmetrize(&(spread + self.q));
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        check_finite_mat(&pm, Quantity::StateCovariance)?;
        let rec = self.records.pending();
        rec.prior_mean = xm;
        rec.prior_cov = pm;
        rec.posterior_mean = xm;
        rec.posterior_cov = pm;
        rec.process_noise = self.q;
        rec.predict_repair = repair_p;
        rec.update_repair = Repair::None;
        rec.measured = false;
        // Commit.
        self.x = xm;
        self.p = pm;
        if self.options.redraw == SigmaRedraw::Reuse {
            self.propagated = prop;
        }
        self.fresh = true;
        Ok(self.records.commit())
    }

    /// Measurement update (eq 18) with the filter's own `R`.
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

    /// Measurement update (eq 18) with an optional measurement (`None`: the
    /// measurement is missing, the posterior is the prior) and an optional
    /// per-call `R` (the filter's `R` is left as it is).
    ///
    /// `P_yy = Σ Wᶜ (𝒴ᵢ ⊖ ŷ)(𝒴ᵢ ⊖ ŷ)ᵀ + R`, `P_xy = Σ Wᶜ (𝒳ᵢ ⊖ x⁻)(𝒴ᵢ ⊖ ŷ)ᵀ`,
    /// `K = P_xy P_yy⁻¹`, `x⁺ = x⁻ ⊕ K (z ⊖ ŷ)`, `P⁺ = P⁻ − K P_yy Kᵀ`.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `z`, `u` or `r`; a non-SPD `r`; a non-PD `P⁻` or `P_yy` under
    /// [`CholeskyPolicy::Fail`](crate::CholeskyPolicy::Fail); a non-finite
    /// output of `h`. The filter is unchanged on error.
    pub fn update_with<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, M, M>>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_finite(u, Quantity::Input)?;
        let Some(z) = z else {
            self.fresh = false;
            return Ok(self.records.skip(self.x, self.p));
        };
        check_finite(z, Quantity::Measurement)?;
        let r = match r {
            Some(r) => {
                check_spd(r, Quantity::MeasurementNoise)?;
                *r
            }
            None => self.r,
        };
        let w = &self.weights;
        let mut redraw_repair = Repair::None;
        let mut drawn = SMatrix::<f64, N, S>::zeros();
        let pts = if self.fresh && self.options.redraw == SigmaRedraw::Reuse {
            &self.propagated
        } else {
            let (chol_p, repair_p) =
                lower_factor(&self.p, self.options.cholesky, Quantity::StateCovariance)?;
            redraw_repair = repair_p;
            w.points(&self.x, &chol_p, &self.space, &mut drawn);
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
        let process_noise = self.records.current().process_noise;
        let predict_repair = self.records.current().predict_repair;
        let rec = self.records.pending();
        correct(
            &self.space,
            h,
            &self.x,
            &self.p,
            pts,
            &ys,
            w,
            z,
            &r,
            self.options.cholesky,
            |x| h.measure(x, u),
            rec,
        )?;
        rec.measurement_noise = r;
        rec.process_noise = process_noise;
        rec.predict_repair = predict_repair;
        rec.update_repair = redraw_repair.or(rec.update_repair);
        // Commit.
        self.x = rec.posterior_mean;
        self.p = rec.posterior_cov;
        self.fresh = false;
        Ok(self.records.commit())
    }

    /// The sigma-point spread of `h` at the current estimate,
    /// `Σ Wᶜ (h(𝒳ᵢ) ⊖ ȳ)(h(𝒳ᵢ) ⊖ ȳ)ᵀ` for `𝒳ᵢ` drawn from `(x, P)`. Called after
    /// an update it is `H P⁺ Hᵀ` by sigma points, which residual-based noise
    /// adaptation needs (`R = C_ε + H P⁺ Hᵀ`).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `u`, a non-PD `P` under the `Fail` policy, a non-finite `h`.
    ///
    /// # Example
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{FilterOptions, Manifold, MeasurementModel, Ukf};
    /// struct Twice;
    /// impl Manifold<1> for Twice {}
    /// impl MeasurementModel<1, 1, 1> for Twice {
    ///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { x * 2.0 }
    /// }
    /// let f = Ukf::<1, 1, 1, 3>::new(SVector::zeros(), SMatrix::identity() * 0.5,
    ///     SMatrix::zeros(), SMatrix::identity(), FilterOptions::default()).unwrap();
    /// let s = f.measurement_spread(&Twice, &SVector::zeros()).unwrap();
    /// assert!((s[(0, 0)] - 2.0).abs() < 1e-12); // H P Hᵀ = 4 · 0.5
    /// ```
    pub fn measurement_spread<H: MeasurementModel<N, M, U> + ?Sized>(
        &self,
        h: &H,
        u: &SVector<f64, U>,
    ) -> Result<SMatrix<f64, M, M>, UkfError> {
        check_finite(u, Quantity::Input)?;
        let t = crate::transform::unscented_transform_on(
            &self.weights,
            &self.x,
            &self.p,
            self.options.cholesky,
            &self.space,
            h,
            |x| h.measure(x, u),
        )?;
        Ok(t.cov)
    }

    /// NEES `(x ⊖ truth)ᵀ P⁻¹ (x ⊖ truth)` of the current estimate, using
    /// the state space's residual (so headings wrap).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `truth`, or a non-PD `P`.
    pub fn nees(&self, truth: &SVector<f64, N>) -> Result<f64, UkfError> {
        check_finite(truth, Quantity::State)?;
        nees(&self.space.residual(&self.x, truth), &self.p)
    }

    /// The state space (hooks) of this filter.
    pub fn space(&self) -> &X {
        &self.space
    }
}
