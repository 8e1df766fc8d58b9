//! A run-time-sized additive UKF on faer (feature `dynamic`): the same
//! algorithm, options, Cholesky policies and step record as [`Ukf`](crate::Ukf),
//! for state sizes known only at run time (fleets, large augmented states).
//!
//! Everything is allocated in [`DynUkf::new`]; a predict+update runs in that
//! workspace and allocates nothing (`tests/no_alloc_dynamic.rs`). The
//! covariance products are faer GEMMs and the factorisations faer's blocked
//! Cholesky, which is what makes it faster than a nalgebra `DMatrix` filter
//! at n ≥ 60 (`docs/performance.md`).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::{Accum, Mat, MatRef, Par};
use nalgebra::SVector;

use crate::chol::{CholeskyPolicy, Repair};
use crate::error::{Quantity, UkfError};
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::record::{FilterOptions, LN_2PI, SigmaRedraw};
use crate::sigma::SigmaFamily;

/// A process model on slices: write `f(x, u, dt)` into `out`.
pub trait DynProcessModel {
    /// Propagate `x` (length n) with input `u` over `dt` into `out` (length n).
    fn transition(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]);
}

/// A measurement model on slices: write `h(x, u)` into `out`.
pub trait DynMeasurementModel: DynManifold {
    /// Predict the measurement of `x` into `out` (length m).
    fn measure(&self, x: &[f64], u: &[f64], out: &mut [f64]);
}

/// Residual / addition / weighted-mean hooks on slices, linear by default.
pub trait DynManifold {
    /// `out = a ⊖ b`.
    fn residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o = x - y;
        }
    }
    /// `out = x ⊕ dx`.
    fn add(&self, x: &[f64], dx: &[f64], out: &mut [f64]) {
        for ((o, a), d) in out.iter_mut().zip(x).zip(dx) {
            *o = a + d;
        }
    }
    /// `out = Σ wᵢ pᵢ` over the first `count` columns of `points`.
    fn mean(&self, points: MatRef<'_, f64>, weights: &[f64], count: usize, out: &mut [f64]) {
        out.fill(0.0);
        for (j, w) in weights.iter().enumerate().take(count) {
            let col = points.col(j);
            let col = col.try_as_col_major().map(|c| c.as_slice());
            match col {
                Some(c) => {
                    for (o, p) in out.iter_mut().zip(c) {
                        *o += w * p;
                    }
                }
                None => {
                    for (i, o) in out.iter_mut().enumerate() {
                        *o += w * points[(i, j)];
                    }
                }
            }
        }
    }
}

/// `dst[:, j] = w_j · src[:, j]` for the first `count` columns.
fn scale_columns(dst: &mut Mat<f64>, src: &Mat<f64>, weights: &[f64], count: usize) {
    for (j, w) in weights.iter().enumerate().take(count) {
        for (d, s) in dst.col_as_slice_mut(j).iter_mut().zip(src.col_as_slice(j)) {
            *d = w * s;
        }
    }
}

/// The linear hooks.
#[derive(Clone, Copy, Debug, Default)]
pub struct DynEuclidean;
impl DynManifold for DynEuclidean {}

/// Any static model (and its [`Manifold`] hooks) as a dynamic one, so the
/// same model types run in both filters. Copies through fixed-size vectors,
/// so it does not allocate.
#[derive(Clone, Copy, Debug, Default)]
pub struct StaticModel<T, const N: usize, const M: usize, const U: usize>(pub T);

fn load<const D: usize>(s: &[f64]) -> SVector<f64, D> {
    SVector::<f64, D>::from_fn(|i, _| s[i])
}

impl<T: ProcessModel<N, U>, const N: usize, const M: usize, const U: usize> DynProcessModel
    for StaticModel<T, N, M, U>
{
    fn transition(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
        out.copy_from_slice(
            self.0
                .transition(&load::<N>(x), &load::<U>(u), dt)
                .as_slice(),
        );
    }
}

impl<T: MeasurementModel<N, M, U>, const N: usize, const M: usize, const U: usize>
    DynMeasurementModel for StaticModel<T, N, M, U>
{
    fn measure(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.0.measure(&load::<N>(x), &load::<U>(u)).as_slice());
    }
}

impl<T: Manifold<M>, const N: usize, const M: usize, const U: usize> DynManifold
    for StaticModel<T, N, M, U>
{
    fn residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.0.residual(&load::<M>(a), &load::<M>(b)).as_slice());
    }
    fn add(&self, x: &[f64], dx: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.0.add(&load::<M>(x), &load::<M>(dx)).as_slice());
    }
    // `mean` keeps the linear default: the static hook needs a const
    // capacity; use `DynAngles` for angle-aware means.
}

/// Angle-aware hooks on slices: the listed components wrap into [−π, π)
/// in residuals and additions and are averaged about the first point (exact
/// for zero and negative centre weights, like [`crate::mean_with_angles`]).
#[derive(Clone, Copy, Debug)]
pub struct DynAngles<'a>(pub &'a [usize]);

impl DynManifold for DynAngles<'_> {
    fn residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o = x - y;
        }
        for &k in self.0 {
            if k < out.len() {
                out[k] = crate::wrap_angle(out[k]);
            }
        }
    }
    fn add(&self, x: &[f64], dx: &[f64], out: &mut [f64]) {
        for ((o, a), d) in out.iter_mut().zip(x).zip(dx) {
            *o = a + d;
        }
        for &k in self.0 {
            if k < out.len() {
                out[k] = crate::wrap_angle(out[k]);
            }
        }
    }
    fn mean(&self, points: MatRef<'_, f64>, weights: &[f64], count: usize, out: &mut [f64]) {
        DynEuclidean.mean(points, weights, count, out);
        for &k in self.0 {
            if k < out.len() && count > 0 {
                let reference = points[(k, 0)];
                let mut acc = 0.0;
                for (j, w) in weights.iter().enumerate().take(count) {
                    acc += w * crate::wrap_angle(points[(k, j)] - reference);
                }
                out[k] = crate::wrap_angle(reference + acc);
            }
        }
    }
}

/// Every matrix the dynamic record holds, preallocated.
#[derive(Clone, Debug)]
pub struct DynStepRecord {
    /// Prior mean x⁻.
    pub prior_mean: Vec<f64>,
    /// Prior covariance P⁻.
    pub prior_cov: Mat<f64>,
    /// Posterior mean x⁺.
    pub posterior_mean: Vec<f64>,
    /// Posterior covariance P⁺.
    pub posterior_cov: Mat<f64>,
    /// Predicted measurement ŷ⁻.
    pub predicted_measurement: Vec<f64>,
    /// Innovation ν = z ⊖ ŷ⁻.
    pub innovation: Vec<f64>,
    /// Residual ε = z ⊖ h(x⁺).
    pub residual: Vec<f64>,
    /// `P_yy − R`.
    pub measurement_spread: Mat<f64>,
    /// `P_yy`.
    pub innovation_cov: Mat<f64>,
    /// `P_xy`.
    pub cross_cov: Mat<f64>,
    /// Gain K.
    pub gain: Mat<f64>,
    /// NIS.
    pub nis: f64,
    /// Log-likelihood.
    pub log_likelihood: f64,
    /// Whether a measurement was used.
    pub measured: bool,
    /// Repair of P in the prediction.
    pub predict_repair: Repair,
    /// Repair of P⁻ or P_yy in the update.
    pub update_repair: Repair,
}

impl DynStepRecord {
    fn new(n: usize, m: usize) -> Self {
        Self {
            prior_mean: vec![0.0; n],
            prior_cov: Mat::zeros(n, n),
            posterior_mean: vec![0.0; n],
            posterior_cov: Mat::zeros(n, n),
            predicted_measurement: vec![0.0; m],
            innovation: vec![0.0; m],
            residual: vec![0.0; m],
            measurement_spread: Mat::zeros(m, m),
            innovation_cov: Mat::zeros(m, m),
            cross_cov: Mat::zeros(n, m),
            gain: Mat::zeros(n, m),
            nis: 0.0,
            log_likelihood: 0.0,
            measured: false,
            predict_repair: Repair::None,
            update_repair: Repair::None,
        }
    }
}

/// Preallocated scratch.
struct Work {
    l: Mat<f64>,
    ly: Mat<f64>,
    pts: Mat<f64>,
    prop: Mat<f64>,
    dev: Mat<f64>,
    devw: Mat<f64>,
    zs: Mat<f64>,
    dz: Mat<f64>,
    pm: Mat<f64>,
    pyy: Mat<f64>,
    pxy: Mat<f64>,
    kt: Mat<f64>,
    xm: Vec<f64>,
    dx: Vec<f64>,
    xp: Vec<f64>,
    zm: Vec<f64>,
    nu: Vec<f64>,
    zp: Vec<f64>,
    res: Vec<f64>,
    rhs: Mat<f64>,
    eig_v: Mat<f64>,
    eig_a: Mat<f64>,
    buf: MemBuffer,
}

impl core::fmt::Debug for Work {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Work")
            .field("n", &self.l.nrows())
            .field("m", &self.ly.nrows())
            .finish_non_exhaustive()
    }
}

/// The run-time-sized additive UKF (eqs 14–18) on faer.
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
#[derive(Debug)]
pub struct DynUkf<X> {
    space: X,
    n: usize,
    m: usize,
    u_dim: usize,
    x: Vec<f64>,
    p: Mat<f64>,
    q: Mat<f64>,
    r: Mat<f64>,
    options: FilterOptions,
    wm: Vec<f64>,
    wc: Vec<f64>,
    gamma: f64,
    count: usize,
    fresh: bool,
    w: Work,
    record: DynStepRecord,
}

fn finite(v: &[f64], what: Quantity) -> Result<(), UkfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(UkfError::NonFinite(what))
    }
}

fn finite_mat(a: MatRef<'_, f64>, what: Quantity) -> Result<(), UkfError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if !a[(i, j)].is_finite() {
                return Err(UkfError::NonFinite(what));
            }
        }
    }
    Ok(())
}

fn symmetric(a: MatRef<'_, f64>, what: Quantity) -> Result<(), UkfError> {
    finite_mat(a, what)?;
    let (mut worst, mut big) = (0.0_f64, 1.0_f64);
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            worst = worst.max((a[(i, j)] - a[(j, i)]).abs());
            big = big.max(a[(i, j)].abs());
        }
    }
    if worst / big > 1e-9 {
        return Err(UkfError::NotSymmetric {
            what,
            asymmetry: worst / big,
        });
    }
    Ok(())
}

/// Lower Cholesky of `a` into `l` (strict upper zeroed); false if not PD.
fn llt_into(a: MatRef<'_, f64>, l: &mut Mat<f64>, buf: &mut MemBuffer) -> bool {
    l.copy_from(a);
    let ok = faer::linalg::cholesky::llt::factor::cholesky_in_place(
        l.as_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(buf),
        Default::default(),
    )
    .is_ok();
    let n = l.nrows();
    for j in 1..n {
        for i in 0..j {
            l[(i, j)] = 0.0;
        }
    }
    ok && (0..n).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0)
}

/// Factorise `a` under `policy` into `l` (in the workspace); `a` is replaced
/// by the repaired matrix when a repair happens.
fn factor(
    a: &mut Mat<f64>,
    l: &mut Mat<f64>,
    policy: CholeskyPolicy,
    what: Quantity,
    eig_a: &mut Mat<f64>,
    eig_v: &mut Mat<f64>,
    buf: &mut MemBuffer,
) -> Result<Repair, UkfError> {
    finite_mat(a.as_ref(), what)?;
    if llt_into(a.as_ref(), l, buf) {
        return Ok(Repair::None);
    }
    let n = a.nrows();
    // Symmetrize in place.
    for j in 0..n {
        for i in 0..j {
            let s = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = s;
            a[(j, i)] = s;
        }
    }
    match policy {
        CholeskyPolicy::Fail => Err(UkfError::NotPositiveDefinite(what)),
        CholeskyPolicy::Jitter {
            initial,
            growth,
            max_tries,
        } => {
            let mut scale = (0..n).map(|i| a[(i, i)].abs()).sum::<f64>() / n.max(1) as f64;
            if scale <= f64::MIN_POSITIVE {
                scale = f64::MIN_POSITIVE;
            }
            let mut eps = initial * scale;
            let mut added = 0.0;
            for _ in 0..max_tries {
                for i in 0..n {
                    a[(i, i)] += eps - added;
                }
                added = eps;
                if llt_into(a.as_ref(), l, buf) {
                    return Ok(Repair::Jitter { added: eps });
                }
                eps *= growth;
            }
            for i in 0..n {
                a[(i, i)] -= added;
            }
            Err(UkfError::NotPositiveDefinite(what))
        }
        CholeskyPolicy::NearestSpd { min_ratio } => {
            eig_a.copy_from(a.as_ref());
            crate::chol::jacobi_in_place(eig_a, eig_v, n);
            let lmax = (0..n)
                .map(|i| eig_a[(i, i)])
                .fold(f64::MIN_POSITIVE, f64::max);
            let floor = min_ratio * lmax;
            // a = V diag(max(λ, floor)) Vᵀ, built column by column without
            // temporaries: a_ij = Σ_k v_ik λ_k v_jk.
            for j in 0..n {
                for i in 0..n {
                    let mut s = 0.0;
                    for k in 0..n {
                        s += eig_v[(i, k)] * eig_a[(k, k)].max(floor) * eig_v[(j, k)];
                    }
                    a[(i, j)] = s;
                }
            }
            if llt_into(a.as_ref(), l, buf) {
                Ok(Repair::NearestSpd)
            } else {
                Err(UkfError::NotPositiveDefinite(what))
            }
        }
    }
}

impl<X: DynManifold> DynUkf<X> {
    /// A filter of state size `x0.len()`, measurement size `r.nrows()`, input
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
        for (rows, cols) in [(p0.nrows(), p0.ncols()), (q.nrows(), q.ncols())] {
            if rows != n || cols != n {
                return Err(UkfError::DimensionMismatch {
                    expected: n,
                    found: rows.max(cols),
                });
            }
        }
        if r.ncols() != m {
            return Err(UkfError::DimensionMismatch {
                expected: m,
                found: r.ncols(),
            });
        }
        finite(x0, Quantity::State)?;
        symmetric(p0.as_ref(), Quantity::StateCovariance)?;
        symmetric(q.as_ref(), Quantity::ProcessNoise)?;
        symmetric(r.as_ref(), Quantity::MeasurementNoise)?;
        options.cholesky.validate()?;
        let count = options.family.num_points(n);
        let (wm, wc, gamma) = weights(&options.family, n, count)?;
        let big = n.max(m);
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            big,
            Par::Seq,
            Default::default(),
        );
        let mut w = Work {
            l: Mat::zeros(n, n),
            ly: Mat::zeros(m, m),
            pts: Mat::zeros(n, count),
            prop: Mat::zeros(n, count),
            dev: Mat::zeros(n, count),
            devw: Mat::zeros(n, count),
            zs: Mat::zeros(m, count),
            dz: Mat::zeros(m, count),
            pm: Mat::zeros(n, n),
            pyy: Mat::zeros(m, m),
            pxy: Mat::zeros(n, m),
            kt: Mat::zeros(m, n),
            xm: vec![0.0; n],
            dx: vec![0.0; n],
            xp: vec![0.0; n],
            zm: vec![0.0; m],
            nu: vec![0.0; m],
            zp: vec![0.0; m],
            res: vec![0.0; m],
            rhs: Mat::zeros(m, 1),
            eig_v: Mat::zeros(big, big),
            eig_a: Mat::zeros(big, big),
            buf: MemBuffer::new(req),
        };
        // P0 and R must be PD, Q PSD.
        let mut t = p0.clone();
        if !llt_into(t.as_ref(), &mut w.l, &mut w.buf) {
            return Err(UkfError::NotPositiveDefinite(Quantity::StateCovariance));
        }
        t = r.clone();
        if !llt_into(t.as_ref(), &mut w.ly, &mut w.buf) {
            return Err(UkfError::NotPositiveDefinite(Quantity::MeasurementNoise));
        }
        let mut tq = q.clone();
        let tau = (1e-12 * (0..n).map(|i| q[(i, i)].abs()).sum::<f64>() / n.max(1) as f64)
            .max(f64::MIN_POSITIVE);
        for i in 0..n {
            tq[(i, i)] += tau;
        }
        if !llt_into(tq.as_ref(), &mut w.l, &mut w.buf) {
            return Err(UkfError::NotPositiveDefinite(Quantity::ProcessNoise));
        }
        // Touch the GEMM paths once with the workspace's shapes, so any
        // lazily created (thread-local) packing buffer of the matmul kernels
        // is allocated here and not in the first step.
        lower_product(
            &mut w.pm,
            Accum::Replace,
            w.devw.as_ref(),
            w.dev.transpose(),
            1.0,
        );
        lower_product(
            &mut w.pyy,
            Accum::Replace,
            w.zs.as_ref(),
            w.dz.transpose(),
            1.0,
        );
        lower_product(&mut w.pm, Accum::Add, w.pxy.as_ref(), w.kt.as_ref(), -1.0);
        faer::linalg::matmul::matmul(
            w.pxy.as_mut(),
            Accum::Replace,
            w.devw.as_ref(),
            w.dz.transpose(),
            1.0,
            Par::Seq,
        );
        let mut record = DynStepRecord::new(n, m);
        record.prior_mean.copy_from_slice(x0);
        record.posterior_mean.copy_from_slice(x0);
        record.prior_cov.copy_from(p0.as_ref());
        record.posterior_cov.copy_from(p0.as_ref());
        Ok(Self {
            space,
            n,
            m,
            u_dim,
            x: x0.to_vec(),
            p: p0,
            q,
            r,
            options,
            wm,
            wc,
            gamma,
            count,
            fresh: false,
            w,
            record,
        })
    }

    /// State mean.
    pub fn state(&self) -> &[f64] {
        &self.x
    }
    /// State covariance.
    pub fn covariance(&self) -> MatRef<'_, f64> {
        self.p.as_ref()
    }
    /// The last step's record.
    pub fn last_step(&self) -> &DynStepRecord {
        &self.record
    }

    /// Factorise P (under the policy; the filter's P is not changed) and
    /// draw the sigma points from it.
    fn draw(&mut self) -> Result<Repair, UkfError> {
        self.w.pm.copy_from(self.p.as_ref());
        let w = &mut self.w;
        let rep = factor(
            &mut w.pm,
            &mut w.l,
            self.options.cholesky,
            Quantity::StateCovariance,
            &mut w.eig_a,
            &mut w.eig_v,
            &mut w.buf,
        )?;
        self.sigma_points();
        Ok(rep)
    }

    fn sigma_points(&mut self) {
        let (n, g) = (self.n, self.gamma);
        let w = &mut self.w;
        let col = |j: usize, sign: f64, k: usize, w: &mut Work, space: &X| {
            for i in 0..n {
                w.dx[i] = sign * g * w.l[(i, k)];
            }
            space.add(&self.x, &w.dx, w.pts.col_as_slice_mut(j));
        };
        match self.options.family {
            SigmaFamily::SphericalCubature => {
                for k in 0..n {
                    col(k, 1.0, k, w, &self.space);
                    col(n + k, -1.0, k, w, &self.space);
                }
            }
            SigmaFamily::Simplex => {
                for c in 0..=n {
                    for i in 0..n {
                        let mut s = 0.0;
                        for d in 1..=n {
                            s += w.l[(i, d - 1)] * crate::sigma::simplex_entry(n, d, c);
                        }
                        w.dx[i] = g * s;
                    }
                    self.space.add(&self.x, &w.dx, w.pts.col_as_slice_mut(c));
                }
            }
            _ => {
                w.pts.col_as_slice_mut(0).copy_from_slice(&self.x);
                for k in 0..n {
                    col(1 + k, 1.0, k, w, &self.space);
                    col(1 + n + k, -1.0, k, w, &self.space);
                }
            }
        }
    }

    /// Prediction (eqs 14–15).
    ///
    /// # Errors
    ///
    /// As [`Ukf::predict`](crate::Ukf::predict), plus a wrong input length.
    pub fn predict<F: DynProcessModel + ?Sized>(
        &mut self,
        f: &F,
        u: &[f64],
        dt: f64,
    ) -> Result<&DynStepRecord, UkfError> {
        crate::record::check_dt(dt)?;
        if u.len() != self.u_dim {
            return Err(UkfError::DimensionMismatch {
                expected: self.u_dim,
                found: u.len(),
            });
        }
        finite(u, Quantity::Input)?;
        let count = self.count;
        let rep = self.draw()?;
        for j in 0..count {
            let (pts, prop) = (&self.w.pts, &mut self.w.prop);
            f.transition(pts.col_as_slice(j), u, dt, prop.col_as_slice_mut(j));
            finite(prop.col_as_slice(j), Quantity::ProcessModelOutput)?;
        }
        // Mean, deviations, P⁻ = dev diag(wc) devᵀ + Q.
        let w = &mut self.w;
        self.space.mean(w.prop.as_ref(), &self.wm, count, &mut w.xm);
        for j in 0..count {
            self.space
                .residual(w.prop.col_as_slice(j), &w.xm, w.dev.col_as_slice_mut(j));
        }
        scale_columns(&mut w.devw, &w.dev, &self.wc, count);
        w.pm.copy_from(self.q.as_ref());
        lower_product(
            &mut w.pm,
            Accum::Add,
            w.devw.as_ref(),
            w.dev.transpose(),
            1.0,
        );
        finite(&w.xm, Quantity::ProcessModelOutput)?;
        finite_mat(w.pm.as_ref(), Quantity::StateCovariance)?;
        self.x.copy_from_slice(&w.xm);
        self.p.copy_from(w.pm.as_ref());
        let rec = &mut self.record;
        rec.prior_mean.copy_from_slice(&self.x);
        rec.posterior_mean.copy_from_slice(&self.x);
        rec.prior_cov.copy_from(self.p.as_ref());
        rec.posterior_cov.copy_from(self.p.as_ref());
        rec.predict_repair = rep;
        rec.update_repair = Repair::None;
        rec.measured = false;
        self.fresh = true;
        Ok(&self.record)
    }

    /// Measurement update (eq 18) with the filter's R.
    ///
    /// # Errors
    ///
    /// As [`Ukf::update_with`](crate::Ukf::update_with), plus wrong lengths.
    pub fn update<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: &[f64],
        u: &[f64],
    ) -> Result<&DynStepRecord, UkfError> {
        let (m, count) = (self.m, self.count);
        if z.len() != m {
            return Err(UkfError::DimensionMismatch {
                expected: m,
                found: z.len(),
            });
        }
        if u.len() != self.u_dim {
            return Err(UkfError::DimensionMismatch {
                expected: self.u_dim,
                found: u.len(),
            });
        }
        finite(z, Quantity::Measurement)?;
        finite(u, Quantity::Input)?;
        let mut rep = Repair::None;
        let reuse = self.fresh && self.options.redraw == SigmaRedraw::Reuse;
        if reuse {
            let (prop, pts) = (&self.w.prop, &mut self.w.pts);
            pts.copy_from(prop.as_ref());
        } else {
            rep = self.draw()?;
        }
        for j in 0..count {
            let (pts, zs) = (&self.w.pts, &mut self.w.zs);
            h.measure(pts.col_as_slice(j), u, zs.col_as_slice_mut(j));
            finite(zs.col_as_slice(j), Quantity::MeasurementModelOutput)?;
        }
        let w = &mut self.w;
        h.mean(w.zs.as_ref(), &self.wm, count, &mut w.zm);
        for j in 0..count {
            h.residual(w.zs.col_as_slice(j), &w.zm, w.dz.col_as_slice_mut(j));
            self.space
                .residual(w.pts.col_as_slice(j), &self.x, w.dev.col_as_slice_mut(j));
        }
        scale_columns(&mut w.devw, &w.dev, &self.wc, count);
        // spread = Σ wc dz dzᵀ (weights folded into `zs`, no longer needed),
        // P_yy = spread + R, P_xy = devw dzᵀ.
        scale_columns(&mut w.zs, &w.dz, &self.wc, count);
        lower_product(
            &mut w.pyy,
            Accum::Replace,
            w.zs.as_ref(),
            w.dz.transpose(),
            1.0,
        );
        self.record.measurement_spread.copy_from(w.pyy.as_ref());
        for b in 0..m {
            for a in 0..m {
                w.pyy[(a, b)] += self.r[(a, b)];
            }
        }
        faer::linalg::matmul::matmul(
            w.pxy.as_mut(),
            Accum::Replace,
            w.devw.as_ref(),
            w.dz.transpose(),
            1.0,
            Par::Seq,
        );
        let rep_y = factor(
            &mut w.pyy,
            &mut w.ly,
            self.options.cholesky,
            Quantity::InnovationCovariance,
            &mut w.eig_a,
            &mut w.eig_v,
            &mut w.buf,
        )?;
        // Kᵀ = P_yy⁻¹ P_xyᵀ.
        w.kt.copy_from(w.pxy.transpose());
        faer::linalg::cholesky::llt::solve::solve_in_place(
            w.ly.as_ref(),
            w.kt.as_mut(),
            Par::Seq,
            MemStack::new(&mut []),
        );
        // ν, x⁺ = x ⊕ K ν.
        h.residual(z, &w.zm, &mut w.nu);
        for (i, d) in w.dx.iter_mut().enumerate() {
            *d =
                w.kt.col_as_slice(i)
                    .iter()
                    .zip(&w.nu)
                    .map(|(k, v)| k * v)
                    .sum();
        }
        self.space.add(&self.x, &w.dx, &mut w.xp);
        // P⁺ = P⁻ − P_xy Kᵀ.
        w.pm.copy_from(self.p.as_ref());
        lower_product(&mut w.pm, Accum::Add, w.pxy.as_ref(), w.kt.as_ref(), -1.0);
        // NIS via L_y⁻¹ ν.
        for a in 0..m {
            w.rhs[(a, 0)] = w.nu[a];
        }
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            w.ly.as_ref(),
            w.rhs.as_mut(),
            Par::Seq,
        );
        let nis: f64 = (0..m).map(|a| w.rhs[(a, 0)] * w.rhs[(a, 0)]).sum();
        let ln_det: f64 = (0..m).map(|a| 2.0 * crate::math::ln(w.ly[(a, a)])).sum();
        // Residual at the posterior mean.
        h.measure(&w.xp, u, &mut w.zp);
        finite(&w.xp, Quantity::State)?;
        finite_mat(w.pm.as_ref(), Quantity::StateCovariance)?;
        finite(&w.zp, Quantity::MeasurementModelOutput)?;
        h.residual(z, &w.zp, &mut w.res);
        // Commit.
        let rec = &mut self.record;
        rec.prior_mean.copy_from_slice(&self.x);
        rec.prior_cov.copy_from(self.p.as_ref());
        rec.residual.copy_from_slice(&w.res);
        rec.innovation.copy_from_slice(&w.nu);
        rec.predicted_measurement.copy_from_slice(&w.zm);
        rec.innovation_cov.copy_from(w.pyy.as_ref());
        rec.cross_cov.copy_from(w.pxy.as_ref());
        rec.gain.copy_from(w.kt.transpose());
        rec.nis = nis;
        rec.log_likelihood = -0.5 * (nis + m as f64 * LN_2PI + ln_det);
        rec.measured = true;
        rec.update_repair = rep.or(rep_y);
        self.x.copy_from_slice(&w.xp);
        self.p.copy_from(w.pm.as_ref());
        rec.posterior_mean.copy_from_slice(&self.x);
        rec.posterior_cov.copy_from(self.p.as_ref());
        self.fresh = false;
        Ok(&self.record)
    }
}

/// `dst (+)= alpha · lhs · rhs` for a product known to be symmetric: only
/// the lower triangle is computed (half the flops of a full GEMM), then
/// mirrored into the upper one.
fn lower_product(
    dst: &mut Mat<f64>,
    accum: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    matmul(
        dst.as_mut(),
        BlockStructure::TriangularLower,
        accum,
        lhs,
        BlockStructure::Rectangular,
        rhs,
        BlockStructure::Rectangular,
        alpha,
        Par::Seq,
    );
    let n = dst.nrows();
    for j in 0..n {
        for i in 0..j {
            dst[(i, j)] = dst[(j, i)];
        }
    }
}

/// Weights of a family at run-time dimension `n`
/// ([`SigmaFamily::fill_weights`], shared with the static filters).
fn weights(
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

#[cfg(test)]
mod tests {
    use super::*;

    fn indefinite() -> Mat<f64> {
        // Eigenvalues ≈ 4.56, 1.0, −0.56 (as in `chol::tests`).
        let v = [[2.0, 1.0, 1.0], [1.0, 2.0, 2.0], [1.0, 2.0, 1.0]];
        Mat::from_fn(3, 3, |i, j| v[i][j])
    }

    #[test]
    fn every_cholesky_policy_on_an_indefinite_matrix() {
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            3,
            Par::Seq,
            Default::default(),
        );
        let mut buf = MemBuffer::new(req);
        let (mut l, mut ea, mut ev) = (Mat::zeros(3, 3), Mat::zeros(3, 3), Mat::zeros(3, 3));
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::Fail,
            Quantity::InnovationCovariance,
            &mut ea,
            &mut ev,
            &mut buf,
        );
        assert_eq!(
            r,
            Err(UkfError::NotPositiveDefinite(
                Quantity::InnovationCovariance
            ))
        );
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::JITTER,
            Quantity::InnovationCovariance,
            &mut ea,
            &mut ev,
            &mut buf,
        )
        .unwrap();
        assert!(matches!(r, Repair::Jitter { added } if added > 0.56));
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::NEAREST_SPD,
            Quantity::InnovationCovariance,
            &mut ea,
            &mut ev,
            &mut buf,
        )
        .unwrap();
        assert_eq!(r, Repair::NearestSpd);
        // L Lᵀ reproduces the repaired matrix, which is the Higham
        // projection: at Frobenius distance |λ_min| ≈ 0.56 from the input.
        let mut llt = Mat::<f64>::zeros(3, 3);
        faer::linalg::matmul::matmul(
            llt.as_mut(),
            Accum::Replace,
            l.as_ref(),
            l.transpose(),
            1.0,
            Par::Seq,
        );
        let (mut d2, mut e2) = (0.0, 0.0);
        let orig = indefinite();
        for j in 0..3 {
            for i in 0..3 {
                d2 += (llt[(i, j)] - a[(i, j)]).powi(2);
                e2 += (a[(i, j)] - orig[(i, j)]).powi(2);
            }
        }
        assert!(d2.sqrt() < 1e-9, "{d2}");
        let lmin = crate::chol::symmetric_eigen(&nalgebra::Matrix3::from_fn(|i, j| orig[(i, j)]))
            .0
            .min();
        assert!((e2.sqrt() + lmin).abs() < 1e-6, "{} vs {lmin}", e2.sqrt());
    }
}
