//! The state side of the filter: mean, covariance, noise, weights, and
//! the prediction and correction on them.

use faer::dyn_stack::MemStack;
use faer::{Accum, Mat, Par};

use crate::chol::Repair;
use crate::error::{Quantity, UkfError};
use crate::options::{FilterOptions, SigmaRedraw};
use crate::sigma::Offset;

use super::checks::{finite, finite_mirrored, length};
use super::linalg::{copy_mat, factor, llt_into, lower_product};
use super::models::{DynManifold, DynMeasurementModel, scale_columns};
use super::record::DynStepRecord;
use super::work::{SensorWork, Stamp, Stamps, StateWork, copy_stamped};

/// The state size from which the update forms `P_xy` as the triangular
/// product `γ L Dᵀ`: below it, faer's set-up of the triangular product
/// costs more than the multiply-adds it saves (`examples/dyn_loop.rs`
/// under callgrind, sine chain, per step: +694 instructions at n = 12,
/// +531 at n = 20, −468 at n = 24, −8,367 at n = 30).
pub(crate) const TRIANGULAR_FROM: usize = 24;

/// The state side of the filter: mean, covariance, noise, weights.
pub(crate) struct DynState<X> {
    pub(crate) space: X,
    pub(crate) n: usize,
    pub(crate) u_dim: usize,
    pub(crate) x: Vec<f64>,
    pub(crate) p: Mat<f64>,
    pub(crate) q: Mat<f64>,
    /// The version of `q`.
    pub(crate) q_stamp: Stamp,
    /// The stamps of the noise matrices installed so far.
    pub(crate) stamps: Stamps,
    pub(crate) options: FilterOptions,
    pub(crate) wm: Vec<f64>,
    pub(crate) wc: Vec<f64>,
    pub(crate) gamma: f64,
    pub(crate) count: usize,
    pub(crate) fresh: bool,
    pub(crate) w: StateWork,
}

impl<X> core::fmt::Debug for DynState<X> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DynState")
            .field("n", &self.n)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

impl<X: DynManifold> DynState<X> {
    /// Factorise P (under the policy; P itself is not changed) and draw the
    /// sigma points from it.
    pub(crate) fn draw(&mut self) -> Result<Repair, UkfError> {
        let w = &mut self.w;
        // The plain factor straight from P (no copy); only a failure takes a
        // copy for the policy to repair (which tries the plain factor first,
        // as it would have here).
        let rep = if llt_into(self.p.as_ref(), &mut w.l, &mut w.eig.buf) {
            Repair::None
        } else {
            copy_mat(&mut w.pm, self.p.as_ref());
            factor(
                &mut w.pm,
                &mut w.l,
                self.options.cholesky,
                Quantity::StateCovariance,
                &mut w.eig,
            )?
        };
        let (n, g) = (self.n, self.gamma);
        super::simd::wide(
            #[inline(always)]
            || self.place(n, g),
        );
        Ok(rep)
    }

    /// The points `x ⊕ offset` of the factor in `w.l` (the loop of
    /// [`draw`](Self::draw), inlined into the wide dispatch).
    #[inline(always)]
    fn place(&mut self, n: usize, g: f64) {
        let w = &mut self.w;
        for c in 0..self.count {
            match self.options.family.offset(n, c) {
                Offset::Centre => {
                    w.pts.col_as_slice_mut(c).copy_from_slice(&self.x);
                    continue;
                }
                Offset::Column { k, sign } if X::LINEAR => {
                    // x + (f·L) in one pass: the operations of the two below.
                    let (f, l) = (sign * g, w.l.col_as_slice(k));
                    let pts = w.pts.col_as_slice_mut(c);
                    for ((p, x), l) in pts.iter_mut().zip(&self.x).zip(l) {
                        *p = x + l * f;
                    }
                    continue;
                }
                Offset::Column { k, sign } => {
                    let f = sign * g;
                    for (d, l) in w.dx[..n].iter_mut().zip(w.l.col_as_slice(k)) {
                        *d = l * f;
                    }
                }
                Offset::Simplex { c } => {
                    for i in 0..n {
                        let mut s = 0.0;
                        for d in 1..=n {
                            s += w.l[(i, d - 1)] * crate::sigma::simplex_entry(n, d, c);
                        }
                        w.dx[i] = g * s;
                    }
                }
            }
            self.space.add(&self.x, &w.dx, w.pts.col_as_slice_mut(c));
        }
    }

    /// The points the update maps: the propagated ones (reuse) or fresh ones
    /// (then `true`: `w.l` holds the factor they were drawn from).
    pub(crate) fn update_points(&mut self) -> Result<(Repair, bool), UkfError> {
        if self.fresh && self.options.redraw == SigmaRedraw::Reuse {
            let w = &mut self.w;
            copy_mat(&mut w.pts, w.prop.as_ref());
            Ok((Repair::None, false))
        } else {
            Ok((self.draw()?, true))
        }
    }

    /// `P_xy = Σ Wᶜᵢ (𝒳ᵢ ⊖ x)(𝒴ᵢ ⊖ ȳ)ᵀ` into `c.pxy`, from the weighted
    /// measurement deviations in `c.zs`. For points just drawn on a linear
    /// space with the offsets `±γ Lₖ`, the state deviations are the offsets
    /// themselves, so `P_xy = γ L Dᵀ` with `D[:, k] = Σ ±Wᶜᵢ (𝒴ᵢ ⊖ ȳ)` over
    /// the points of column `k` (the centre's deviation is zero): a
    /// triangular product of n²m/2 multiply-adds instead of n·m·(points).
    /// Otherwise, and below [`TRIANGULAR_FROM`] states, the state deviations
    /// are formed and multiplied out.
    fn cross_covariance(&mut self, c: &mut SensorWork, drawn: bool) {
        let simplex = matches!(self.options.family, crate::SigmaFamily::Simplex);
        if !(X::LINEAR && drawn && !simplex && self.n >= TRIANGULAR_FROM) {
            self.state_deviations();
            faer::linalg::matmul::matmul(
                c.pxy.as_mut(),
                Accum::Replace,
                self.w.devw.as_ref(),
                c.dz.transpose(),
                1.0,
                Par::Seq,
            );
            return;
        }
        let (n, family) = (self.n, self.options.family);
        c.d.fill(0.0);
        super::simd::wide(
            #[inline(always)]
            || {
                for j in 0..self.count {
                    if let Offset::Column { k, sign } = family.offset(n, j) {
                        let d = c.d.col_as_slice_mut(k);
                        for (d, z) in d.iter_mut().zip(c.zs.col_as_slice(j)) {
                            *d += sign * z;
                        }
                    }
                }
            },
        );
        use faer::linalg::matmul::triangular::{BlockStructure, matmul};
        matmul(
            c.pxy.as_mut(),
            BlockStructure::Rectangular,
            Accum::Replace,
            self.w.l.as_ref(),
            BlockStructure::TriangularLower,
            c.d.transpose(),
            BlockStructure::Rectangular,
            self.gamma,
            Par::Seq,
        );
    }

    /// The state deviations `w.dev = 𝒳ᵢ ⊖ x` and `w.devw = Wᶜᵢ w.dev`.
    fn state_deviations(&mut self) {
        let (count, w) = (self.count, &mut self.w);
        super::simd::wide(
            #[inline(always)]
            || {
                for j in 0..count {
                    self.space
                        .residual(w.pts.col_as_slice(j), &self.x, w.dev.col_as_slice_mut(j));
                }
            },
        );
        scale_columns(&mut w.devw, &w.dev, &self.wc, count);
    }

    /// Map the points through `h` into `c.zs`, and the weighted deviations:
    /// `c.dz` (measurement), `c.zs` (weighted), `c.spread`.
    pub(crate) fn measure_points<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        u: &[f64],
        c: &mut SensorWork,
    ) -> Result<(), UkfError> {
        let count = self.count;
        let w = &mut self.w;
        for j in 0..count {
            h.measure(w.pts.col_as_slice(j), u, c.zs.col_as_slice_mut(j));
            finite(c.zs.col_as_slice(j), Quantity::MeasurementModelOutput)?;
        }
        super::simd::wide(
            #[inline(always)]
            || {
                h.mean(c.zs.as_ref(), &self.wm, count, &mut c.zm);
                for j in 0..count {
                    h.residual(c.zs.col_as_slice(j), &c.zm, c.dz.col_as_slice_mut(j));
                }
            },
        );
        // The weights are folded into `zs` (no longer needed).
        scale_columns(&mut c.zs, &c.dz, &self.wc, count);
        lower_product(
            &mut c.spread,
            Accum::Replace,
            c.zs.as_ref(),
            c.dz.transpose(),
            1.0,
        );
        Ok(())
    }

    /// Measurement update (eq 18) of a sensor with noise `c.r` into `c`'s
    /// record; installs the posterior on success only.
    pub(crate) fn correct<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: &[f64],
        u: &[f64],
        c: &mut SensorWork,
        predict_repair: Repair,
    ) -> Result<(), UkfError> {
        let m = c.dim();
        let (rep, drawn) = self.update_points()?;
        self.measure_points(h, u, c)?;
        self.cross_covariance(c, drawn);
        for b in 0..m {
            let (pyy, spread, r) = (
                c.pyy.col_as_slice_mut(b),
                c.spread.col_as_slice(b),
                c.r.col_as_slice(b),
            );
            for ((p, s), r) in pyy.iter_mut().zip(spread).zip(r) {
                *p = s + r;
            }
        }
        let rep_y = factor(
            &mut c.pyy,
            &mut c.ly,
            self.options.cholesky,
            Quantity::InnovationCovariance,
            &mut c.eig,
        )?;
        // K = P_xy P_yy⁻¹, solved as Kᵀ = P_yy⁻¹ P_xyᵀ through the transposed
        // view of `c.k` (n × m, the record's layout), so that neither `P_xy`
        // nor the gain is copied transposed.
        copy_mat(&mut c.k, c.pxy.as_ref());
        faer::linalg::cholesky::llt::solve::solve_in_place(
            c.ly.as_ref(),
            c.k.as_mut().transpose_mut(),
            Par::Seq,
            MemStack::new(&mut []),
        );
        // ν, x⁺ = x ⊕ K ν: each entry summed over the columns in order from
        // −0, as `Iterator::sum` of the rows of `Kᵀ` did (the same bits).
        h.residual(z, &c.zm, &mut c.nu);
        c.dx.fill(-0.0);
        for (j, v) in c.nu.iter().enumerate() {
            for (d, k) in c.dx.iter_mut().zip(c.k.col_as_slice(j)) {
                *d += k * v;
            }
        }
        self.space.add(&self.x, &c.dx, &mut c.xp);
        // P⁺ = P⁻ − P_xy Kᵀ.
        copy_mat(&mut c.pp, self.p.as_ref());
        lower_product(&mut c.pp, Accum::Add, c.pxy.as_ref(), c.k.transpose(), -1.0);
        let (nis, ll) = crate::likelihood::nis_and_loglik_of(&c.ly, &c.nu, &mut c.zp);
        h.measure(&c.xp, u, &mut c.zp);
        finite(&c.xp, Quantity::State)?;
        finite_mirrored(&c.pp, Quantity::StateCovariance)?;
        finite(&c.zp, Quantity::MeasurementModelOutput)?;
        // Commit: nothing above changed the filter or the record.
        self.commit_update(h, z, c, (nis, ll), (predict_repair, rep.or(rep_y)));
        Ok(())
    }

    /// Write the checked update into the record and the filter.
    fn commit_update<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: &[f64],
        c: &mut SensorWork,
        (nis, ll): (f64, f64),
        (predict_repair, update_repair): (Repair, Repair),
    ) {
        let rec = &mut c.record;
        h.residual(z, &c.zp, &mut rec.residual);
        rec.prior_mean.copy_from_slice(&self.x);
        rec.innovation.copy_from_slice(&c.nu);
        rec.predicted_measurement.copy_from_slice(&c.zm);
        // The spread, `P_yy` and `P_xy` move into the record by swapping
        // buffers: the scratch that takes the record's old ones is written
        // whole by the next update (or spread) before it is read.
        core::mem::swap(&mut rec.measurement_spread, &mut c.spread);
        core::mem::swap(&mut rec.innovation_cov, &mut c.pyy);
        core::mem::swap(&mut rec.cross_cov, &mut c.pxy);
        core::mem::swap(&mut rec.gain, &mut c.k);
        let (q_at, r_at) = &mut c.record_stamps;
        copy_stamped(
            (&mut rec.process_noise, q_at),
            (self.q.as_ref(), self.q_stamp),
        );
        copy_stamped(
            (&mut rec.measurement_noise, r_at),
            (c.r.as_ref(), c.r_stamp),
        );
        rec.nis = nis;
        rec.log_likelihood = ll;
        rec.measured = true;
        rec.predict_repair = predict_repair;
        rec.update_repair = update_repair;
        self.x.copy_from_slice(&c.xp);
        // P⁻ moves into the record and P⁺ into the filter by swapping
        // buffers; `c.pp` takes the record's old one (scratch, overwritten by
        // the next update before it is read).
        core::mem::swap(&mut rec.prior_cov, &mut self.p);
        core::mem::swap(&mut self.p, &mut c.pp);
        rec.posterior_mean.copy_from_slice(&self.x);
        copy_mat(&mut rec.posterior_cov, self.p.as_ref());
        self.fresh = false;
    }

    /// A missing measurement: the record says so, the estimate stays.
    pub(crate) fn skip(&mut self, rec: &mut DynStepRecord) {
        self.fresh = false;
        rec.prior_mean.copy_from_slice(&self.x);
        copy_mat(&mut rec.prior_cov, self.p.as_ref());
        rec.posterior_mean.copy_from_slice(&self.x);
        copy_mat(&mut rec.posterior_cov, self.p.as_ref());
        rec.innovation.fill(0.0);
        rec.residual.fill(0.0);
        rec.gain.fill(0.0);
        rec.nis = 0.0;
        rec.log_likelihood = 0.0;
        rec.measured = false;
        rec.update_repair = Repair::None;
    }

    pub(crate) fn check_update(
        &self,
        z: Option<&[f64]>,
        u: &[f64],
        m: usize,
    ) -> Result<(), UkfError> {
        length(u, self.u_dim)?;
        finite(u, Quantity::Input)?;
        if let Some(z) = z {
            length(z, m)?;
            finite(z, Quantity::Measurement)?;
        }
        Ok(())
    }
}
