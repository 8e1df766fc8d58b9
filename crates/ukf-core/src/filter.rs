//! The one interface every filter implements ([`SigmaFilter`]), the
//! per-sensor noise and record ([`Sensor`]), and the state and step skeleton
//! the static filters share.

use nalgebra::{SMatrix, SVector};

use crate::chol::{Repair, check_spd};
use crate::covariance::CheckedCovariance;
use crate::error::{Quantity, UkfError};
use crate::finite::{check_dt, check_finite};
use crate::likelihood::nees;
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::options::{FilterOptions, SigmaRedraw};
use crate::record::{Records, StepRecord};
use crate::sigma::SigmaWeights;

/// A sigma-point filter on an `N`-dimensional state with a `U`-dimensional
/// input and its own `M`-dimensional sensor: the additive [`Ukf`](crate::Ukf),
/// the [`SquareRootUkf`](crate::SquareRootUkf), the
/// [`AugmentedUkf`](crate::AugmentedUkf) and the run-time-sized
/// `dynamic::Fixed` all implement it, so adaptive schemes, scenario runners
/// and user code drive any of them through one API.
///
/// - The filter's own sensor has its `R` inside the filter (adaptive schemes
///   replace it with [`set_noise`](Self::set_noise)); its steps are recorded
///   in [`last_step`](Self::last_step).
/// - Any other sensor, of any dimension `K`, is a [`Sensor`] that holds its
///   own `R` and record and is applied with
///   [`update_sensor`](Self::update_sensor), at whatever rate its data
///   arrives. A missing measurement (`None`) is a no-op.
///
/// Every method that changes the filter either succeeds with finite values
/// or returns an error and leaves the filter (and the sensor) exactly as it
/// was.
///
/// # Example
///
/// Odometry every step and an absolute fix every fifth step on one filter
/// (a 1-D random walk):
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, Sensor, SigmaFilter, Ukf};
/// struct Walk;
/// impl Manifold<1> for Walk {}
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// impl MeasurementModel<1, 1, 1> for Walk {
///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
/// }
/// let mut f = Ukf::<1, 1, 1, 3>::new(SVector::zeros(), SMatrix::identity(),
///     SMatrix::identity() * 0.01, SMatrix::identity() * 0.1, FilterOptions::default())?;
/// let mut fix = Sensor::<1, 1>::new(SMatrix::identity() * 0.001)?;
/// let u = SVector::<f64, 1>::zeros();
/// for k in 0..10 {
///     f.predict(&Walk, &u, 0.1)?;
///     f.update(&Walk, &SVector::<f64, 1>::new(1.0), &u)?;
///     let z = (k % 5 == 4).then(|| SVector::<f64, 1>::new(1.0));
///     f.update_sensor(&mut fix, &Walk, z.as_ref(), &u)?;
/// }
/// assert!((f.state()[0] - 1.0).abs() < 0.01);
/// assert!(fix.last_step().measured);
/// # Ok::<(), ukf_core::UkfError>(())
/// ```
///
/// # References
///
/// E. A. Wan, R. van der Merwe, "The unscented Kalman filter for nonlinear
/// estimation", AS-SPCC 2000 (eqs 12–18 of the paper are this algorithm).
pub trait SigmaFilter<const N: usize, const M: usize, const U: usize> {
    /// Prediction step (eqs 14–15) through the process model `f` over `dt`.
    ///
    /// # Errors
    ///
    /// NaN/∞ in `u` or `dt`, `dt ≤ 0`, a factorisation the Cholesky policy
    /// does not repair, or a non-finite output of `f`.
    fn predict<F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError>;

    /// Measurement update (eq 18) of the filter's own sensor, with an
    /// optional measurement (`None`: missing, the posterior is the prior)
    /// and an optional per-call `R` (the filter's own `R` is kept).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `z`, `u` or `r`; a non-SPD `r`; a factorisation the policy
    /// does not repair; a non-finite output of `h`.
    fn update_with<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, M, M>>,
    ) -> Result<&StepRecord<N, M>, UkfError>;

    /// Measurement update of the filter's own sensor with its own `R`.
    ///
    /// # Errors
    ///
    /// As [`update_with`](Self::update_with).
    fn update<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: &SVector<f64, M>,
        u: &SVector<f64, U>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.update_with(h, Some(z), u, None)
    }

    /// Measurement update from another sensor of dimension `K`, with the
    /// sensor's own `R`; the record goes into `sensor`. `z = None` (no data
    /// this step) leaves the estimate as it is.
    ///
    /// # Errors
    ///
    /// As [`update_with`](Self::update_with).
    fn update_sensor<'s, const K: usize, H: MeasurementModel<N, K, U> + ?Sized>(
        &mut self,
        sensor: &'s mut Sensor<N, K>,
        h: &H,
        z: Option<&SVector<f64, K>>,
        u: &SVector<f64, U>,
    ) -> Result<&'s StepRecord<N, K>, UkfError>;

    /// The sigma-point spread `Σ Wᶜ (h(𝒳ᵢ) ⊖ ȳ)(h(𝒳ᵢ) ⊖ ȳ)ᵀ` of any
    /// measurement model at the current estimate (`H P Hᵀ` by sigma points;
    /// after an update, the `H P⁺ Hᵀ` residual-based adaptation needs).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `u`, a factorisation the policy does not repair, a
    /// non-finite `h`.
    ///
    /// Takes `&mut self` because the run-time-sized filter computes it in its
    /// preallocated workspace; the estimate is not changed.
    fn measurement_spread<const K: usize, H: MeasurementModel<N, K, U> + ?Sized>(
        &mut self,
        h: &H,
        u: &SVector<f64, U>,
    ) -> Result<SMatrix<f64, K, K>, UkfError>;

    /// The state mean.
    fn state(&self) -> SVector<f64, N>;
    /// The state covariance.
    fn covariance(&self) -> SMatrix<f64, N, N>;
    /// The process noise `Q`.
    fn process_noise(&self) -> SMatrix<f64, N, N>;
    /// The own sensor's measurement noise `R`.
    fn measurement_noise(&self) -> SMatrix<f64, M, M>;
    /// The record of the most recent predict or own-sensor update.
    fn last_step(&self) -> &StepRecord<N, M>;

    /// Replace `Q`.
    ///
    /// # Errors
    ///
    /// Unless `q` is finite, symmetric and PSD; the filter is unchanged then.
    fn set_process_noise(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError>;

    /// Replace the own sensor's `R`.
    ///
    /// # Errors
    ///
    /// Unless `r` is finite, symmetric and positive definite.
    fn set_measurement_noise(&mut self, r: SMatrix<f64, M, M>) -> Result<(), UkfError>;

    /// Replace `Q` and `R` together: both are installed or neither is.
    ///
    /// # Errors
    ///
    /// The first rejection; the filter keeps its old noise.
    fn set_noise(&mut self, q: SMatrix<f64, N, N>, r: SMatrix<f64, M, M>) -> Result<(), UkfError> {
        let q0 = self.process_noise();
        self.set_process_noise(q)?;
        if let Err(e) = self.set_measurement_noise(r) {
            // Q0 was accepted before, so restoring it cannot fail.
            let _ = self.set_process_noise(q0);
            return Err(e);
        }
        Ok(())
    }

    /// Replace `Q` and `R` together with covariances checked beforehand
    /// ([`CheckedCovariance`]), as [`set_noise`](Self::set_noise) does but
    /// without testing them again: the static filters compute only what
    /// they keep beside the matrices, in the square-root and augmented
    /// forms the factor of `R` (which must be positive definite) and the
    /// square root of `Q`. The additive [`Ukf`](crate::Ukf) keeps neither:
    /// it factorises `R` only to refuse a singular one, and not at all when
    /// `R` is [definite](CheckedCovariance::is_definite) (a lift). This
    /// default re-checks them through [`set_noise`](Self::set_noise).
    ///
    /// # Errors
    ///
    /// [`UkfError::NotPositiveDefinite`] for a singular `R`, or a square
    /// root of `Q` that fails; the filter keeps its old noise.
    ///
    /// # Example
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{CheckedCovariance, FilterOptions, Quantity, SigmaFilter, Ukf};
    /// let mut f = Ukf::<2, 2, 1, 5>::new(
    ///     SVector::zeros(), SMatrix::identity(), SMatrix::identity() * 1e-3,
    ///     SMatrix::identity() * 1e-2, FilterOptions::default(),
    /// ).unwrap();
    /// let q = CheckedCovariance::lifted(&(SMatrix::identity() * 1e-4), 1e-9).unwrap();
    /// let r = CheckedCovariance::new(&(SMatrix::identity() * 0.1), Quantity::MeasurementNoise).unwrap();
    /// f.set_checked_noise(&q, &r).unwrap();
    /// assert_eq!(f.process_noise(), *q.matrix());
    /// assert_eq!(f.measurement_noise(), *r.matrix());
    /// ```
    fn set_checked_noise(
        &mut self,
        q: &CheckedCovariance<N>,
        r: &CheckedCovariance<M>,
    ) -> Result<(), UkfError> {
        self.set_noise(*q.matrix(), *r.matrix())
    }

    /// Overwrite the state and covariance (e.g. after a reset).
    ///
    /// # Errors
    ///
    /// Unless `x` is finite and `p` symmetric positive definite.
    fn set_state(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Result<(), UkfError>;

    /// NEES `(x ⊖ truth)ᵀ P⁻¹ (x ⊖ truth)` of the current estimate, through
    /// the state's residual hook (χ²_N under consistency).
    ///
    /// # Errors
    ///
    /// NaN/∞ in `truth`, or a non-PD `P`.
    fn nees(&self, truth: &SVector<f64, N>) -> Result<f64, UkfError>;
}

/// A sensor of dimension `K` fused into a [`SigmaFilter`] besides its own:
/// its noise `R`, the factor of `R` (kept so the square-root form never
/// refactorises it), and the record of its last update (two records, as in
/// the filters: an update fills the other one and makes it current only on
/// success, so a failed update leaves the last record as it was).
///
/// # Example
///
/// ```
/// use nalgebra::SMatrix;
/// let s = ukf_core::Sensor::<6, 2>::new(SMatrix::identity() * 0.01).unwrap();
/// assert!(!s.last_step().measured);
/// assert!(ukf_core::Sensor::<6, 2>::new(-SMatrix::identity()).is_err());
/// ```
///
/// # References
///
/// T. Moore, D. Stouch, "A generalized extended Kalman filter implementation
/// for the Robot Operating System", IAS-13, 2014 (robot_localization's one
/// filter, many sensors, each at its own rate).
#[derive(Clone, Copy, Debug)]
pub struct Sensor<const N: usize, const K: usize> {
    pub(crate) r: SMatrix<f64, K, K>,
    pub(crate) r_sqrt: SMatrix<f64, K, K>,
    pub(crate) records: Records<N, K>,
}

impl<const N: usize, const K: usize> Sensor<N, K> {
    /// A sensor with noise covariance `r`.
    ///
    /// # Errors
    ///
    /// Unless `r` is finite, symmetric and positive definite.
    pub fn new(r: SMatrix<f64, K, K>) -> Result<Self, UkfError> {
        let r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        Ok(Self {
            r,
            r_sqrt,
            records: Records::new(SVector::zeros(), SMatrix::zeros()),
        })
    }
    /// The noise covariance `R`.
    pub fn noise(&self) -> &SMatrix<f64, K, K> {
        &self.r
    }
    /// Replace `R`.
    ///
    /// # Errors
    ///
    /// Unless `r` is finite, symmetric and positive definite; the sensor is
    /// unchanged then.
    pub fn set_noise(&mut self, r: SMatrix<f64, K, K>) -> Result<(), UkfError> {
        self.r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        self.r = r;
        Ok(())
    }
    /// The record of this sensor's last update.
    pub fn last_step(&self) -> &StepRecord<N, K> {
        self.records.current()
    }
}

/// What every static filter keeps besides its covariance: the state hooks,
/// the mean, the options and weights, and the propagated points of the last
/// prediction (for [`SigmaRedraw::Reuse`]).
#[derive(Clone, Debug)]
pub(crate) struct Base<const N: usize, const S: usize, X> {
    pub(crate) space: X,
    pub(crate) x: SVector<f64, N>,
    pub(crate) options: FilterOptions,
    pub(crate) weights: SigmaWeights<S>,
    pub(crate) propagated: SMatrix<f64, N, S>,
    /// Whether `propagated` belongs to the current prior.
    pub(crate) fresh: bool,
}

impl<const N: usize, const S: usize, X: Manifold<N>> Base<N, S, X> {
    /// Validate the mean and the options and compute the weights for a
    /// sigma-point dimension `dim` (`N`, or `N + W + V` when augmented).
    pub(crate) fn new(
        space: X,
        x0: SVector<f64, N>,
        options: FilterOptions,
        dim: usize,
    ) -> Result<Self, UkfError> {
        check_finite(&x0, Quantity::State)?;
        options.cholesky.validate()?;
        let weights = options.family.weights::<S>(dim)?;
        Ok(Self {
            space,
            x: x0,
            options,
            weights,
            propagated: SMatrix::zeros(),
            fresh: false,
        })
    }

    /// Whether the update may reuse the propagated points.
    pub(crate) fn reuse(&self) -> bool {
        self.fresh && self.options.redraw == SigmaRedraw::Reuse
    }

    /// Install a prior mean and, for [`SigmaRedraw::Reuse`], its points
    /// (swapped in from `prop`, which receives the stale ones).
    pub(crate) fn install_prior(&mut self, xm: SVector<f64, N>, prop: &mut SMatrix<f64, N, S>) {
        self.x = xm;
        if self.options.redraw == SigmaRedraw::Reuse {
            core::mem::swap(&mut self.propagated, prop);
        }
        self.fresh = true;
    }

    /// NEES against `truth` for covariance `p`.
    pub(crate) fn nees(
        &self,
        p: &SMatrix<f64, N, N>,
        truth: &SVector<f64, N>,
    ) -> Result<f64, UkfError> {
        check_finite(truth, Quantity::State)?;
        nees(&self.space.residual(&self.x, truth), p)
    }
}

/// The point buffers of one step, kept with the filter so that no step
/// zeroes or moves them: the drawn points, the propagated ones and their
/// deviations. Nothing in them outlives the step that writes them (the
/// points a reuse-update needs are swapped into `Base::propagated`).
#[derive(Clone, Debug)]
pub(crate) struct Work<const N: usize, const S: usize> {
    pub(crate) pts: SMatrix<f64, N, S>,
    pub(crate) prop: SMatrix<f64, N, S>,
    pub(crate) dev: SMatrix<f64, N, S>,
}

impl<const N: usize, const S: usize> Work<N, S> {
    pub(crate) fn new() -> Self {
        Self {
            pts: SMatrix::zeros(),
            prop: SMatrix::zeros(),
            dev: SMatrix::zeros(),
        }
    }
}

/// The additive-noise correction of eq 18 on the points `pts` (drawn from
/// `(x, p)` or propagated) with their deviations `dx = pts ⊖ x`: `h` at
/// every point, then the shared [`correct`](crate::correct::correct) with
/// the sensor's `R` added to `P_yy` (with `drawn`, points drawn afresh from
/// `(x, p)`, a model's leading selected rows go in closed form:
/// [`correct_leading`](crate::correct::correct_leading)); fills `up.rec`
/// on success.
pub(crate) fn additive_update<
    const N: usize,
    const K: usize,
    const U: usize,
    const M: usize,
    const S: usize,
    X,
    H,
>(
    base: &Base<N, S, X>,
    p: &SMatrix<f64, N, N>,
    pts: &SMatrix<f64, N, S>,
    dx: &SMatrix<f64, N, S>,
    (repair, drawn): (Repair, bool),
    r: &SMatrix<f64, K, K>,
    up: &mut Update<'_, N, K, U, M, H>,
) -> Result<(), UkfError>
where
    X: Manifold<N>,
    H: MeasurementModel<N, K, U> + ?Sized,
{
    let (h, u) = (up.h, up.u);
    let mut ys = SMatrix::<f64, K, S>::zeros();
    crate::transform::measure_points(pts, &base.weights, h, u, &mut ys)?;
    if drawn && !H::SELECTS_LEADING.is_empty() {
        crate::correct::correct_leading(
            &base.space,
            h,
            &base.x,
            p,
            dx,
            &mut ys,
            &base.weights,
            (up.z, r),
            base.options.factoring(),
            u,
            up.rec,
        )?;
    } else {
        crate::correct::correct(
            &base.space,
            h,
            &base.x,
            p,
            dx,
            &mut ys,
            &base.weights,
            up.z,
            r,
            base.options.factoring(),
            |x| h.measure(x, u),
            up.rec,
        )?;
    }
    up.finish(*r, repair);
    Ok(())
}

/// What a kernel's prediction hands the records: `x⁻`, `P⁻`, the `Q` to
/// record, and the repair of `P`.
pub(crate) type Prior<const N: usize> = (
    SVector<f64, N>,
    SMatrix<f64, N, N>,
    SMatrix<f64, N, N>,
    Repair,
);

/// Validate a prediction's input and time step.
pub(crate) fn check_predict<const U: usize>(u: &SVector<f64, U>, dt: f64) -> Result<(), UkfError> {
    check_dt(dt)?;
    check_finite(u, Quantity::Input)
}

/// Validate an update's input and measurement; `None` is a missing one.
pub(crate) fn check_update<'z, const U: usize, const K: usize>(
    u: &SVector<f64, U>,
    z: Option<&'z SVector<f64, K>>,
) -> Result<Option<&'z SVector<f64, K>>, UkfError> {
    check_finite(u, Quantity::Input)?;
    if let Some(z) = z {
        check_finite(z, Quantity::Measurement)?;
    }
    Ok(z)
}

/// The noise of an own-sensor update: a validated per-call `r` with its
/// factor, or the filter's own `R` with the factor it keeps (none in the
/// additive form, which reads only `R`).
pub(crate) fn pick_noise<const K: usize>(
    r: Option<&SMatrix<f64, K, K>>,
    own: (&SMatrix<f64, K, K>, Option<&SMatrix<f64, K, K>>),
) -> Result<(SMatrix<f64, K, K>, Option<SMatrix<f64, K, K>>), UkfError> {
    match r {
        Some(r) => Ok((*r, Some(check_spd(r, Quantity::MeasurementNoise)?))),
        None => Ok((*own.0, own.1.copied())),
    }
}

/// The factor `r_sqrt` of `r` an update was given, or, where it was given
/// none, `r`'s factor formed into `slot`.
pub(crate) fn factor_or_form<'a, const K: usize>(
    r: &SMatrix<f64, K, K>,
    r_sqrt: Option<&'a SMatrix<f64, K, K>>,
    slot: &'a mut Option<SMatrix<f64, K, K>>,
) -> Result<&'a SMatrix<f64, K, K>, UkfError> {
    match r_sqrt {
        Some(f) => Ok(f),
        None => Ok(slot.insert(check_spd(r, Quantity::MeasurementNoise)?)),
    }
}

/// Write a prediction's `x⁻`, `P⁻` (as prior and posterior) and `Q` into
/// the pending record `rec` (for kernels that form them as values);
/// [`commit_prior`] finishes it.
pub(crate) fn fill_prior<const N: usize, const M: usize>(
    rec: &mut StepRecord<N, M>,
    (xm, pm, q, repair): Prior<N>,
) -> Repair {
    rec.prior_mean = xm;
    rec.prior_cov = pm;
    rec.posterior_cov = pm;
    rec.process_noise = q;
    repair
}

/// Commit the pending record of a prediction whose kernel wrote its
/// `prior_mean`, `prior_cov`, `process_noise` and, equal to `prior_cov`,
/// `posterior_cov` (each kernel writes the covariance where it forms it,
/// so the record is not copied into itself): the posterior is the prior,
/// nothing was measured.
pub(crate) fn commit_prior<const N: usize, const M: usize>(
    records: &mut Records<N, M>,
    repair: Repair,
) -> &StepRecord<N, M> {
    let rec = records.pending();
    debug_assert_eq!(rec.posterior_cov, rec.prior_cov);
    rec.posterior_mean = rec.prior_mean;
    rec.predict_repair = repair;
    rec.update_repair = Repair::None;
    rec.measured = false;
    records.commit()
}

/// One measurement update as the kernels of the static filters receive it:
/// the model and data, the sensor's noise and its factor (`None` from a
/// filter that keeps none), the prediction's record (for its `Q` and
/// repair) and the record to fill.
pub(crate) struct Update<
    'a,
    const N: usize,
    const K: usize,
    const U: usize,
    const M: usize,
    H: ?Sized,
> {
    pub(crate) h: &'a H,
    pub(crate) z: &'a SVector<f64, K>,
    pub(crate) u: &'a SVector<f64, U>,
    pub(crate) r: &'a SMatrix<f64, K, K>,
    pub(crate) r_sqrt: Option<&'a SMatrix<f64, K, K>>,
    pub(crate) prior: &'a StepRecord<N, M>,
    pub(crate) rec: &'a mut StepRecord<N, K>,
}

impl<const N: usize, const K: usize, const U: usize, const M: usize, H: ?Sized>
    Update<'_, N, K, U, M, H>
{
    /// Finish the filled record: the noise used, the prediction's `Q` and
    /// repair, and the update's repairs.
    pub(crate) fn finish(&mut self, r: SMatrix<f64, K, K>, repair: Repair) {
        let rec = &mut *self.rec;
        rec.measurement_noise = r;
        rec.process_noise = self.prior.process_noise;
        rec.predict_repair = self.prior.predict_repair;
        rec.update_repair = repair.or(rec.update_repair);
    }
}

/// The constructors and option accessors of a static additive-noise filter
/// `$ty { k: $kern, records }`, whose kernel has
/// `build(space, x0, p0, q, r, options)`.
macro_rules! impl_constructors {
    ($ty:ident, $kern:ident) => {
        impl<const N: usize, const M: usize, const U: usize, const S: usize>
            $ty<N, M, U, S, $crate::Euclidean>
        {
            /// Create a filter on a Euclidean state at `x0 ~ N(x0, p0)` with
            /// noise covariances `q`, `r` (eq 12).
            ///
            /// # Errors
            ///
            /// As [`with_space`](Self::with_space).
            pub fn new(
                x0: nalgebra::SVector<f64, N>,
                p0: nalgebra::SMatrix<f64, N, N>,
                q: nalgebra::SMatrix<f64, N, N>,
                r: nalgebra::SMatrix<f64, M, M>,
                options: $crate::FilterOptions,
            ) -> Result<Self, $crate::UkfError> {
                Self::with_space($crate::Euclidean, x0, p0, q, r, options)
            }
        }

        impl<const N: usize, const M: usize, const U: usize, const S: usize, X: $crate::Manifold<N>>
            $ty<N, M, U, S, X>
        {
            /// Create a filter whose state hooks are `space` (e.g. one that
            /// wraps a heading), at `x0 ~ N(x0, p0)` with noise covariances
            /// `q`, `r`.
            ///
            /// # Errors
            ///
            /// - [`UkfError::NonFinite`](crate::UkfError::NonFinite) for NaN/∞ anywhere;
            /// - [`UkfError::NotSymmetric`](crate::UkfError::NotSymmetric) /
            ///   [`UkfError::NotPositiveDefinite`](crate::UkfError::NotPositiveDefinite)
            ///   unless `p0` and `r` are symmetric positive definite and `q`
            ///   symmetric PSD;
            /// - sigma-family and policy errors from
            ///   [`SigmaFamily::weights`](crate::SigmaFamily::weights) and
            ///   [`CholeskyPolicy::validate`](crate::CholeskyPolicy::validate).
            pub fn with_space(
                space: X,
                x0: nalgebra::SVector<f64, N>,
                p0: nalgebra::SMatrix<f64, N, N>,
                q: nalgebra::SMatrix<f64, N, N>,
                r: nalgebra::SMatrix<f64, M, M>,
                options: $crate::FilterOptions,
            ) -> Result<Self, $crate::UkfError> {
                Ok(Self {
                    k: $kern::build(space, x0, p0, q, r, options)?,
                    records: $crate::record::Records::new(x0, p0),
                })
            }

            /// Options in force.
            pub fn options(&self) -> &$crate::FilterOptions {
                &self.k.base.options
            }
            /// Sigma-point weights in use.
            pub fn weights(&self) -> &$crate::SigmaWeights<S> {
                &self.k.base.weights
            }
            /// The state space (hooks) of this filter.
            pub fn space(&self) -> &X {
                &self.k.base.space
            }
        }
    };
}
pub(crate) use impl_constructors;

/// The [`SigmaFilter`] implementation of a static filter whose fields are a
/// kernel `k` (state, covariance, noise) and the records `records`. The
/// kernel supplies `predict_into`, `correct` (and, for `kernel` own updates,
/// `correct_own`), `skip`, `current_points`, `cov`, `set_cov` and `set_q`; this one
/// body turns them into the trait for every static filter. The second
/// argument names the form: `additive` (`R` added to `P_yy`, no factor of
/// `R` kept), `factored` (the same, with the factor `r_sqrt` kept beside
/// `R`) or `kernel` (the kernel's own update, the factor kept).
macro_rules! impl_sigma_filter {
    // The kernel's own path (the augmented filter: the noise in the points).
    (@own kernel, $self:ident, $h:ident, $z:ident, $u:ident, $r:ident, $prior:ident, $rec:ident) => {
        $self.k.correct_own($h, $z, $u, $r, $prior, $rec)
    };
    // The own sensor's noise (or a per-call one) added to `P_yy`.
    (@own $any:ident, $self:ident, $h:ident, $z:ident, $u:ident, $r:ident, $prior:ident, $rec:ident) => {{
        let own = (&$self.k.r, $crate::filter::impl_sigma_filter!(@factor $any, $self));
        let (r, r_sqrt) = $crate::filter::pick_noise($r, own)?;
        $self.k.correct($crate::filter::Update {
            h: $h, z: $z, u: $u, r: &r, r_sqrt: r_sqrt.as_ref(), prior: $prior, rec: $rec,
        })
    }};
    // The factor of `R` the filter keeps: none in the additive form.
    (@factor additive, $self:ident) => {
        None
    };
    (@factor $any:ident, $self:ident) => {
        Some(&$self.k.r_sqrt)
    };
    // Keep the factor of `R` beside it: not in the additive form, which
    // reads only `R`.
    (@keep additive, $self:ident, $r_sqrt:ident) => {
        let _ = $r_sqrt;
    };
    (@keep $any:ident, $self:ident, $r_sqrt:ident) => {
        $self.k.r_sqrt = $r_sqrt;
    };
    // The factor of a checked `R` (the only test left), or `None` where the
    // form keeps no factor and the lift has proven `R` definite.
    (@checked_factor additive, $r:ident) => {
        if $r.is_definite() {
            Ok(None)
        } else {
            $crate::chol::spd_factor($r.matrix(), $crate::Quantity::MeasurementNoise).map(Some)
        }
    };
    (@checked_factor $any:ident, $r:ident) => {
        $crate::chol::spd_factor($r.matrix(), $crate::Quantity::MeasurementNoise).map(Some)
    };
    ($ty:ty, $own:ident, [$($g:tt)*]) => {
        impl<$($g)*> $crate::SigmaFilter<N, M, U> for $ty {
            fn predict<F: $crate::ProcessModel<N, U> + ?Sized>(
                &mut self,
                f: &F,
                u: &nalgebra::SVector<f64, U>,
                dt: f64,
            ) -> Result<&$crate::StepRecord<N, M>, $crate::UkfError> {
                $crate::filter::check_predict(u, dt)?;
                let repair = self.k.predict_into(f, u, dt, self.records.pending())?;
                Ok($crate::filter::commit_prior(&mut self.records, repair))
            }

            fn update_with<H: $crate::MeasurementModel<N, M, U> + ?Sized>(
                &mut self,
                h: &H,
                z: Option<&nalgebra::SVector<f64, M>>,
                u: &nalgebra::SVector<f64, U>,
                r: Option<&nalgebra::SMatrix<f64, M, M>>,
            ) -> Result<&$crate::StepRecord<N, M>, $crate::UkfError> {
                let Some(z) = $crate::filter::check_update(u, z)? else {
                    let (x, p) = self.k.skip();
                    return Ok(self.records.skip(x, p));
                };
                let (prior, rec) = self.records.split();
                $crate::filter::impl_sigma_filter!(@own $own, self, h, z, u, r, prior, rec)?;
                Ok(self.records.commit())
            }

            fn update_sensor<'s, const K: usize, H: $crate::MeasurementModel<N, K, U> + ?Sized>(
                &mut self,
                sensor: &'s mut $crate::Sensor<N, K>,
                h: &H,
                z: Option<&nalgebra::SVector<f64, K>>,
                u: &nalgebra::SVector<f64, U>,
            ) -> Result<&'s $crate::StepRecord<N, K>, $crate::UkfError> {
                let Some(z) = $crate::filter::check_update(u, z)? else {
                    let (x, p) = self.k.skip();
                    return Ok(sensor.records.skip_after(x, p, self.records.current()));
                };
                let $crate::Sensor { r, r_sqrt, records } = sensor;
                self.k.correct($crate::filter::Update {
                    h, z, u, r, r_sqrt: Some(r_sqrt), prior: self.records.current(), rec: records.pending(),
                })?;
                Ok(records.commit())
            }

            fn measurement_spread<const K: usize, H: $crate::MeasurementModel<N, K, U> + ?Sized>(
                &mut self,
                h: &H,
                u: &nalgebra::SVector<f64, U>,
            ) -> Result<nalgebra::SMatrix<f64, K, K>, $crate::UkfError> {
                $crate::finite::check_finite(u, $crate::Quantity::Input)?;
                let pts = self.k.current_points()?;
                $crate::transform::spread_of(&pts, &self.k.base.weights, h, u)
            }

            fn state(&self) -> nalgebra::SVector<f64, N> {
                self.k.base.x
            }
            fn covariance(&self) -> nalgebra::SMatrix<f64, N, N> {
                self.k.cov()
            }
            fn process_noise(&self) -> nalgebra::SMatrix<f64, N, N> {
                self.k.q
            }
            fn measurement_noise(&self) -> nalgebra::SMatrix<f64, M, M> {
                self.k.r
            }
            fn last_step(&self) -> &$crate::StepRecord<N, M> {
                self.records.current()
            }
            fn set_process_noise(
                &mut self,
                q: nalgebra::SMatrix<f64, N, N>,
            ) -> Result<(), $crate::UkfError> {
                self.k.set_q(q)
            }
            fn set_measurement_noise(
                &mut self,
                r: nalgebra::SMatrix<f64, M, M>,
            ) -> Result<(), $crate::UkfError> {
                let r_sqrt = $crate::chol::check_spd(&r, $crate::Quantity::MeasurementNoise)?;
                $crate::filter::impl_sigma_filter!(@keep $own, self, r_sqrt);
                self.k.r = r;
                Ok(())
            }
            fn set_noise(
                &mut self,
                q: nalgebra::SMatrix<f64, N, N>,
                r: nalgebra::SMatrix<f64, M, M>,
            ) -> Result<(), $crate::UkfError> {
                // The trait's contract (both or neither, Q's error first)
                // with R checked before Q is touched, so a valid pair (every
                // adaptation step) keeps no copy of the old Q.
                match $crate::chol::check_spd(&r, $crate::Quantity::MeasurementNoise) {
                    Ok(r_sqrt) => {
                        self.k.set_q(q)?;
                        $crate::filter::impl_sigma_filter!(@keep $own, self, r_sqrt);
                        self.k.r = r;
                        Ok(())
                    }
                    Err(e) => {
                        let q0 = self.k.q;
                        self.k.set_q(q)?;
                        // Q0 was accepted before, so restoring it cannot fail.
                        let _ = self.k.set_q(q0);
                        Err(e)
                    }
                }
            }

            fn set_checked_noise(
                &mut self,
                q: &$crate::CheckedCovariance<N>,
                r: &$crate::CheckedCovariance<M>,
            ) -> Result<(), $crate::UkfError> {
                // As `set_noise`, with R's factor the only test left.
                let factor: Result<Option<nalgebra::SMatrix<f64, M, M>>, $crate::UkfError> =
                    $crate::filter::impl_sigma_filter!(@checked_factor $own, r);
                match factor {
                    Ok(r_sqrt) => {
                        self.k.set_checked_q(q)?;
                        if let Some(r_sqrt) = r_sqrt {
                            $crate::filter::impl_sigma_filter!(@keep $own, self, r_sqrt);
                        }
                        self.k.r = *r.matrix();
                        Ok(())
                    }
                    Err(e) => {
                        let q0 = self.k.q;
                        self.k.set_checked_q(q)?;
                        let _ = self.k.set_q(q0);
                        Err(e)
                    }
                }
            }
            fn set_state(
                &mut self,
                x: nalgebra::SVector<f64, N>,
                p: nalgebra::SMatrix<f64, N, N>,
            ) -> Result<(), $crate::UkfError> {
                $crate::finite::check_finite(&x, $crate::Quantity::State)?;
                let l = $crate::chol::check_spd(&p, $crate::Quantity::StateCovariance)?;
                self.k.set_cov(p, l);
                self.k.base.x = x;
                self.k.base.fresh = false;
                Ok(())
            }
            fn nees(&self, truth: &nalgebra::SVector<f64, N>) -> Result<f64, $crate::UkfError> {
                self.k.base.nees(&self.k.cov(), truth)
            }
        }
    };
}
pub(crate) use impl_sigma_filter;
