//! The square-root UKF (van der Merwe & Wan 2001), additive noise.

use nalgebra::{SMatrix, SVector};

use crate::chol::{
    CholeskyPolicy, Repair, back_substitute_transposed, check_spd, chol_downdate, cholesky,
    downdate_in_place, forward_substitute, psd_sqrt, psd_with_sqrt, symmetrize,
};
use crate::columns::with_count;
use crate::covariance::CheckedCovariance;
use crate::error::{Quantity, UkfError};
use crate::filter::{Base, Update, Work, impl_constructors, impl_sigma_filter};
use crate::finite::{check_finite, check_finite_mat};
use crate::likelihood::nis_and_loglik;
use crate::math;
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::options::FilterOptions;
use crate::record::{Records, StepRecord};
use crate::sigma::SigmaWeights;
use crate::transform::{
    Euclidean, cross_covariance, deviations, measure_points, moments, propagate_points,
};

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
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter, SquareRootUkf};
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
    k: SquareRoot<N, M, S, X>,
    records: Records<N, M>,
}

/// Everything of the square-root filter but its records.
#[derive(Clone, Debug)]
pub(crate) struct SquareRoot<const N: usize, const M: usize, const S: usize, X> {
    pub(crate) base: Base<N, S, X>,
    s: SMatrix<f64, N, N>,
    /// `S Sᵀ`, formed once whenever `s` changes (what `covariance()`, the
    /// records and a skipped update hand out).
    p: SMatrix<f64, N, N>,
    pub(crate) q: SMatrix<f64, N, N>,
    /// `(√Q)ᵀ`, the block the prediction's QR starts from.
    q_sqrt_t: SMatrix<f64, N, N>,
    pub(crate) r: SMatrix<f64, M, M>,
    pub(crate) r_sqrt: SMatrix<f64, M, M>,
    ws: Work<N, S>,
}

impl_constructors!(SquareRootUkf, SquareRoot);

/// Lower-triangular `T` with `T Tᵀ = Aᵀᵀ Aᵀ + B Bᵀ`, given `bt = Bᵀ`, i.e. `T = Rᵀ` where
/// `R` is the triangular factor of `qr([Bᵀ; Aᵀ])` (van der Merwe & Wan's
/// `qr([√W(𝒳 − x̄), √Q]ᵀ)`), by Householder reflections on the columns of
/// the stacked matrix. The stack is held as two fixed-size blocks because its
/// height `D + count` is not a const; only the first `count` rows of `at` are
/// used, and `at` is overwritten.
fn qr_lower<const D: usize, const S: usize>(
    at: &mut SMatrix<f64, S, D>,
    count: usize,
    bt: &SMatrix<f64, D, D>,
) -> SMatrix<f64, D, D> {
    // With every point in the QR (the usual case) the loops over `Aᵀ` have
    // a compile-time length and unroll.
    with_count::<S, _>(count, |count| qr_lower_rows(at, count, bt))
}

/// [`qr_lower`] over the first `count ≤ S` rows of `at`.
#[inline(always)]
fn qr_lower_rows<const D: usize, const S: usize>(
    at: &mut SMatrix<f64, S, D>,
    count: usize,
    bt: &SMatrix<f64, D, D>,
) -> SMatrix<f64, D, D> {
    let mut bt = *bt;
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

/// Lower-triangular `T` with `T Tᵀ = B Bᵀ + Σ Wᵢᶜ dᵢ dᵢᵀ`, given
/// `base_t = Bᵀ`: one QR over the non-negative weights, then a rank-1
/// downdate per negative weight (e.g. a negative `W₀ᶜ`).
fn triangular_sqrt<const D: usize, const S: usize>(
    base_t: &SMatrix<f64, D, D>,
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
    let mut t = qr_lower(&mut at, w.count, base_t);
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
    /// Lower-triangular square root `S` of the covariance.
    pub fn sqrt_covariance(&self) -> &SMatrix<f64, N, N> {
        &self.k.s
    }
}

impl<const N: usize, const M: usize, const S: usize, X: Manifold<N>> SquareRoot<N, M, S, X> {
    pub(crate) fn build(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        let s = check_spd(&p0, Quantity::StateCovariance)?;
        let (q, q_sqrt) = psd_with_sqrt(q, Quantity::ProcessNoise)?;
        let q_sqrt_t = q_sqrt.transpose();
        let r_sqrt = check_spd(&r, Quantity::MeasurementNoise)?;
        Ok(Self {
            base: Base::new(space, x0, options, N)?,
            s,
            p: s * s.transpose(),
            q,
            q_sqrt_t,
            r,
            r_sqrt,
            ws: Work::new(),
        })
    }
    pub(crate) fn cov(&self) -> SMatrix<f64, N, N> {
        self.p
    }
    pub(crate) fn set_cov(&mut self, _p: SMatrix<f64, N, N>, l: SMatrix<f64, N, N>) {
        self.s = l;
        self.p = l * l.transpose();
    }
    pub(crate) fn set_q(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        let (q, q_sqrt) = psd_with_sqrt(q, Quantity::ProcessNoise)?;
        (self.q, self.q_sqrt_t) = (q, q_sqrt.transpose());
        Ok(())
    }
    pub(crate) fn set_checked_q(&mut self, q: &CheckedCovariance<N>) -> Result<(), UkfError> {
        let q_sqrt = psd_sqrt(q.matrix(), Quantity::ProcessNoise)?;
        (self.q, self.q_sqrt_t) = (*q.matrix(), q_sqrt.transpose());
        Ok(())
    }
    pub(crate) fn skip(&mut self) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        self.base.fresh = false;
        (self.base.x, self.cov())
    }

    /// A lower factor of `base_full + Σ Wᶜ d dᵀ` (`base_t` is the transpose
    /// of a factor of `base_full`) by QR and downdates, or, when a downdate
    /// loses definiteness, the Cholesky of the full matrix under the filter's
    /// policy (the policy `Fail` returns the error).
    fn sqrt_or_repair<const D: usize>(
        &self,
        base_t: &SMatrix<f64, D, D>,
        base_full: &SMatrix<f64, D, D>,
        dev: &SMatrix<f64, D, S>,
        what: Quantity,
    ) -> Result<(SMatrix<f64, D, D>, Repair), UkfError> {
        let w = &self.base.weights;
        match triangular_sqrt(base_t, dev, w, what) {
            Ok(t) => Ok((t, Repair::None)),
            Err(e) if self.base.options.cholesky == CholeskyPolicy::Fail => Err(e),
            Err(_) => {
                let f = cholesky(
                    &(cross_covariance(dev, dev, w) + base_full),
                    self.base.options.cholesky,
                    what,
                )?;
                Ok((f.l, f.repair))
            }
        }
    }

    /// Prediction: sigma points straight from `S` (no Cholesky), propagated
    /// through `f`, `S⁻` by QR + rank-1 update; installed on success, with
    /// `x⁻`, `P⁻ = S⁻S⁻ᵀ` and `Q` written into the pending record `rec`.
    pub(crate) fn predict_into<const U: usize, F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
        rec: &mut StepRecord<N, M>,
    ) -> Result<Repair, UkfError> {
        let b = &self.base;
        let w = &b.weights;
        let ws = &mut self.ws;
        w.points(&b.x, &self.s, &b.space, &mut ws.pts);
        propagate_points(f, &ws.pts, w.count, u, dt, &mut ws.prop)?;
        let xm = b.space.mean(&ws.prop, &w.mean, w.count);
        check_finite(&xm, Quantity::ProcessModelOutput)?;
        deviations(&ws.prop, &xm, w.count, &b.space, &mut ws.dev);
        let (sm, repair) = self.sqrt_or_repair(
            &self.q_sqrt_t,
            &self.q,
            &self.ws.dev,
            Quantity::SqrtCovariance,
        )?;
        check_finite_mat(&sm, Quantity::SqrtCovariance)?;
        self.base.install_prior(xm, &mut self.ws.prop);
        self.s = sm;
        self.p = sm * sm.transpose();
        rec.prior_mean = xm;
        rec.prior_cov = self.p;
        rec.posterior_cov = self.p;
        rec.process_noise = self.q;
        Ok(repair)
    }

    /// Measurement update in square-root form for any sensor: `S_y` by QR
    /// from `√R`, `K = (P_xy / S_yᵀ) / S_y`, `S⁺ = cholupdate(S⁻, K S_y, −1)`;
    /// the record goes into `rec`, the posterior is installed on success.
    pub(crate) fn correct<const U: usize, const K: usize, const M2: usize, H>(
        &mut self,
        mut up: Update<'_, N, K, U, M2, H>,
    ) -> Result<(), UkfError>
    where
        H: MeasurementModel<N, K, U> + ?Sized,
    {
        let Update {
            h, z, u, r, r_sqrt, ..
        } = up;
        let mut slot = None;
        let r_sqrt = crate::filter::factor_or_form(r, r_sqrt, &mut slot)?;
        let b = &self.base;
        let w = &b.weights;
        let ws = &mut self.ws;
        let pts = if b.reuse() {
            &b.propagated
        } else {
            w.points(&b.x, &self.s, &b.space, &mut ws.pts);
            &ws.pts
        };
        let mut ys = SMatrix::<f64, K, S>::zeros();
        measure_points(pts, w, h, u, &mut ys)?;
        let mut dy = SMatrix::<f64, K, S>::zeros();
        let (ym, spread) = moments(&ys, w, h, &mut dy);
        if X::LINEAR && !b.reuse() {
            w.offsets(&self.s, &mut ws.dev);
        } else {
            deviations(pts, &b.x, w.count, &b.space, &mut ws.dev);
        }
        let pxy = cross_covariance(&ws.dev, &dy, w);
        let (sy, mut repair) =
            self.sqrt_or_repair(&r_sqrt.transpose(), r, &dy, Quantity::InnovationCovariance)?;
        // K = (P_xy / S_yᵀ) / S_y  <=>  S_y S_yᵀ Kᵀ = P_xyᵀ.
        let gain =
            back_substitute_transposed(&sy, &forward_substitute(&sy, &pxy.transpose())).transpose();
        let nu = h.residual(z, &ym);
        let xp = b.space.add(&b.x, &(gain * nu));
        check_finite(&xp, Quantity::State)?;
        let (sp, downdate_repair) = self.downdated(&(gain * sy))?;
        repair = repair.or(downdate_repair);
        check_finite_mat(&sp, Quantity::SqrtCovariance)?;
        let zp = h.measure(&xp, u);
        check_finite(&zp, Quantity::MeasurementModelOutput)?;
        let (nis, ll) = nis_and_loglik(&nu, &sy);
        let pyy = sy * sy.transpose();
        up.rec.prior_mean = b.x;
        up.rec.prior_cov = self.p;
        up.rec.posterior_mean = xp;
        up.rec.posterior_cov = sp * sp.transpose();
        up.rec.predicted_measurement = ym;
        up.rec.innovation = nu;
        up.rec.residual = h.residual(z, &zp);
        up.rec.measurement_spread = spread;
        up.rec.innovation_cov = pyy;
        up.rec.cross_cov = pxy;
        up.rec.gain = gain;
        up.rec.nis = nis;
        up.rec.log_likelihood = ll;
        up.rec.measured = true;
        up.rec.update_repair = Repair::None;
        up.finish(*r, repair);
        self.base.x = xp;
        self.base.fresh = false;
        self.s = sp;
        self.p = up.rec.posterior_cov;
        Ok(())
    }

    /// `S⁺` with `S⁺S⁺ᵀ = S Sᵀ − U Uᵀ` (`U = K S_y`): one rank-1 downdate
    /// of a copy of `S` per column of `U`, or, when one loses definiteness,
    /// the Cholesky of `S Sᵀ − U Uᵀ` under the filter's policy (`Fail`
    /// returns the error).
    fn downdated<const K: usize>(
        &self,
        uk: &SMatrix<f64, N, K>,
    ) -> Result<(SMatrix<f64, N, N>, Repair), UkfError> {
        let mut sp = self.s;
        // Each column's rotations straight on the copy `sp` (on failure it
        // is replaced, so a partial downdate is never seen).
        let downdated = (0..K).all(|j| {
            let mut x = uk.column(j).into_owned();
            downdate_in_place(&mut sp, &mut x)
        });
        if downdated {
            return Ok((sp, Repair::None));
        }
        let policy = self.base.options.cholesky;
        if policy == CholeskyPolicy::Fail {
            return Err(UkfError::NotPositiveDefinite(Quantity::SqrtCovariance));
        }
        let p = symmetrize(&(self.p - uk * uk.transpose()));
        let f = cholesky(&p, policy, Quantity::SqrtCovariance)?;
        Ok((f.l, f.repair))
    }

    /// Sigma points of the current `(x, S Sᵀ)`.
    pub(crate) fn current_points(&self) -> Result<SMatrix<f64, N, S>, UkfError> {
        let b = &self.base;
        let mut pts = SMatrix::<f64, N, S>::zeros();
        b.weights.points(&b.x, &self.s, &b.space, &mut pts);
        Ok(pts)
    }
}

impl_sigma_filter!(SquareRootUkf<N, M, U, S, X>, factored, [const N: usize, const M: usize, const U: usize, const S: usize, X: Manifold<N>]);

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, Matrix3x4};

    #[test]
    fn the_full_count_qr_is_the_run_time_count_qr_bit_for_bit() {
        // `qr_lower` takes the compile-time count when every row is used;
        // the same rows through a count only known at run time.
        let a = SMatrix::<f64, 5, 7>::from_fn(|i, j| ((3 * i + 5 * j) % 11) as f64 * 0.37 - 1.1);
        let b = SMatrix::<f64, 5, 5>::from_fn(|i, j| {
            if i >= j {
                0.5 + (i + j) as f64 * 0.1
            } else {
                0.0
            }
        });
        let mut at = a.transpose();
        let fixed = qr_lower(&mut at, 7, &b.transpose());
        let mut at = a.transpose();
        let run_time = qr_lower_rows(&mut at, core::hint::black_box(7), &b.transpose());
        assert_eq!(fixed, run_time);
        assert_relative_eq!(
            fixed * fixed.transpose(),
            a * a.transpose() + b * b.transpose(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn qr_matches_the_gram_matrix() {
        let a = Matrix3x4::new(1.0, -2.0, 0.5, 0.0, 0.3, 1.0, 4.0, 2.0, -1.0, 0.2, 0.1, 3.0);
        let a0 = a;
        let b = Matrix3::new(0.5, 0.1, 0.0, 2.0, -0.3, 0.0, 0.0, 1.0, 0.7);
        let mut at = a.transpose();
        let t = qr_lower(&mut at, 4, &b.transpose());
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
        let t = qr_lower(&mut at, 2, &b.transpose());
        let a2 = a0.fixed_columns::<2>(0).into_owned();
        assert_relative_eq!(
            t * t.transpose(),
            a2 * a2.transpose() + b * b.transpose(),
            epsilon = 1e-12
        );
    }
}
