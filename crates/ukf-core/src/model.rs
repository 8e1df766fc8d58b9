//! The traits a user implements: process and measurement models, and the
//! [`Manifold`] hooks (residual, addition, weighted mean) they carry.

use nalgebra::{SMatrix, SVector};

use crate::math;

/// Hooks that tell the filter how to subtract, add and average vectors of
/// dimension `D`.
///
/// Every method has the linear (Euclidean) default, so `impl Manifold<D> for
/// MyModel {}` is all a model on a vector space needs. Override them for
/// states or measurements with angles (see [`wrap_angle`],
/// [`mean_with_angles`], [`residual_with_angles`]); this mirrors FilterPy's
/// `residual_x`, `residual_z`, `x_mean_fn` and `z_mean_fn`.
///
/// # Example
///
/// A planar pose `[x, y, θ]` whose heading wraps:
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{Manifold, mean_with_angles, residual_with_angles};
///
/// struct Pose;
/// impl Manifold<3> for Pose {
///     fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
///         residual_with_angles(a, b, &[2])
///     }
///     fn mean<const S: usize>(
///         &self,
///         points: &SMatrix<f64, 3, S>,
///         weights: &SVector<f64, S>,
///         count: usize,
///     ) -> SVector<f64, 3> {
///         mean_with_angles(points, weights, count, &[2])
///     }
/// }
/// let a = SVector::<f64, 3>::new(0.0, 0.0, 3.1);
/// let b = SVector::<f64, 3>::new(0.0, 0.0, -3.1);
/// let d = Pose.residual(&a, &b);
/// assert!((d[2] - (6.2 - 2.0 * core::f64::consts::PI)).abs() < 1e-12);
/// ```
pub trait Manifold<const D: usize> {
    /// Whether all three hooks are the linear defaults (`a − b`, `x + dx`,
    /// `Σ wᵢ pᵢ`): a compile-time fact the filters branch on, so a space
    /// without angles pays nothing for the hooks. With `true`, the deviations
    /// run as plain slice arithmetic, and the redraw update takes the
    /// deviations of freshly drawn points as the offsets `±γ Lₖ` themselves
    /// instead of recomputing `(x + γ Lₖ) − x` (equal up to one rounding).
    ///
    /// Default `false`, which is always correct. Set it to `true` only if
    /// none of the three methods is overridden; [`Euclidean`](crate::Euclidean)
    /// does.
    ///
    /// ```
    /// use ukf_core::{Euclidean, Manifold};
    /// struct Plain;
    /// impl Manifold<2> for Plain {}
    /// assert!(<Euclidean as Manifold<2>>::LINEAR && !<Plain as Manifold<2>>::LINEAR);
    /// ```
    const LINEAR: bool = false;

    /// `a ⊖ b`: the difference of two points. Default `a - b`.
    fn residual(&self, a: &SVector<f64, D>, b: &SVector<f64, D>) -> SVector<f64, D> {
        a - b
    }

    /// `x ⊕ dx`: move a point by a tangent vector. Default `x + dx`.
    fn add(&self, x: &SVector<f64, D>, dx: &SVector<f64, D>) -> SVector<f64, D> {
        x + dx
    }

    /// Weighted mean of the first `count` columns of `points` with weights
    /// `weights` (which sum to 1 but may be zero or negative).
    /// Default `Σ wᵢ pᵢ`.
    fn mean<const S: usize>(
        &self,
        points: &SMatrix<f64, D, S>,
        weights: &SVector<f64, S>,
        count: usize,
    ) -> SVector<f64, D> {
        linear_mean(points, weights, count)
    }
}

/// A process model `x_{k+1} = f(x_k, u_k, dt)` (eq 11 without its additive
/// noise `w_k`).
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_core::ProcessModel;
///
/// /// Constant velocity in 1-D: state [position, velocity].
/// struct ConstVel;
/// impl ProcessModel<2, 1> for ConstVel {
///     fn transition(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 2> {
///         SVector::<f64, 2>::new(x[0] + dt * x[1], x[1] + dt * u[0])
///     }
/// }
/// let x = ConstVel.transition(&SVector::<f64, 2>::new(0.0, 1.0), &SVector::<f64, 1>::new(0.5), 0.1);
/// assert!((x[0] - 0.1).abs() < 1e-15 && (x[1] - 1.05).abs() < 1e-15);
/// ```
///
/// The state's hooks (residual, addition, mean) belong to the filter (its
/// `X: Manifold<N>` parameter), not to the process model, because the
/// update step needs them too.
pub trait ProcessModel<const N: usize, const U: usize> {
    /// Propagate one state over `dt` with input `u` held constant.
    fn transition(&self, x: &SVector<f64, N>, u: &SVector<f64, U>, dt: f64) -> SVector<f64, N>;

    /// Propagate the first `count` columns of `points` (eq 14's `𝒳ᵢ`) into
    /// the same columns of `out`: column `i` becomes
    /// `transition(column i, u, dt)`. The filters propagate their sigma
    /// points through this, once per prediction, so a model can share work
    /// between the points. The default calls
    /// [`transition`](Self::transition) per column. An override must give
    /// every column exactly the bits `transition` gives it; columns past
    /// `count` are not read and need not be written.
    ///
    /// # Example
    ///
    /// A model that takes `cos θ` once for the points that share the first
    /// point's heading (in a lower-triangular factor, the points of the
    /// columns after θ's do):
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::ProcessModel;
    ///
    /// struct Forward;
    /// impl Forward {
    ///     fn step(x: &SVector<f64, 2>, cos: f64, dt: f64) -> SVector<f64, 2> {
    ///         SVector::<f64, 2>::new(x[0] + dt * cos, x[1])
    ///     }
    /// }
    /// impl ProcessModel<2, 1> for Forward {
    ///     fn transition(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 2> {
    ///         Self::step(x, x[1].cos(), dt)
    ///     }
    ///     fn transition_columns<const S: usize>(
    ///         &self,
    ///         points: &SMatrix<f64, 2, S>,
    ///         count: usize,
    ///         _u: &SVector<f64, 1>,
    ///         dt: f64,
    ///         out: &mut SMatrix<f64, 2, S>,
    ///     ) {
    ///         let first = points[(1, 0)];
    ///         let cos_first = first.cos();
    ///         for i in 0..count.min(S) {
    ///             let x = points.column(i).into_owned();
    ///             let cos = if x[1].to_bits() == first.to_bits() { cos_first } else { x[1].cos() };
    ///             out.set_column(i, &Self::step(&x, cos, dt));
    ///         }
    ///     }
    /// }
    /// let pts = SMatrix::<f64, 2, 3>::new(0.0, 1.0, 2.0, 0.5, 0.5, 0.7);
    /// let (mut a, u) = (SMatrix::<f64, 2, 3>::zeros(), SVector::<f64, 1>::zeros());
    /// Forward.transition_columns(&pts, 3, &u, 0.1, &mut a);
    /// for i in 0..3 {
    ///     assert_eq!(a.column(i), Forward.transition(&pts.column(i).into_owned(), &u, 0.1));
    /// }
    /// ```
    ///
    /// # References
    ///
    /// Julier & Uhlmann (2004), "Unscented filtering and nonlinear
    /// estimation": the sigma points are propagated independently, so any
    /// order or sharing that keeps each point's value is the same transform.
    #[inline(always)]
    fn transition_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, N, S>,
        count: usize,
        u: &SVector<f64, U>,
        dt: f64,
        out: &mut SMatrix<f64, N, S>,
    ) {
        crate::columns::map_columns(points, count, |x| self.transition(x, u, dt), out);
    }
}

/// A measurement model `z_k = h(x_k, u_k)` (eq 11 without its additive noise
/// `v_k`). The input is passed because the paper's "observed output" is the
/// velocity `[ẋ, ẏ, θ̇]`, which depends on the commanded wheel speeds.
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_core::{Manifold, MeasurementModel};
///
/// struct Position;
/// impl Manifold<1> for Position {}
/// impl MeasurementModel<2, 1, 1> for Position {
///     fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
///         SVector::<f64, 1>::new(x[0])
///     }
/// }
/// let z = Position.measure(&SVector::<f64, 2>::new(3.0, 1.0), &SVector::<f64, 1>::zeros());
/// assert_eq!(z[0], 3.0);
/// ```
pub trait MeasurementModel<const N: usize, const M: usize, const U: usize>: Manifold<M> {
    /// `Some(rows)` when `h` selects state components, whatever `u`:
    /// `h(x, u) = [x[rows[0]], …, x[rows[M − 1]]]` exactly (a pose, a
    /// position, a heading). [`Ukf`](crate::Ukf)'s update from points drawn
    /// afresh (every update under [`SigmaRedraw::Redraw`](crate::SigmaRedraw),
    /// the default) then takes eq 18's moments in closed form, the values its
    /// sigma points give in exact arithmetic: `ŷ = h(x⁻)`,
    /// `P_xy = P⁻[:, rows]` and `Σ Wᶜ (𝒴ᵢ − ŷ)(𝒴ᵢ − ŷ)ᵀ = P⁻[rows, rows]`,
    /// with no factor of `P⁻`, no points and no `h` at them. The results
    /// agree with the sigma-point update to rounding (1e-12 in the crate's
    /// tests), not bit for bit. The default `None` keeps the points.
    /// Without the factor, an indefinite `P⁻` (possible with a negative
    /// centre weight) is not repaired by the update; the next prediction's
    /// draw applies the Cholesky policy to the posterior.
    ///
    /// A row outside the state is a compile-time error where the filter's
    /// update is instantiated. The square-root and augmented filters, and an
    /// update on [`SigmaRedraw::Reuse`](crate::SigmaRedraw)'s propagated
    /// points, use the points whatever this says. The measurement space's
    /// hooks still apply: the innovation is `z ⊖ ŷ`.
    ///
    /// # Example
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter, Ukf};
    ///
    /// struct Position;
    /// impl Manifold<1> for Position {}
    /// impl MeasurementModel<2, 1, 1> for Position {
    ///     const SELECTS: Option<[usize; 1]> = Some([0]);
    ///     fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
    ///         SVector::<f64, 1>::new(x[0])
    ///     }
    /// }
    /// struct Still;
    /// impl ProcessModel<2, 1> for Still {
    ///     fn transition(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 2> { *x }
    /// }
    /// let mut f = Ukf::<2, 1, 1, 5>::new(SVector::zeros(), SMatrix::identity(), SMatrix::identity() * 0.1,
    ///     SMatrix::identity(), FilterOptions::default()).unwrap();
    /// let u = SVector::<f64, 1>::zeros();
    /// f.predict(&Still, &u, 0.1).unwrap();
    /// let rec = f.update(&Position, &SVector::<f64, 1>::new(2.2), &u).unwrap();
    /// // The Kalman gain of a scalar position fix: 1.1 / (1.1 + 1).
    /// assert!((rec.gain[(0, 0)] - 1.1 / 2.1).abs() < 1e-15);
    /// assert!((rec.posterior_mean[0] - 2.2 * 1.1 / 2.1).abs() < 1e-15);
    /// ```
    ///
    /// A row past the state does not compile:
    ///
    /// ```compile_fail
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{FilterOptions, Manifold, MeasurementModel, SigmaFilter, Ukf};
    ///
    /// struct Beyond;
    /// impl Manifold<1> for Beyond {}
    /// impl MeasurementModel<2, 1, 1> for Beyond {
    ///     const SELECTS: Option<[usize; 1]> = Some([2]);
    ///     fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
    ///         SVector::<f64, 1>::new(x[1])
    ///     }
    /// }
    /// let mut f = Ukf::<2, 1, 1, 5>::new(SVector::zeros(), SMatrix::identity(), SMatrix::identity(),
    ///     SMatrix::identity(), FilterOptions::default()).unwrap();
    /// let u = SVector::<f64, 1>::zeros();
    /// f.update(&Beyond, &SVector::<f64, 1>::zeros(), &u).unwrap();
    /// ```
    ///
    /// # References
    ///
    /// Wan & van der Merwe (2000), the UKF's measurement update (the paper's
    /// eq 18); for a linear `h` it is the Kalman filter's (Kalman 1960).
    const SELECTS: Option<[usize; M]> = None;

    /// The rows `h` begins with that select state components, when its
    /// other rows do not: `h(x, u)[k] = x[SELECTS_LEADING[k]]` exactly for
    /// `k < SELECTS_LEADING.len()`, whatever `u` (a pose fix measured beside
    /// velocities). [`Ukf`](crate::Ukf)'s update from points drawn afresh
    /// then takes the moments of those rows in closed form, as
    /// [`SELECTS`](Self::SELECTS) does for every row: `ŷ[k] = x⁻[rₖ]`,
    /// `P_xy[:, k] = P⁻[:, rₖ]`, the spread between two leading rows
    /// `P⁻[rₖ, rₗ]`, and between a leading row `k` and any other row `j`
    /// `P_xy[rₖ, j]` (the other rows' cross covariance, which the points
    /// give). Only the other rows' products run over the points. The results
    /// agree with the sigma-point update to rounding (1e-12 in the crate's
    /// tests). The default, no rows, keeps the points for every row; with
    /// [`SELECTS`](Self::SELECTS) given, it is the one that applies.
    ///
    /// More rows than `h` has, or a row outside the state, is a compile-time
    /// error where the filter's update is instantiated. As for `SELECTS`,
    /// the square-root and augmented filters and an update on
    /// [`SigmaRedraw::Reuse`](crate::SigmaRedraw)'s propagated points use the
    /// points whatever this says.
    ///
    /// # Example
    ///
    /// A position fix beside a range: the position rows in closed form, the
    /// range through the points.
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter, Ukf};
    ///
    /// struct FixAndRange;
    /// impl Manifold<3> for FixAndRange {}
    /// impl MeasurementModel<2, 3, 1> for FixAndRange {
    ///     const SELECTS_LEADING: &'static [usize] = &[0, 1];
    ///     fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 3> {
    ///         SVector::<f64, 3>::new(x[0], x[1], x.norm())
    ///     }
    /// }
    /// struct Still;
    /// impl ProcessModel<2, 1> for Still {
    ///     fn transition(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 2> { *x }
    /// }
    /// let mut f = Ukf::<2, 3, 1, 5>::new(SVector::<f64, 2>::new(3.0, 4.0), SMatrix::identity() * 0.1,
    ///     SMatrix::identity() * 0.01, SMatrix::identity() * 0.2, FilterOptions::default()).unwrap();
    /// let u = SVector::<f64, 1>::zeros();
    /// f.predict(&Still, &u, 0.1).unwrap();
    /// let rec = f.update(&FixAndRange, &SVector::<f64, 3>::new(3.1, 3.9, 5.05), &u).unwrap();
    /// // The leading rows' spread is P⁻'s own block.
    /// assert_eq!(rec.measurement_spread[(0, 0)], rec.prior_cov[(0, 0)]);
    /// assert_eq!(rec.cross_cov[(1, 1)], rec.prior_cov[(1, 1)]);
    /// ```
    ///
    /// More leading rows than `h` has does not compile:
    ///
    /// ```compile_fail
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{FilterOptions, Manifold, MeasurementModel, SigmaFilter, Ukf};
    ///
    /// struct TooMany;
    /// impl Manifold<1> for TooMany {}
    /// impl MeasurementModel<2, 1, 1> for TooMany {
    ///     const SELECTS_LEADING: &'static [usize] = &[0, 1];
    ///     fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
    ///         SVector::<f64, 1>::new(x[0])
    ///     }
    /// }
    /// let mut f = Ukf::<2, 1, 1, 5>::new(SVector::zeros(), SMatrix::identity(), SMatrix::identity(),
    ///     SMatrix::identity(), FilterOptions::default()).unwrap();
    /// let u = SVector::<f64, 1>::zeros();
    /// f.update(&TooMany, &SVector::<f64, 1>::zeros(), &u).unwrap();
    /// ```
    ///
    /// # References
    ///
    /// Wan & van der Merwe (2000), the UKF's measurement update (the paper's
    /// eq 18, whose pose-and-velocity sensor of section 5 has this form).
    const SELECTS_LEADING: &'static [usize] = &[];

    /// Predict the measurement of state `x` under input `u`.
    fn measure(&self, x: &SVector<f64, N>, u: &SVector<f64, U>) -> SVector<f64, M>;

    /// The measurement of each of the first `count` columns of `points`
    /// (eq 17's `𝒴ᵢ = h(𝒳ᵢ)`), into the same columns of `out`. The
    /// filters evaluate their sigma points through this, once per update,
    /// so a model can share work between the points, as
    /// [`ProcessModel::transition_columns`] does for `f`. The default calls
    /// [`measure`](Self::measure) per column; an override must give every
    /// column exactly the bits `measure` gives it.
    ///
    /// # Example
    ///
    /// ```
    /// use nalgebra::{SMatrix, SVector};
    /// use ukf_core::{Manifold, MeasurementModel};
    ///
    /// struct Range;
    /// impl Manifold<1> for Range {}
    /// impl MeasurementModel<2, 1, 1> for Range {
    ///     fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
    ///         SVector::<f64, 1>::new(x.norm())
    ///     }
    /// }
    /// let pts = SMatrix::<f64, 2, 2>::new(3.0, 0.0, 4.0, 2.0);
    /// let mut z = SMatrix::<f64, 1, 2>::zeros();
    /// Range.measure_columns(&pts, 2, &SVector::<f64, 1>::zeros(), &mut z);
    /// assert_eq!((z[0], z[1]), (5.0, 2.0));
    /// ```
    ///
    /// # References
    ///
    /// Wan & van der Merwe (2000): each sigma point is measured on its own
    /// (the paper's eq 17).
    #[inline(always)]
    fn measure_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, N, S>,
        count: usize,
        u: &SVector<f64, U>,
        out: &mut SMatrix<f64, M, S>,
    ) {
        crate::columns::map_columns(points, count, |x| self.measure(x, u), out);
    }
}

/// `true` when every row of `rows` (if any) is a state component `< n`:
/// the compile-time check of [`MeasurementModel::SELECTS`].
pub(crate) const fn selects_within<const M: usize>(rows: Option<[usize; M]>, n: usize) -> bool {
    let Some(rows) = rows else {
        return true;
    };
    let mut i = 0;
    while i < M {
        if rows[i] >= n {
            return false;
        }
        i += 1;
    }
    true
}

/// `true` when `rows` has at most `m` entries, each a state component
/// `< n`: the compile-time check of [`MeasurementModel::SELECTS_LEADING`].
pub(crate) const fn leading_within(rows: &[usize], m: usize, n: usize) -> bool {
    if rows.len() > m {
        return false;
    }
    let mut i = 0;
    while i < rows.len() {
        if rows[i] >= n {
            return false;
        }
        i += 1;
    }
    true
}

/// A process model with explicit (non-additive) noise `w ∈ ℝ^W`, used by the
/// augmented-noise UKF (eq 13, `P^a = diag(P, Q, R)`).
///
/// Any additive [`ProcessModel`] becomes one through [`AdditiveNoise`].
pub trait NoisyProcessModel<const N: usize, const U: usize, const W: usize> {
    /// Propagate `x` with input `u` and noise sample `w`.
    fn transition_with_noise(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
        w: &SVector<f64, W>,
        dt: f64,
    ) -> SVector<f64, N>;
}

/// A measurement model with explicit (non-additive) noise `v ∈ ℝ^V`, used by
/// the augmented-noise UKF.
pub trait NoisyMeasurementModel<const N: usize, const M: usize, const U: usize, const V: usize>:
    Manifold<M>
{
    /// Predict the measurement of `x` under input `u` with noise sample `v`.
    fn measure_with_noise(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
        v: &SVector<f64, V>,
    ) -> SVector<f64, M>;
}

/// Adapter that turns an additive model into a noisy one:
/// `f(x, u, w, dt) = f(x, u, dt) + w` and `h(x, u, v) = h(x, u) ⊕ v`.
///
/// With it, the augmented UKF runs any [`ProcessModel`] / [`MeasurementModel`]
/// and (for linear models) gives exactly the Kalman filter.
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_core::{AdditiveNoise, NoisyProcessModel, ProcessModel};
/// struct Drift;
/// impl ProcessModel<1, 1> for Drift {
///     fn transition(&self, x: &SVector<f64, 1>, u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 1> {
///         x + u * dt
///     }
/// }
/// let m = AdditiveNoise(Drift);
/// let x = m.transition_with_noise(
///     &SVector::<f64, 1>::new(1.0),
///     &SVector::<f64, 1>::new(2.0),
///     &SVector::<f64, 1>::new(0.5),
///     0.5,
/// );
/// assert_eq!(x[0], 2.5);
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct AdditiveNoise<T>(pub T);

impl<const D: usize, T: Manifold<D>> Manifold<D> for AdditiveNoise<T> {
    const LINEAR: bool = T::LINEAR;
    fn residual(&self, a: &SVector<f64, D>, b: &SVector<f64, D>) -> SVector<f64, D> {
        self.0.residual(a, b)
    }
    fn add(&self, x: &SVector<f64, D>, dx: &SVector<f64, D>) -> SVector<f64, D> {
        self.0.add(x, dx)
    }
    fn mean<const S: usize>(
        &self,
        points: &SMatrix<f64, D, S>,
        weights: &SVector<f64, S>,
        count: usize,
    ) -> SVector<f64, D> {
        self.0.mean(points, weights, count)
    }
}

impl<const N: usize, const U: usize, T: ProcessModel<N, U>> NoisyProcessModel<N, U, N>
    for AdditiveNoise<T>
{
    fn transition_with_noise(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
        w: &SVector<f64, N>,
        dt: f64,
    ) -> SVector<f64, N> {
        self.0.transition(x, u, dt) + w
    }
}

impl<const N: usize, const M: usize, const U: usize, T: MeasurementModel<N, M, U>>
    NoisyMeasurementModel<N, M, U, M> for AdditiveNoise<T>
{
    fn measure_with_noise(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
        v: &SVector<f64, M>,
    ) -> SVector<f64, M> {
        self.0.add(&self.0.measure(x, u), v)
    }
}

// A reference to a model is the model, so wrappers such as
// `AdditiveNoise(&f)` work for unsized models too.
impl<const D: usize, T: Manifold<D> + ?Sized> Manifold<D> for &T {
    const LINEAR: bool = T::LINEAR;
    fn residual(&self, a: &SVector<f64, D>, b: &SVector<f64, D>) -> SVector<f64, D> {
        (**self).residual(a, b)
    }
    fn add(&self, x: &SVector<f64, D>, dx: &SVector<f64, D>) -> SVector<f64, D> {
        (**self).add(x, dx)
    }
    fn mean<const S: usize>(
        &self,
        points: &SMatrix<f64, D, S>,
        weights: &SVector<f64, S>,
        count: usize,
    ) -> SVector<f64, D> {
        (**self).mean(points, weights, count)
    }
}

impl<const N: usize, const U: usize, T: ProcessModel<N, U> + ?Sized> ProcessModel<N, U> for &T {
    fn transition(&self, x: &SVector<f64, N>, u: &SVector<f64, U>, dt: f64) -> SVector<f64, N> {
        (**self).transition(x, u, dt)
    }
    #[inline(always)]
    fn transition_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, N, S>,
        count: usize,
        u: &SVector<f64, U>,
        dt: f64,
        out: &mut SMatrix<f64, N, S>,
    ) {
        (**self).transition_columns(points, count, u, dt, out);
    }
}

impl<const N: usize, const M: usize, const U: usize, T: MeasurementModel<N, M, U> + ?Sized>
    MeasurementModel<N, M, U> for &T
{
    const SELECTS: Option<[usize; M]> = T::SELECTS;
    const SELECTS_LEADING: &'static [usize] = T::SELECTS_LEADING;
    fn measure(&self, x: &SVector<f64, N>, u: &SVector<f64, U>) -> SVector<f64, M> {
        (**self).measure(x, u)
    }
    #[inline(always)]
    fn measure_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, N, S>,
        count: usize,
        u: &SVector<f64, U>,
        out: &mut SMatrix<f64, M, S>,
    ) {
        (**self).measure_columns(points, count, u, out);
    }
}

/// The linear weighted mean `Σ_{i<count} wᵢ pᵢ`.
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// let p = SMatrix::<f64, 1, 3>::new(1.0, 2.0, 3.0);
/// let w = SVector::<f64, 3>::new(0.5, 0.5, 0.0);
/// assert_eq!(ukf_core::linear_mean(&p, &w, 3)[0], 1.5);
/// ```
#[inline]
pub fn linear_mean<const D: usize, const S: usize>(
    points: &SMatrix<f64, D, S>,
    weights: &SVector<f64, S>,
    count: usize,
) -> SVector<f64, D> {
    let mut m = SVector::<f64, D>::zeros();
    if D == 0 {
        return m;
    }
    let out = m.as_mut_slice();
    let columns = points.as_slice().chunks_exact(D);
    for (col, w) in columns.zip(weights.as_slice()).take(count.min(S)) {
        for (o, x) in out.iter_mut().zip(col) {
            crate::math::add_product!(*o, w, x);
        }
    }
    m
}

/// Wrap an angle into `[-π, π)`.
///
/// # Example
///
/// ```
/// use core::f64::consts::PI;
/// assert!((ukf_core::wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
/// assert_eq!(ukf_core::wrap_angle(0.25), 0.25);
/// ```
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    // `|a| < π` is `[-π, π)` but for `a = -π`, which the general branch
    // returns unchanged (`-π + π = 0` exactly); one comparison, not two.
    if a.abs() < core::f64::consts::PI {
        return a;
    }
    let r = a - two_pi * math::floor((a + core::f64::consts::PI) / two_pi);
    // Guard the half-open interval against rounding.
    if r >= core::f64::consts::PI {
        r - two_pi
    } else {
        r
    }
}

/// `a - b` with the components listed in `angles` wrapped into `[-π, π)`.
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// let a = SVector::<f64, 2>::new(1.0, 3.0);
/// let b = SVector::<f64, 2>::new(0.5, -3.0);
/// let d = ukf_core::residual_with_angles(&a, &b, &[1]);
/// assert!((d[1] - (6.0 - 2.0 * core::f64::consts::PI)).abs() < 1e-12);
/// assert_eq!(d[0], 0.5);
/// ```
#[inline]
pub fn residual_with_angles<const D: usize>(
    a: &SVector<f64, D>,
    b: &SVector<f64, D>,
    angles: &[usize],
) -> SVector<f64, D> {
    let mut d = a - b;
    for &k in angles {
        if k < D {
            d[k] = wrap_angle(d[k]);
        }
    }
    d
}

/// Weighted mean in which the components listed in `angles` are averaged on
/// the circle.
///
/// Angles are averaged as `θ̄ = wrap(θ_ref + Σ wᵢ wrap(θᵢ − θ_ref))` about the
/// first point's angle. Because this is a *linear* combination of wrapped
/// differences, it stays exact when the centre weight is zero or negative
/// (van der Merwe weights with small α make `W₀` large and negative, which
/// breaks the usual `atan2(Σ wᵢ sin θᵢ, Σ wᵢ cos θᵢ)`).
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use core::f64::consts::PI;
/// // Three headings straddling ±π, with a zero centre weight.
/// let p = SMatrix::<f64, 1, 3>::new(PI - 0.05, PI - 0.05 + 0.1, PI - 0.05 - 0.1);
/// let w = SVector::<f64, 3>::new(0.0, 0.5, 0.5);
/// let m = ukf_core::mean_with_angles(&p, &w, 3, &[0]);
/// assert!((m[0] - (PI - 0.05)).abs() < 1e-12);
/// ```
#[inline]
pub fn mean_with_angles<const D: usize, const S: usize>(
    points: &SMatrix<f64, D, S>,
    weights: &SVector<f64, S>,
    count: usize,
    angles: &[usize],
) -> SVector<f64, D> {
    let count = count.min(S);
    let mut m = linear_mean(points, weights, count);
    if count == 0 {
        return m;
    }
    for &k in angles {
        if k >= D {
            continue;
        }
        let reference = points[(k, 0)];
        let acc = crate::columns::with_count::<S, _>(count, |count| {
            let row = points.as_slice().iter().skip(k).step_by(D);
            let mut acc = 0.0;
            for (p, w) in row.zip(weights.as_slice()).take(count) {
                crate::math::add_product!(acc, w, wrap_angle(p - reference));
            }
            acc
        });
        m[k] = wrap_angle(reference + acc);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use core::f64::consts::PI;
    use proptest::strategy::Strategy;

    #[test]
    fn wrap_angle_range_and_identity() {
        for k in -50..50 {
            let a = 0.37 + f64::from(k) * 0.77;
            let w = wrap_angle(a);
            assert!((-PI..PI).contains(&w), "{a} -> {w}");
            let turns = (a - w) / (2.0 * PI);
            assert_relative_eq!(turns, turns.round(), epsilon = 1e-9);
        }
        assert_eq!(wrap_angle(PI), -PI);
    }

    /// The two-comparison form `wrap_angle` had: the reference for the
    /// one-comparison fast path.
    fn wrap_by_range(a: f64) -> f64 {
        let two_pi = 2.0 * PI;
        if (-PI..PI).contains(&a) {
            return a;
        }
        let r = a - two_pi * libm::floor((a + PI) / two_pi);
        if r >= PI { r - two_pi } else { r }
    }

    proptest::proptest! {
        /// `|a| < π` as the fast path gives the bits of `[-π, π)`, for any
        /// double: angles near ±π, huge ones, and every bit pattern.
        #[test]
        fn wrap_angle_has_the_bits_of_the_range_test(
            a in proptest::prop_oneof![
                -10.0..10.0_f64,
                (-4_i64..=4).prop_map(|k| f64::from_bits((PI.to_bits() as i64 + k) as u64)),
                (-4_i64..=4).prop_map(|k| -f64::from_bits((PI.to_bits() as i64 + k) as u64)),
                proptest::num::u64::ANY.prop_map(f64::from_bits),
            ],
        ) {
            let (got, want) = (wrap_angle(a), wrap_by_range(a));
            proptest::prop_assert!(got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()));
        }
    }

    #[test]
    fn wrap_angle_keeps_minus_pi() {
        assert_eq!(wrap_angle(-PI).to_bits(), (-PI).to_bits());
        assert_eq!(wrap_angle(PI).to_bits(), (-PI).to_bits());
    }

    #[test]
    fn angle_mean_with_negative_centre_weight() {
        // Weights of a van der Merwe set with alpha = 1e-3 in n = 1: W0 ≈ -1e6.
        let n = 1.0_f64;
        let alpha = 1e-3_f64;
        let lambda = alpha * alpha * n - n;
        let w0 = lambda / (n + lambda);
        let wi = 1.0 / (2.0 * (n + lambda));
        let centre = PI - 1e-4;
        let spread = 1e-3;
        let p = SMatrix::<f64, 1, 3>::new(
            centre,
            wrap_angle(centre + spread),
            wrap_angle(centre - spread),
        );
        let w = SVector::<f64, 3>::new(w0, wi, wi);
        assert!(w0 < -1e5);
        let m = mean_with_angles(&p, &w, 3, &[0]);
        assert_relative_eq!(m[0], centre, epsilon = 1e-9);
        // The naive linear mean is off by ~2π·wi because of the wrap.
        let naive = linear_mean(&p, &w, 3);
        assert!((naive[0] - centre).abs() > 1.0);
    }
}
