//! The augmented-noise UKF (eq 13: `x^a = [x, 0, 0]`, `P^a = diag(P, Q, R)`).

use nalgebra::{SMatrix, SVector};

use crate::chol::{Repair, check_psd, check_spd, lower_factor, psd_sqrt, symmetrize};
use crate::error::{Quantity, UkfError};
use crate::model::{Manifold, NoisyMeasurementModel, NoisyProcessModel};
use crate::record::{
    FilterOptions, Records, SigmaRedraw, StepRecord, check_dt, check_finite, check_finite_mat,
    correct, nees,
};
use crate::sigma::SigmaWeights;
use crate::transform::{Euclidean, map_points, moments};

/// Copy the overlapping top-left block of a square matrix into another size
/// (used where the noise and the state/measurement dimensions coincide).
fn embed<const A: usize, const B: usize>(m: &SMatrix<f64, A, A>) -> SMatrix<f64, B, B> {
    let mut out = SMatrix::<f64, B, B>::zeros();
    for i in 0..A.min(B) {
        for j in 0..A.min(B) {
            out[(i, j)] = m[(i, j)];
        }
    }
    out
}

/// The augmented state space: `X`'s hooks on the first `N` components, linear
/// on the noise components.
struct Augmented<'a, X, const N: usize> {
    x: &'a X,
}

impl<X: Manifold<N>, const N: usize, const NA: usize> Manifold<NA> for Augmented<'_, X, N> {
    fn add(&self, a: &SVector<f64, NA>, d: &SVector<f64, NA>) -> SVector<f64, NA> {
        let mut out = a + d;
        let xs = self.x.add(
            &a.fixed_rows::<N>(0).into_owned(),
            &d.fixed_rows::<N>(0).into_owned(),
        );
        out.fixed_rows_mut::<N>(0).copy_from(&xs);
        out
    }
}

/// The UKF with noise in the sigma points (eq 13): the state is augmented
/// with the process noise `w ∈ ℝ^W` and the measurement noise `v ∈ ℝ^V`,
/// `x^a = [x, 0, 0]`, `P^a = diag(P, Q, R)`, and the models see the noise
/// samples directly, so noise may enter non-additively.
///
/// Const parameters: `N` state, `M` measurement, `U` input, `W` process noise,
/// `V` measurement noise, `NA = N + W + V`, and the sigma capacity `S`
/// (at least `2 NA + 1` for the scaled families). `X` gives the state hooks.
///
/// With [`SigmaRedraw::Reuse`] the update uses the propagated points and the
/// measurement-noise block drawn at prediction; with [`SigmaRedraw::Redraw`]
/// (default) it redraws from `diag(P⁻, Q, R)`. Both equal the Kalman filter
/// on linear models.
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{AdditiveNoise, AugmentedUkf, FilterOptions, Manifold, MeasurementModel, ProcessModel};
/// struct Walk;
/// impl Manifold<1> for Walk {}
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// impl MeasurementModel<1, 1, 1> for Walk {
///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
/// }
/// // NA = 1 + 1 + 1 = 3, S = 7.
/// let mut f = AugmentedUkf::<1, 1, 1, 1, 1, 3, 7>::new(
///     SVector::zeros(), SMatrix::identity(), SMatrix::identity() * 0.01,
///     SMatrix::identity() * 0.1, FilterOptions::default(),
/// ).unwrap();
/// let u = SVector::<f64, 1>::zeros();
/// let m = AdditiveNoise(Walk);
/// f.predict(&m, &u, 0.1).unwrap();
/// let rec = f.update(&m, &SVector::<f64, 1>::new(1.0), &u).unwrap();
/// assert!((rec.posterior_mean[0] - 1.01 / 1.11).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct AugmentedUkf<
    const N: usize,
    const M: usize,
    const U: usize,
    const W: usize,
    const V: usize,
    const NA: usize,
    const S: usize,
    X = Euclidean,
> {
    space: X,
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    q: SMatrix<f64, W, W>,
    r: SMatrix<f64, V, V>,
    q_sqrt: SMatrix<f64, W, W>,
    r_sqrt: SMatrix<f64, V, V>,
    options: FilterOptions,
    weights: SigmaWeights<S>,
    propagated: SMatrix<f64, N, S>,
    noise_v: SMatrix<f64, V, S>,
    fresh: bool,
    records: Records<N, M>,
}

impl<
    const N: usize,
    const M: usize,
    const U: usize,
    const W: usize,
    const V: usize,
    const NA: usize,
    const S: usize,
> AugmentedUkf<N, M, U, W, V, NA, S, Euclidean>
{
    /// Create a filter on a Euclidean state.
    ///
    /// # Errors
    ///
    /// As [`with_space`](Self::with_space).
    pub fn new(
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, W, W>,
        r: SMatrix<f64, V, V>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        Self::with_space(Euclidean, x0, p0, q, r, options)
    }
}

impl<
    const N: usize,
    const M: usize,
    const U: usize,
    const W: usize,
    const V: usize,
    const NA: usize,
    const S: usize,
    X: Manifold<N>,
> AugmentedUkf<N, M, U, W, V, NA, S, X>
{
    /// Create a filter with state hooks `space` at `x0 ~ N(x0, p0)`, with
    /// process noise `w ~ N(0, q)` and measurement noise `v ~ N(0, r)`.
    ///
    /// # Errors
    ///
    /// [`UkfError::DimensionMismatch`] unless `NA = N + W + V`; non-finite,
    /// non-symmetric or non-PD `p0`/`r`, non-PSD `q`; invalid sigma
    /// parameters or capacity; invalid Cholesky policy.
    pub fn with_space(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, W, W>,
        r: SMatrix<f64, V, V>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        if NA != N + W + V {
            return Err(UkfError::DimensionMismatch {
                expected: N + W + V,
                found: NA,
            });
        }
        check_finite(&x0, Quantity::State)?;
        check_spd(&p0, Quantity::StateCovariance)?;
        check_psd(&q, Quantity::ProcessNoise)?;
        let r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        let q_sqrt = psd_sqrt(&q, Quantity::ProcessNoise)?;
        options.cholesky.validate()?;
        let weights = options.family.weights::<S>(NA)?;
        Ok(Self {
            space,
            x: x0,
            p: p0,
            q,
            r,
            q_sqrt,
            r_sqrt,
            options,
            weights,
            propagated: SMatrix::zeros(),
            noise_v: SMatrix::zeros(),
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
    /// Process noise covariance `Q`.
    pub fn process_noise(&self) -> &SMatrix<f64, W, W> {
        &self.q
    }
    /// Measurement noise covariance `R`.
    pub fn measurement_noise(&self) -> &SMatrix<f64, V, V> {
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
    pub fn set_process_noise(&mut self, q: SMatrix<f64, W, W>) -> Result<(), UkfError> {
        check_psd(&q, Quantity::ProcessNoise)?;
        let s = psd_sqrt(&q, Quantity::ProcessNoise)?;
        self.q = q;
        self.q_sqrt = s;
        Ok(())
    }

    /// Replace `R`. With [`SigmaRedraw::Reuse`] the new `R` takes effect from
    /// the next prediction (the noise points of the current one are kept).
    ///
    /// # Errors
    ///
    /// Unless `r` is finite, symmetric and positive definite.
    pub fn set_measurement_noise(&mut self, r: SMatrix<f64, V, V>) -> Result<(), UkfError> {
        let s = check_spd(&r, Quantity::MeasurementNoise)?;
        self.r = r;
        self.r_sqrt = s;
        Ok(())
    }

    /// Augmented sigma points of `N(x^a = [x, 0, 0], diag(L Lᵀ, Q, R))`.
    fn augmented_points(
        &self,
        x: &SVector<f64, N>,
        l: &SMatrix<f64, N, N>,
        r_sqrt: &SMatrix<f64, V, V>,
    ) -> SMatrix<f64, NA, S> {
        let mut xa = SVector::<f64, NA>::zeros();
        xa.fixed_rows_mut::<N>(0).copy_from(x);
        let mut la = SMatrix::<f64, NA, NA>::zeros();
        la.fixed_view_mut::<N, N>(0, 0).copy_from(l);
        la.fixed_view_mut::<W, W>(N, N).copy_from(&self.q_sqrt);
        la.fixed_view_mut::<V, V>(N + W, N + W).copy_from(r_sqrt);
        let mut pts = SMatrix::<f64, NA, S>::zeros();
        self.weights
            .points(&xa, &la, &Augmented::<X, N> { x: &self.space }, &mut pts);
        pts
    }

    /// Prediction (eqs 13–15 with the augmented state): propagate
    /// `𝒳ˣᵢ' = f(𝒳ˣᵢ, u, 𝒳ʷᵢ, dt)`; `P⁻ = Σ Wᶜ (𝒳ˣᵢ' ⊖ x⁻)(…)ᵀ` (no `+ Q`:
    /// the noise is inside the points).
    ///
    /// # Errors
    ///
    /// As [`Ukf::predict`](crate::Ukf::predict).
    pub fn predict<F: NoisyProcessModel<N, U, W> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_dt(dt)?;
        check_finite(u, Quantity::Input)?;
        let (chol_p, repair_p) =
            lower_factor(&self.p, self.options.cholesky, Quantity::StateCovariance)?;
        let pts = self.augmented_points(&self.x, &chol_p, &self.r_sqrt);
        let mut prop = SMatrix::<f64, N, S>::zeros();
        map_points(
            &pts,
            self.weights.count,
            |xa| {
                f.transition_with_noise(
                    &xa.fixed_rows::<N>(0).into_owned(),
                    u,
                    &xa.fixed_rows::<W>(N).into_owned(),
                    dt,
                )
            },
            Quantity::ProcessModelOutput,
            &mut prop,
        )?;
        let mut dev = SMatrix::<f64, N, S>::zeros();
        let (xm, spread) = moments(&prop, &self.weights, &self.space, &mut dev);
        let pm = symmetrize(&spread);
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        check_finite_mat(&pm, Quantity::StateCovariance)?;
        let rec = self.records.pending();
        rec.prior_mean = xm;
        rec.prior_cov = pm;
        rec.posterior_mean = xm;
        rec.posterior_cov = pm;
        rec.process_noise = if W == N {
            embed(&self.q)
        } else {
            SMatrix::zeros()
        };
        rec.predict_repair = repair_p;
        rec.update_repair = Repair::None;
        rec.measured = false;
        self.x = xm;
        self.p = pm;
        self.noise_v = pts.fixed_rows::<V>(N + W).into_owned();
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
    /// As [`update_with`](Self::update_with).
    pub fn update<H: NoisyMeasurementModel<N, M, U, V> + ?Sized>(
        &mut self,
        h: &H,
        z: &SVector<f64, M>,
        u: &SVector<f64, U>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.update_with(h, Some(z), u, None)
    }

    /// Measurement update `𝒴ᵢ = h(𝒳ˣᵢ, u, 𝒳ᵛᵢ)`, `P_yy = Σ Wᶜ dz dzᵀ` (no
    /// `+ R`). `z = None` skips the update (missing measurement). A per-call
    /// `r` redraws the measurement-noise block of the points from it.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `z`, `u` or `r`, non-SPD `r`, a Cholesky failure under
    /// [`CholeskyPolicy::Fail`](crate::CholeskyPolicy::Fail), or a
    /// non-finite `h`. The filter is unchanged on error.
    pub fn update_with<H: NoisyMeasurementModel<N, M, U, V> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, V, V>>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_finite(u, Quantity::Input)?;
        let Some(z) = z else {
            self.fresh = false;
            return Ok(self.records.skip(self.x, self.p));
        };
        check_finite(z, Quantity::Measurement)?;
        let (r, r_sqrt) = match r {
            Some(r) => (*r, check_spd(r, Quantity::MeasurementNoise)?),
            None => (self.r, self.r_sqrt),
        };
        let mut repair = Repair::None;
        let (pts, vpts) = if self.fresh && self.options.redraw == SigmaRedraw::Reuse {
            let v = if r == self.r {
                self.noise_v
            } else {
                // Same sigma pattern, new R block (blocks are independent).
                let zero = SMatrix::<f64, N, N>::zeros();
                let a = self.augmented_points(&SVector::zeros(), &zero, &r_sqrt);
                a.fixed_rows::<V>(N + W).into_owned()
            };
            (self.propagated, v)
        } else {
            let (chol_p, repair_p) =
                lower_factor(&self.p, self.options.cholesky, Quantity::StateCovariance)?;
            repair = repair_p;
            let a = self.augmented_points(&self.x, &chol_p, &r_sqrt);
            (
                a.fixed_rows::<N>(0).into_owned(),
                a.fixed_rows::<V>(N + W).into_owned(),
            )
        };
        let w = &self.weights;
        let mut i = 0usize;
        let mut ys = SMatrix::<f64, M, S>::zeros();
        map_points(
            &pts,
            w.count,
            |x| {
                let y = h.measure_with_noise(x, u, &vpts.column(i).into_owned());
                i += 1;
                y
            },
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
            &pts,
            &ys,
            w,
            z,
            &SMatrix::zeros(),
            self.options.cholesky,
            |x| h.measure_with_noise(x, u, &SVector::zeros()),
            rec,
        )?;
        // The points carry the noise, so `P_yy` includes it; report the spread
        // without it (and R itself) where noise and measurement share a size.
        let r_rec = if V == M { embed(&r) } else { SMatrix::zeros() };
        rec.measurement_spread = rec.innovation_cov - r_rec;
        rec.measurement_noise = r_rec;
        rec.process_noise = process_noise;
        rec.predict_repair = predict_repair;
        rec.update_repair = repair.or(rec.update_repair);
        self.x = rec.posterior_mean;
        self.p = rec.posterior_cov;
        self.fresh = false;
        Ok(self.records.commit())
    }

    /// NEES of the current estimate against `truth` (state residual hook).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `truth`, or a non-PD `P`.
    pub fn nees(&self, truth: &SVector<f64, N>) -> Result<f64, UkfError> {
        check_finite(truth, Quantity::State)?;
        nees(&self.space.residual(&self.x, truth), &self.p)
    }
}
