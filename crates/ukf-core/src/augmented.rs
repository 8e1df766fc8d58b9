//! The augmented-noise UKF (eq 13: `x^a = [x, 0, 0]`, `P^a = diag(P, Q, R)`).

use nalgebra::{SMatrix, SVector};

use crate::chol::{Repair, check_spd, lower_factor, psd_sqrt, psd_with_sqrt, symmetrize};
use crate::correct::correct;
use crate::covariance::CheckedCovariance;
use crate::error::{Quantity, UkfError};
use crate::filter::{
    Base, Prior, Update, additive_update, check_predict, check_update, commit_prior,
    factor_or_form, fill_prior, impl_sigma_filter, pick_noise,
};
use crate::finite::{check_finite, check_finite_mat};
use crate::model::{
    AdditiveNoise, Manifold, MeasurementModel, NoisyMeasurementModel, NoisyProcessModel,
    ProcessModel,
};
use crate::options::FilterOptions;
use crate::record::{Records, StepRecord};
use crate::transform::{Euclidean, deviations, map_points, moments};

/// `m` as a `B × B` matrix where the sizes coincide (noise and state, or
/// noise and measurement, of the same dimension), zeros otherwise: what the
/// step record can report of `Q` and `R`.
fn embed<const A: usize, const B: usize>(m: &SMatrix<f64, A, A>) -> SMatrix<f64, B, B> {
    SMatrix::<f64, B, B>::from_fn(|i, j| if A == B { m[(i, j)] } else { 0.0 })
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
/// Through [`SigmaFilter`](crate::SigmaFilter) (available when `W = N` and
/// `V = M`) the models are additive and are wrapped in [`AdditiveNoise`];
/// other sensors ([`update_sensor`](crate::SigmaFilter::update_sensor)) add
/// their `R` to `P_yy`, using the state block of the augmented points.
///
/// With [`SigmaRedraw::Reuse`](crate::SigmaRedraw::Reuse) the update uses the propagated points and the
/// measurement-noise block drawn at prediction; with [`SigmaRedraw::Redraw`](crate::SigmaRedraw::Redraw)
/// (default) it redraws from `diag(P⁻, Q, R)`. Both equal the Kalman filter
/// on linear models.
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{AugmentedUkf, FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter};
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
/// // Through `SigmaFilter` the models are additive; `predict_noisy` and
/// // `update_noisy` take models that see the noise samples.
/// f.predict(&Walk, &u, 0.1).unwrap();
/// let rec = f.update(&Walk, &SVector::<f64, 1>::new(1.0), &u).unwrap();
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
    k: Augment<N, W, V, NA, S, X>,
    records: Records<N, M>,
    _input: core::marker::PhantomData<fn(&SVector<f64, U>)>,
}

/// Everything of the augmented filter but its records.
#[derive(Clone, Debug)]
pub(crate) struct Augment<
    const N: usize,
    const W: usize,
    const V: usize,
    const NA: usize,
    const S: usize,
    X,
> {
    pub(crate) base: Base<N, S, X>,
    p: SMatrix<f64, N, N>,
    pub(crate) q: SMatrix<f64, W, W>,
    q_sqrt: SMatrix<f64, W, W>,
    pub(crate) r: SMatrix<f64, V, V>,
    pub(crate) r_sqrt: SMatrix<f64, V, V>,
    /// The measurement-noise rows of the last prediction's points.
    noise_v: SMatrix<f64, V, S>,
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
        check_spd(&p0, Quantity::StateCovariance)?;
        let (q, q_sqrt) = psd_with_sqrt(q, Quantity::ProcessNoise)?;
        let r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        Ok(Self {
            k: Augment {
                base: Base::new(space, x0, options, NA)?,
                p: symmetrize(&p0),
                q,
                q_sqrt,
                r,
                r_sqrt,
                noise_v: SMatrix::zeros(),
            },
            records: Records::new(x0, p0),
            _input: core::marker::PhantomData,
        })
    }

    /// Current state mean (also [`SigmaFilter::state`](crate::SigmaFilter::state)).
    pub fn state(&self) -> SVector<f64, N> {
        self.k.base.x
    }
    /// Current state covariance.
    pub fn covariance(&self) -> SMatrix<f64, N, N> {
        self.k.p
    }
    /// Process noise covariance `Q` (`W × W`).
    pub fn process_noise(&self) -> SMatrix<f64, W, W> {
        self.k.q
    }
    /// Measurement noise covariance `R` (`V × V`).
    pub fn measurement_noise(&self) -> SMatrix<f64, V, V> {
        self.k.r
    }
    /// The record of the most recent predict/update.
    pub fn last_step(&self) -> &StepRecord<N, M> {
        self.records.current()
    }

    /// Replace `Q` and `R` of any noise dimensions; with
    /// [`SigmaRedraw::Reuse`](crate::SigmaRedraw::Reuse) a new `R` takes
    /// effect from the next prediction.
    ///
    /// # Errors
    ///
    /// Unless `q` is finite, symmetric and PSD and `r` symmetric positive
    /// definite; nothing changes then.
    pub fn set_noise_covariances(
        &mut self,
        q: SMatrix<f64, W, W>,
        r: SMatrix<f64, V, V>,
    ) -> Result<(), UkfError> {
        let r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        self.k.set_q(q)?;
        self.k.r = r;
        self.k.r_sqrt = r_sqrt;
        Ok(())
    }

    /// Prediction (eqs 13–15 with the augmented state): propagate
    /// `𝒳ˣᵢ' = f(𝒳ˣᵢ, u, 𝒳ʷᵢ, dt)`; `P⁻ = Σ Wᶜ (𝒳ˣᵢ' ⊖ x⁻)(…)ᵀ` (no `+ Q`:
    /// the noise is inside the points).
    ///
    /// # Errors
    ///
    /// As [`SigmaFilter::predict`](crate::SigmaFilter::predict).
    pub fn predict_noisy<F: NoisyProcessModel<N, U, W> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        check_predict(u, dt)?;
        let repair = fill_prior(self.records.pending(), self.k.predict_noisy(f, u, dt)?);
        Ok(commit_prior(&mut self.records, repair))
    }

    /// Measurement update `𝒴ᵢ = h(𝒳ˣᵢ, u, 𝒳ᵛᵢ)`, `P_yy = Σ Wᶜ dz dzᵀ` (no
    /// `+ R`). `z = None` skips the update (missing measurement). A per-call
    /// `r` redraws the measurement-noise block of the points from it.
    ///
    /// # Errors
    ///
    /// As [`SigmaFilter::update_with`](crate::SigmaFilter::update_with).
    pub fn update_noisy_with<H: NoisyMeasurementModel<N, M, U, V> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, V, V>>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        let Some(z) = check_update(u, z)? else {
            let (x, p) = self.k.skip();
            return Ok(self.records.skip(x, p));
        };
        let (prior, rec) = self.records.split();
        self.k.correct_noisy(h, z, u, r, prior, rec)?;
        Ok(self.records.commit())
    }

    /// [`update_noisy_with`](Self::update_noisy_with) with a measurement and
    /// the filter's own `R`.
    ///
    /// # Errors
    ///
    /// As [`update_noisy_with`](Self::update_noisy_with).
    pub fn update_noisy<H: NoisyMeasurementModel<N, M, U, V> + ?Sized>(
        &mut self,
        h: &H,
        z: &SVector<f64, M>,
        u: &SVector<f64, U>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.update_noisy_with(h, Some(z), u, None)
    }
}

impl<const N: usize, const W: usize, const V: usize, const NA: usize, const S: usize, X>
    Augment<N, W, V, NA, S, X>
where
    X: Manifold<N>,
{
    pub(crate) fn cov(&self) -> SMatrix<f64, N, N> {
        self.p
    }
    pub(crate) fn set_cov(&mut self, p: SMatrix<f64, N, N>, _l: SMatrix<f64, N, N>) {
        self.p = symmetrize(&p);
    }
    pub(crate) fn set_q(&mut self, q: SMatrix<f64, W, W>) -> Result<(), UkfError> {
        (self.q, self.q_sqrt) = psd_with_sqrt(q, Quantity::ProcessNoise)?;
        Ok(())
    }
    pub(crate) fn set_checked_q(&mut self, q: &CheckedCovariance<W>) -> Result<(), UkfError> {
        self.q_sqrt = psd_sqrt(q.matrix(), Quantity::ProcessNoise)?;
        self.q = *q.matrix();
        Ok(())
    }
    pub(crate) fn skip(&mut self) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        self.base.fresh = false;
        (self.base.x, self.p)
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
        self.base.weights.points(
            &xa,
            &la,
            &Augmented::<X, N> {
                x: &self.base.space,
            },
            &mut pts,
        );
        pts
    }

    /// Augmented points drawn from `(x, P)` under the Cholesky policy.
    fn draw(&self, r_sqrt: &SMatrix<f64, V, V>) -> Result<(SMatrix<f64, NA, S>, Repair), UkfError> {
        let b = &self.base;
        let (l, repair) = lower_factor(&self.p, b.options.factoring(), Quantity::StateCovariance)?;
        Ok((self.augmented_points(&b.x, &l, r_sqrt), repair))
    }

    /// The state rows the update maps through `h` and their repair.
    fn state_points(&self) -> Result<(SMatrix<f64, N, S>, Repair), UkfError> {
        if self.base.reuse() {
            return Ok((self.base.propagated, Repair::None));
        }
        let (a, repair) = self.draw(&self.r_sqrt)?;
        Ok((a.fixed_rows::<N>(0).into_owned(), repair))
    }

    /// Prediction with the noise inside the points; installed on success.
    pub(crate) fn predict_noisy<const U: usize, F: NoisyProcessModel<N, U, W> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<Prior<N>, UkfError> {
        let (pts, repair) = self.draw(&self.r_sqrt)?;
        let w = &self.base.weights;
        let mut prop = SMatrix::<f64, N, S>::zeros();
        map_points(
            &pts,
            w.count,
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
        let (xm, spread) = moments(&prop, w, &self.base.space, &mut dev);
        let pm = spread;
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        check_finite_mat(&pm, Quantity::StateCovariance)?;
        self.base.install_prior(xm, &mut prop);
        self.p = pm;
        self.noise_v = pts.fixed_rows::<V>(N + W).into_owned();
        Ok((xm, pm, embed(&self.q), repair))
    }

    /// The own sensor's update with the noise inside the points.
    pub(crate) fn correct_noisy<const U: usize, const M: usize, H>(
        &mut self,
        h: &H,
        z: &SVector<f64, M>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, V, V>>,
        prior: &StepRecord<N, M>,
        rec: &mut StepRecord<N, M>,
    ) -> Result<(), UkfError>
    where
        H: NoisyMeasurementModel<N, M, U, V> + ?Sized,
    {
        let (r, r_sqrt) = pick_noise(r, (&self.r, Some(&self.r_sqrt)))?;
        let mut slot = None;
        let r_sqrt = *factor_or_form(&r, r_sqrt.as_ref(), &mut slot)?;
        let b = &self.base;
        let (pts, vpts, repair) = if b.reuse() {
            let v = if r == self.r {
                self.noise_v
            } else {
                // Same sigma pattern, new R block (blocks are independent).
                let a = self.augmented_points(&SVector::zeros(), &SMatrix::zeros(), &r_sqrt);
                a.fixed_rows::<V>(N + W).into_owned()
            };
            (b.propagated, v, Repair::None)
        } else {
            let (a, repair) = self.draw(&r_sqrt)?;
            (
                a.fixed_rows::<N>(0).into_owned(),
                a.fixed_rows::<V>(N + W).into_owned(),
                repair,
            )
        };
        let w = &b.weights;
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
        let mut dx = SMatrix::zeros();
        deviations(&pts, &b.x, w.count, &b.space, &mut dx);
        correct(
            &b.space,
            h,
            &b.x,
            &self.p,
            &dx,
            &mut ys,
            w,
            z,
            &SMatrix::zeros(),
            b.options.factoring(),
            |x| h.measure_with_noise(x, u, &SVector::zeros()),
            rec,
        )?;
        // The points carry the noise, so `P_yy` includes it; report the
        // spread without it (and R itself) where noise and measurement share
        // a size.
        let r_rec = embed(&r);
        rec.measurement_spread = rec.innovation_cov - r_rec;
        rec.measurement_noise = r_rec;
        rec.process_noise = prior.process_noise;
        rec.predict_repair = prior.predict_repair;
        rec.update_repair = repair.or(rec.update_repair);
        self.install_posterior(rec);
        Ok(())
    }

    fn install_posterior<const K: usize>(&mut self, rec: &StepRecord<N, K>) {
        self.base.x = rec.posterior_mean;
        self.base.fresh = false;
        self.p = rec.posterior_cov;
    }

    /// Any other sensor: additive `r` on the state block of the points.
    pub(crate) fn correct<const U: usize, const K: usize, const M2: usize, H>(
        &mut self,
        mut up: Update<'_, N, K, U, M2, H>,
    ) -> Result<(), UkfError>
    where
        H: MeasurementModel<N, K, U> + ?Sized,
    {
        let (pts, repair) = self.state_points()?;
        let mut dx = SMatrix::zeros();
        deviations(
            &pts,
            &self.base.x,
            self.base.weights.count,
            &self.base.space,
            &mut dx,
        );
        let r = up.r;
        additive_update(&self.base, &self.p, &pts, &dx, (repair, false), r, &mut up)?;
        self.install_posterior(up.rec);
        Ok(())
    }

    /// The state block of augmented points drawn from the current `(x, P)`
    /// (a valid sigma set of the state marginal).
    pub(crate) fn current_points(&self) -> Result<SMatrix<f64, N, S>, UkfError> {
        let (a, _) = self.draw(&self.r_sqrt)?;
        Ok(a.fixed_rows::<N>(0).into_owned())
    }
}

/// The additive-model entry points, where the noise has the state's and the
/// measurement's sizes.
impl<const N: usize, const M: usize, const NA: usize, const S: usize, X> Augment<N, N, M, NA, S, X>
where
    X: Manifold<N>,
{
    pub(crate) fn predict_into<const U: usize, F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
        rec: &mut StepRecord<N, M>,
    ) -> Result<Repair, UkfError> {
        Ok(fill_prior(
            rec,
            self.predict_noisy(&AdditiveNoise(f), u, dt)?,
        ))
    }

    pub(crate) fn correct_own<const U: usize, H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: &SVector<f64, M>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, M, M>>,
        prior: &StepRecord<N, M>,
        rec: &mut StepRecord<N, M>,
    ) -> Result<(), UkfError> {
        self.correct_noisy(&AdditiveNoise(h), z, u, r, prior, rec)
    }
}

impl_sigma_filter!(
    AugmentedUkf<N, M, U, N, M, NA, S, X>,
    kernel,
    [const N: usize, const M: usize, const U: usize, const NA: usize, const S: usize, X: Manifold<N>]
);
