//! The run-time-sized additive UKF, [`DynUkf`].

use faer::{Accum, Mat, MatRef, Par};

use crate::chol::Repair;
use crate::error::{Quantity, UkfError};
use crate::options::FilterOptions;
use crate::sigma::SigmaFamily;

use super::checks::{finite, finite_mirrored, length, square};
use super::linalg::{copy_mat, install_noise, llt_into, lower_product};
use super::models::{DynManifold, DynMeasurementModel, DynProcessModel, scale_columns};
use super::record::DynStepRecord;
use super::state::DynState;
use super::work::{SensorWork, Stamp, Stamps, StateWork, copy_stamped};

/// The run-time-sized additive UKF (eqs 14–18) on faer.
///
/// Its own sensor has dimension `r.nrows()`; other sensors of any dimension
/// are fused with [`update_sensor`](Self::update_sensor) after their
/// workspace is reserved with [`reserve_sensor`](Self::reserve_sensor).
/// [`Fixed`](super::Fixed) gives it the [`SigmaFilter`](crate::SigmaFilter) interface.
///
/// # Example
///
/// ```
/// use faer::Mat;
/// use ukf_core::dynamic::{DynEuclidean, DynManifold, DynMeasurementModel, DynProcessModel, DynUkf};
/// use ukf_core::FilterOptions;
/// struct Walk;
/// impl DynProcessModel for Walk {
///     fn transition(&self, x: &[f64], _u: &[f64], _dt: f64, out: &mut [f64]) { out.copy_from_slice(x) }
/// }
/// impl DynManifold for Walk {}
/// impl DynMeasurementModel for Walk {
///     fn measure(&self, x: &[f64], _u: &[f64], out: &mut [f64]) { out.copy_from_slice(x) }
/// }
/// let c = |v: f64| Mat::<f64>::from_fn(1, 1, |_, _| v);
/// let mut f = DynUkf::new(DynEuclidean, &[0.0], c(1.0), c(0.01), c(0.1), 1, FilterOptions::default())?;
/// f.predict(&Walk, &[0.0], 0.1)?;
/// let rec = f.update(&Walk, &[1.0], &[0.0])?;
/// assert!((rec.posterior_mean[0] - 1.01 / 1.11).abs() < 1e-12);
/// # Ok::<(), ukf_core::UkfError>(())
/// ```
///
/// # References
///
/// E. A. Wan, R. van der Merwe, "The unscented Kalman filter for nonlinear
/// estimation", AS-SPCC 2000.
#[derive(Debug)]
pub struct DynUkf<X> {
    pub(crate) st: DynState<X>,
    /// The own sensor's `R`.
    pub(crate) own_r: Mat<f64>,
    /// The version of `own_r`.
    pub(crate) own_r_stamp: Stamp,
    pub(crate) own: SensorWork,
    pub(crate) others: Vec<SensorWork>,
}

impl<X: DynManifold> DynUkf<X> {
    /// A filter of state size `x0.len()`, own-sensor size `r.nrows()`, input
    /// size `u_dim`; allocates its whole workspace.
    ///
    /// # Errors
    ///
    /// As [`Ukf::with_space`](crate::Ukf::with_space), plus
    /// [`UkfError::DimensionMismatch`] for inconsistent sizes.
    pub fn new(
        space: X,
        x0: &[f64],
        p0: Mat<f64>,
        q: Mat<f64>,
        r: Mat<f64>,
        u_dim: usize,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        let n = x0.len();
        let m = r.nrows();
        square(p0.as_ref(), n)?;
        square(q.as_ref(), n)?;
        square(r.as_ref(), m)?;
        finite(x0, Quantity::State)?;
        options.cholesky.validate()?;
        let count = options.family.num_points(n);
        let (wm, wc, gamma) = weights(&options.family, n, count)?;
        let mut st = DynState {
            space,
            n,
            u_dim,
            x: x0.to_vec(),
            p: Mat::zeros(n, n),
            q: Mat::zeros(n, n),
            q_stamp: Stamp::NONE,
            stamps: Stamps::default(),
            options,
            wm,
            wc,
            gamma,
            count,
            fresh: false,
            w: StateWork::new(n, count),
        };
        let mut own = SensorWork::new(n, m, count);
        let mut own_r = Mat::zeros(m, m);
        {
            let w = &mut st.w;
            let what = Quantity::StateCovariance;
            install_noise(p0.as_ref(), n, true, what, &mut st.p, &mut w.l, &mut w.eig)?;
            let what = Quantity::ProcessNoise;
            install_noise(q.as_ref(), n, false, what, &mut st.q, &mut w.l, &mut w.eig)?;
            let what = Quantity::MeasurementNoise;
            install_noise(
                r.as_ref(),
                m,
                true,
                what,
                &mut own_r,
                &mut own.ly,
                &mut own.eig,
            )?;
        }
        lower_product(
            &mut st.w.pm,
            Accum::Replace,
            st.w.devw.as_ref(),
            st.w.dev.transpose(),
            1.0,
        );
        let rec = &mut own.record;
        rec.prior_mean.copy_from_slice(x0);
        rec.posterior_mean.copy_from_slice(x0);
        copy_mat(&mut rec.prior_cov, p0.as_ref());
        copy_mat(&mut rec.posterior_cov, p0.as_ref());
        st.q_stamp = st.stamps.next();
        let own_r_stamp = st.stamps.next();
        Ok(Self {
            st,
            own_r,
            own_r_stamp,
            own,
            others: Vec::new(),
        })
    }

    /// Preallocate the workspace of another sensor of dimension `k`, so
    /// that [`update_sensor`](Self::update_sensor) with it allocates
    /// nothing. Reserving a dimension twice does nothing.
    pub fn reserve_sensor(&mut self, k: usize) {
        if !self.others.iter().any(|c| c.dim() == k) {
            self.others
                .push(SensorWork::new(self.st.n, k, self.st.count));
        }
    }

    /// State mean.
    pub fn state(&self) -> &[f64] {
        &self.st.x
    }
    /// State covariance.
    pub fn covariance(&self) -> MatRef<'_, f64> {
        self.st.p.as_ref()
    }
    /// Process noise `Q`.
    pub fn process_noise(&self) -> MatRef<'_, f64> {
        self.st.q.as_ref()
    }
    /// The own sensor's `R`.
    pub fn measurement_noise(&self) -> MatRef<'_, f64> {
        self.own_r.as_ref()
    }
    /// The record of the last predict or own-sensor update.
    pub fn last_step(&self) -> &DynStepRecord {
        &self.own.record
    }
    /// The state hooks.
    pub fn space(&self) -> &X {
        &self.st.space
    }

    /// Replace `Q` (copied into the preallocated matrix).
    ///
    /// # Errors
    ///
    /// Unless `q` is `n × n`, finite, symmetric and PSD; nothing changes then.
    pub fn set_process_noise(&mut self, q: MatRef<'_, f64>) -> Result<(), UkfError> {
        let (st, what) = (&mut self.st, Quantity::ProcessNoise);
        install_noise(q, st.n, false, what, &mut st.q, &mut st.w.l, &mut st.w.eig)?;
        st.q_stamp = st.stamps.next();
        Ok(())
    }

    /// Replace the own sensor's `R`.
    ///
    /// # Errors
    ///
    /// Unless `r` is `m × m`, finite, symmetric and positive definite.
    pub fn set_measurement_noise(&mut self, r: MatRef<'_, f64>) -> Result<(), UkfError> {
        let (c, m) = (&mut self.own, self.own_r.nrows());
        let what = Quantity::MeasurementNoise;
        install_noise(r, m, true, what, &mut self.own_r, &mut c.ly, &mut c.eig)?;
        self.own_r_stamp = self.st.stamps.next();
        Ok(())
    }

    /// Overwrite the state and covariance.
    ///
    /// # Errors
    ///
    /// Unless `x` has length n and is finite and `p` is symmetric positive
    /// definite.
    pub fn set_state(&mut self, x: &[f64], p: MatRef<'_, f64>) -> Result<(), UkfError> {
        length(x, self.st.n)?;
        finite(x, Quantity::State)?;
        let st = &mut self.st;
        let what = Quantity::StateCovariance;
        install_noise(p, st.n, true, what, &mut st.p, &mut st.w.l, &mut st.w.eig)?;
        st.x.copy_from_slice(x);
        st.fresh = false;
        Ok(())
    }

    /// Prediction (eqs 14–15).
    ///
    /// # Errors
    ///
    /// As [`SigmaFilter::predict`](crate::SigmaFilter::predict), plus a wrong input length.
    pub fn predict<F: DynProcessModel + ?Sized>(
        &mut self,
        f: &F,
        u: &[f64],
        dt: f64,
    ) -> Result<&DynStepRecord, UkfError> {
        crate::finite::check_dt(dt)?;
        let st = &mut self.st;
        length(u, st.u_dim)?;
        finite(u, Quantity::Input)?;
        let count = st.count;
        let rep = st.draw()?;
        for j in 0..count {
            let (pts, prop) = (&st.w.pts, &mut st.w.prop);
            f.transition(pts.col_as_slice(j), u, dt, prop.col_as_slice_mut(j));
            finite(prop.col_as_slice(j), Quantity::ProcessModelOutput)?;
        }
        // Mean, deviations, P⁻ = dev diag(wc) devᵀ + Q.
        let w = &mut st.w;
        super::simd::wide(
            #[inline(always)]
            || {
                st.space.mean(w.prop.as_ref(), &st.wm, count, &mut w.xm);
                for j in 0..count {
                    st.space
                        .residual(w.prop.col_as_slice(j), &w.xm, w.dev.col_as_slice_mut(j));
                }
            },
        );
        scale_columns(&mut w.devw, &w.dev, &st.wc, count);
        copy_mat(&mut w.pm, st.q.as_ref());
        lower_product(
            &mut w.pm,
            Accum::Add,
            w.devw.as_ref(),
            w.dev.transpose(),
            1.0,
        );
        finite(&w.xm, Quantity::ProcessModelOutput)?;
        finite_mirrored(&w.pm, Quantity::StateCovariance)?;
        st.x.copy_from_slice(&w.xm);
        // P⁻ is installed by swapping buffers (`pm` is scratch, rewritten
        // before every read).
        core::mem::swap(&mut st.p, &mut w.pm);
        st.fresh = true;
        let rec = &mut self.own.record;
        rec.prior_mean.copy_from_slice(&st.x);
        rec.posterior_mean.copy_from_slice(&st.x);
        copy_mat(&mut rec.prior_cov, st.p.as_ref());
        copy_mat(&mut rec.posterior_cov, st.p.as_ref());
        let q_at = &mut self.own.record_stamps.0;
        copy_stamped((&mut rec.process_noise, q_at), (st.q.as_ref(), st.q_stamp));
        rec.predict_repair = rep;
        rec.update_repair = Repair::None;
        rec.measured = false;
        Ok(&self.own.record)
    }

    /// Measurement update (eq 18) of the own sensor with its `R`.
    ///
    /// # Errors
    ///
    /// As [`update_with`](Self::update_with).
    pub fn update<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: &[f64],
        u: &[f64],
    ) -> Result<&DynStepRecord, UkfError> {
        self.update_with(h, Some(z), u, None)
    }

    /// Measurement update of the own sensor: `z = None` is a missing
    /// measurement, `r` a per-call `R` (the filter's own is kept).
    ///
    /// # Errors
    ///
    /// As [`SigmaFilter::update_with`](crate::SigmaFilter::update_with), plus wrong lengths. The filter and
    /// its record are unchanged on error.
    pub fn update_with<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&[f64]>,
        u: &[f64],
        r: Option<MatRef<'_, f64>>,
    ) -> Result<&DynStepRecord, UkfError> {
        let m = self.own.dim();
        self.st.check_update(z, u, m)?;
        let Some(z) = z else {
            self.st.skip(&mut self.own.record);
            return Ok(&self.own.record);
        };
        let c = &mut self.own;
        match r {
            Some(r) => c.install_r(r, &mut self.st.stamps)?,
            None => copy_stamped(
                (&mut c.r, &mut c.r_stamp),
                (self.own_r.as_ref(), self.own_r_stamp),
            ),
        }
        let rep = c.record.predict_repair;
        self.st.correct(h, z, u, c, rep)?;
        Ok(&self.own.record)
    }

    /// Measurement update from another sensor with noise `r` (its
    /// dimension selects the workspace reserved with
    /// [`reserve_sensor`](Self::reserve_sensor)); `z = None` is a missing
    /// measurement. The record is the sensor's, not
    /// [`last_step`](Self::last_step).
    ///
    /// # Errors
    ///
    /// [`UkfError::DimensionMismatch`] if no workspace of `r`'s dimension
    /// was reserved or lengths disagree; otherwise as
    /// [`update_with`](Self::update_with).
    pub fn update_sensor<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&[f64]>,
        u: &[f64],
        r: MatRef<'_, f64>,
    ) -> Result<&DynStepRecord, UkfError> {
        let k = r.nrows();
        let Some(i) = self.others.iter().position(|c| c.dim() == k) else {
            return Err(UkfError::DimensionMismatch {
                expected: self.own.dim(),
                found: k,
            });
        };
        self.st.check_update(z, u, k)?;
        let c = &mut self.others[i];
        let Some(z) = z else {
            self.st.skip(&mut c.record);
            let q_at = &mut c.record_stamps.0;
            let q = (self.st.q.as_ref(), self.st.q_stamp);
            copy_stamped((&mut c.record.process_noise, q_at), q);
            c.record.predict_repair = self.own.record.predict_repair;
            return Ok(&self.others[i].record);
        };
        c.install_r(r, &mut self.st.stamps)?;
        let rep = self.own.record.predict_repair;
        self.st.correct(h, z, u, c, rep)?;
        Ok(&self.others[i].record)
    }

    /// The sigma-point spread `Σ Wᶜ (h(𝒳ᵢ) ⊖ ȳ)(…)ᵀ` of the own sensor's
    /// model at the current estimate (`H P⁺ Hᵀ` after an update), in the
    /// own workspace (the record is not touched).
    ///
    /// # Errors
    ///
    /// Wrong input length, NaN/∞ in `u`, a factorisation the policy does not
    /// repair, a non-finite `h`.
    pub fn measurement_spread<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        u: &[f64],
    ) -> Result<MatRef<'_, f64>, UkfError> {
        let m = self.own.dim();
        self.spread_into(h, u, m)
    }

    /// As [`measurement_spread`](Self::measurement_spread) for a model of
    /// dimension `k` (the own one or a reserved one).
    pub(crate) fn spread_into<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        u: &[f64],
        k: usize,
    ) -> Result<MatRef<'_, f64>, UkfError> {
        self.st.check_update(None, u, k)?;
        let c = if self.own.dim() == k {
            &mut self.own
        } else {
            let Some(c) = self.others.iter_mut().find(|c| c.dim() == k) else {
                return Err(UkfError::DimensionMismatch {
                    expected: self.own.dim(),
                    found: k,
                });
            };
            c
        };
        self.st.draw()?;
        self.st.measure_points(h, u, c)?;
        Ok(c.spread.as_ref())
    }

    /// NEES `(x ⊖ truth)ᵀ P⁻¹ (x ⊖ truth)` of the current estimate.
    ///
    /// # Errors
    ///
    /// Wrong length, NaN/∞ in `truth`, or a non-PD `P`.
    pub fn nees(&mut self, truth: &[f64]) -> Result<f64, UkfError> {
        let st = &mut self.st;
        length(truth, st.n)?;
        finite(truth, Quantity::State)?;
        let w = &mut st.w;
        st.space.residual(&st.x, truth, &mut w.dx);
        if !llt_into(st.p.as_ref(), &mut w.l, &mut w.eig.buf) {
            return Err(UkfError::NotPositiveDefinite(Quantity::StateCovariance));
        }
        for (i, d) in w.dx.iter().enumerate() {
            w.pm[(i, 0)] = *d;
        }
        let mut col = w.pm.as_mut().subcols_mut(0, 1);
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            w.l.as_ref(),
            col.as_mut(),
            Par::Seq,
        );
        Ok((0..st.n).map(|i| col[(i, 0)] * col[(i, 0)]).sum())
    }
}

/// Weights of a family at run-time dimension `n`
/// ([`SigmaFamily::fill_weights`], shared with the static filters).
pub(crate) fn weights(
    family: &SigmaFamily,
    n: usize,
    count: usize,
) -> Result<(Vec<f64>, Vec<f64>, f64), UkfError> {
    if n == 0 {
        return Err(UkfError::InvalidSigmaParameters {
            reason: "state dimension n must be at least 1",
        });
    }
    let (mut wm, mut wc) = (vec![0.0; count], vec![0.0; count]);
    let gamma = family.fill_weights(n, &mut wm, &mut wc)?;
    Ok((wm, wc, gamma))
}
