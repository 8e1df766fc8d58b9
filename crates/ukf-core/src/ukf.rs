//! The additive-noise UKF (eqs 12–18).

use nalgebra::{SMatrix, SVector};

use crate::chol::{Repair, check_psd, check_spd, lower_factor_into, symmetrize};
use crate::covariance::CheckedCovariance;
use crate::error::{Quantity, UkfError};
use crate::filter::{Base, Update, Work, additive_update, impl_constructors, impl_sigma_filter};
use crate::finite::{check_finite, check_finite_mat};
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::options::FilterOptions;
use crate::record::{Records, StepRecord};
use crate::transform::{Euclidean, deviations, propagate_points, sym_covariance_into};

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
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter, Ukf};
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
    k: Additive<N, M, S, X>,
    records: Records<N, M>,
}

/// Everything of the additive filter but its records.
#[derive(Clone, Debug)]
pub(crate) struct Additive<const N: usize, const M: usize, const S: usize, X> {
    pub(crate) base: Base<N, S, X>,
    p: SMatrix<f64, N, N>,
    pub(crate) q: SMatrix<f64, N, N>,
    /// `R`. No factor of it is kept: the additive update reads only `R`
    /// (tested where it is installed: factorised, or proven definite by a
    /// lift).
    pub(crate) r: SMatrix<f64, M, M>,
    ws: Work<N, S>,
    /// The factor of `P` the step's points were drawn with.
    l: SMatrix<f64, N, N>,
}

/// Sigma points of `N(x, P)` under the Cholesky policy, into `pts` (the
/// factor goes into `l`).
fn draw<const N: usize, const S: usize, X: Manifold<N>>(
    b: &Base<N, S, X>,
    p: &SMatrix<f64, N, N>,
    l: &mut SMatrix<f64, N, N>,
    pts: &mut SMatrix<f64, N, S>,
) -> Result<Repair, UkfError> {
    let repair = lower_factor_into(p, b.options.factoring(), Quantity::StateCovariance, l)?;
    b.weights.points(&b.x, l, &b.space, pts);
    Ok(repair)
}

impl_constructors!(Ukf, Additive);

impl<const N: usize, const M: usize, const S: usize, X: Manifold<N>> Additive<N, M, S, X> {
    pub(crate) fn build(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        check_spd(&p0, Quantity::StateCovariance)?;
        check_psd(&q, Quantity::ProcessNoise)?;
        check_spd(&r, Quantity::MeasurementNoise)?;
        Ok(Self {
            base: Base::new(space, x0, options, N)?,
            p: symmetrize(&p0),
            q: symmetrize(&q),
            r,
            ws: Work::new(),
            l: SMatrix::zeros(),
        })
    }
    pub(crate) fn cov(&self) -> SMatrix<f64, N, N> {
        self.p
    }
    pub(crate) fn set_cov(&mut self, p: SMatrix<f64, N, N>, _l: SMatrix<f64, N, N>) {
        self.p = symmetrize(&p);
    }
    pub(crate) fn set_q(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        check_psd(&q, Quantity::ProcessNoise)?;
        self.q = symmetrize(&q);
        Ok(())
    }
    pub(crate) fn set_checked_q(&mut self, q: &CheckedCovariance<N>) -> Result<(), UkfError> {
        self.q = *q.matrix();
        Ok(())
    }
    pub(crate) fn skip(&mut self) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        self.base.fresh = false;
        (self.base.x, self.p)
    }

    /// Prediction (eqs 14–15): draw sigma points from `(x, P)`, propagate
    /// them through `f`, and form `x⁻ = Σ Wᵐ 𝒳*ᵢ`,
    /// `P⁻ = Σ Wᶜ (𝒳*ᵢ ⊖ x⁻)(𝒳*ᵢ ⊖ x⁻)ᵀ + Q`; installed on success.
    pub(crate) fn predict_into<const U: usize, F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
        rec: &mut StepRecord<N, M>,
    ) -> Result<Repair, UkfError> {
        let ws = &mut self.ws;
        let repair = draw(&self.base, &self.p, &mut self.l, &mut ws.pts)?;
        let w = &self.base.weights;
        propagate_points(f, &ws.pts, w.count, u, dt, &mut ws.prop)?;
        let xm = self.base.space.mean(&ws.prop, &w.mean, w.count);
        deviations(&ws.prop, &xm, w.count, &self.base.space, &mut ws.dev);
        // Q is stored exactly symmetric, so P⁻ is.
        sym_covariance_into(&ws.dev, w, &mut rec.prior_cov);
        rec.set_prior_with_noise(&self.q);
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        check_finite_mat(&rec.prior_cov, Quantity::StateCovariance)?;
        self.base.install_prior(xm, &mut ws.prop);
        self.p = rec.prior_cov;
        rec.prior_mean = xm;
        Ok(repair)
    }

    /// Measurement update (eq 18) of any sensor with additive noise `r`:
    /// `P_yy = Σ Wᶜ (𝒴ᵢ ⊖ ŷ)(𝒴ᵢ ⊖ ŷ)ᵀ + R`, `P_xy = Σ Wᶜ (𝒳ᵢ ⊖ x⁻)(𝒴ᵢ ⊖ ŷ)ᵀ`,
    /// `K = P_xy P_yy⁻¹`, `x⁺ = x⁻ ⊕ K (z ⊖ ŷ)`, `P⁺ = P⁻ − K P_yy Kᵀ`; the
    /// record goes into `rec` and the posterior is installed on success.
    pub(crate) fn correct<const U: usize, const K: usize, const M2: usize, H>(
        &mut self,
        mut up: Update<'_, N, K, U, M2, H>,
    ) -> Result<(), UkfError>
    where
        H: MeasurementModel<N, K, U> + ?Sized,
    {
        let b = &self.base;
        if let (Some(rows), false) = (H::SELECTS, b.reuse()) {
            return self.correct_selected(&rows, up);
        }
        let r = up.r;
        let ws = &mut self.ws;
        let repair = if b.reuse() {
            Repair::None
        } else {
            draw(b, &self.p, &mut self.l, &mut ws.pts)?
        };
        let pts = if b.reuse() { &b.propagated } else { &ws.pts };
        if X::LINEAR && !b.reuse() {
            // Drawn points on a linear space: 𝒳ᵢ − x is the offset itself.
            b.weights.offsets(&self.l, &mut ws.dev);
        } else {
            deviations(pts, &b.x, b.weights.count, &b.space, &mut ws.dev);
        }
        additive_update(b, &self.p, pts, &ws.dev, (repair, !b.reuse()), r, &mut up)?;
        self.base.x = up.rec.posterior_mean;
        self.base.fresh = false;
        self.p = up.rec.posterior_cov;
        Ok(())
    }

    /// [`correct`](Self::correct) for a selecting `h`
    /// ([`MeasurementModel::SELECTS`]) on points that would be drawn
    /// afresh: eq 18's moments in closed form, no points.
    fn correct_selected<const U: usize, const K: usize, const M2: usize, H>(
        &mut self,
        rows: &[usize; K],
        up: Update<'_, N, K, U, M2, H>,
    ) -> Result<(), UkfError>
    where
        H: MeasurementModel<N, K, U> + ?Sized,
    {
        const {
            assert!(
                crate::model::selects_within::<K>(H::SELECTS, N),
                "MeasurementModel::SELECTS names a row outside the state"
            );
        }
        let (b, (h, u)) = (&self.base, (up.h, up.u));
        let r = up.r;
        crate::correct::correct_selected(
            &b.space,
            h,
            rows,
            &b.x,
            &self.p,
            up.z,
            r,
            b.options.factoring(),
            |x| h.measure(x, u),
            &mut *up.rec,
        )?;
        let mut up = up;
        up.finish(*r, Repair::None);
        self.base.x = up.rec.posterior_mean;
        self.base.fresh = false;
        self.p = up.rec.posterior_cov;
        Ok(())
    }

    /// Sigma points of the current `(x, P)`.
    pub(crate) fn current_points(&self) -> Result<SMatrix<f64, N, S>, UkfError> {
        let (mut pts, mut l) = (SMatrix::<f64, N, S>::zeros(), SMatrix::zeros());
        draw(&self.base, &self.p, &mut l, &mut pts)?;
        Ok(pts)
    }
}

impl_sigma_filter!(Ukf<N, M, U, S, X>, additive, [const N: usize, const M: usize, const U: usize, const S: usize, X: Manifold<N>]);
