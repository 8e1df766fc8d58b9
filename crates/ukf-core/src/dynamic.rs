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

use nalgebra::SMatrix;

use crate::chol::{CholeskyPolicy, PolicyMatrix, Repair, apply_policy};
use crate::error::{Quantity, UkfError};
use crate::filter::{Sensor, SigmaFilter};
use crate::model::{Manifold, MeasurementModel, ProcessModel};
use crate::options::{FilterOptions, SigmaRedraw};
use crate::record::{Records, StepRecord};
use crate::sigma::{Offset, SigmaFamily};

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
    /// `p₀ ⊕ Σ wᵢ (pᵢ ⊖ p₀)`: the mean in the tangent space at the first
    /// point through the static hooks, which is the linear mean for linear
    /// hooks and the wrapped mean for angles (as [`crate::mean_with_angles`]).
    fn mean(&self, points: MatRef<'_, f64>, weights: &[f64], count: usize, out: &mut [f64]) {
        let col = |j: usize| SVector::<f64, M>::from_fn(|i, _| points[(i, j)]);
        if count == 0 {
            out.fill(0.0);
            return;
        }
        let p0 = col(0);
        let mut acc = SVector::<f64, M>::zeros();
        for (j, w) in weights.iter().enumerate().take(count).skip(1) {
            acc += self.0.residual(&col(j), &p0) * *w;
        }
        out.copy_from_slice(self.0.add(&p0, &acc).as_slice());
    }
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
    /// The `Q` of the last prediction.
    pub process_noise: Mat<f64>,
    /// The `R` of this update.
    pub measurement_noise: Mat<f64>,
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
            process_noise: Mat::zeros(n, n),
            measurement_noise: Mat::zeros(m, m),
            nis: 0.0,
            log_likelihood: 0.0,
            measured: false,
            predict_repair: Repair::None,
            update_repair: Repair::None,
        }
    }

    /// Copy into a static record of the same sizes.
    fn to_static<const N: usize, const K: usize>(&self, out: &mut StepRecord<N, K>) {
        let v = |s: &[f64]| SVector::<f64, N>::from_column_slice(s);
        let w = |s: &[f64]| SVector::<f64, K>::from_column_slice(s);
        out.prior_mean = v(&self.prior_mean);
        out.posterior_mean = v(&self.posterior_mean);
        out.prior_cov = load_mat(self.prior_cov.as_ref());
        out.posterior_cov = load_mat(self.posterior_cov.as_ref());
        out.predicted_measurement = w(&self.predicted_measurement);
        out.innovation = w(&self.innovation);
        out.residual = w(&self.residual);
        out.measurement_spread = load_mat(self.measurement_spread.as_ref());
        out.innovation_cov = load_mat(self.innovation_cov.as_ref());
        out.cross_cov = load_mat(self.cross_cov.as_ref());
        out.gain = load_mat(self.gain.as_ref());
        out.process_noise = load_mat(self.process_noise.as_ref());
        out.measurement_noise = load_mat(self.measurement_noise.as_ref());
        out.nis = self.nis;
        out.log_likelihood = self.log_likelihood;
        out.measured = self.measured;
        out.predict_repair = self.predict_repair;
        out.update_repair = self.update_repair;
    }
}

fn load_mat<const R: usize, const C: usize>(m: MatRef<'_, f64>) -> SMatrix<f64, R, C> {
    SMatrix::<f64, R, C>::from_fn(|i, j| m[(i, j)])
}

fn as_faer<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(m.as_slice(), R, C)
}

/// The state side's scratch (sizes n and the point count).
struct StateWork {
    l: Mat<f64>,
    pts: Mat<f64>,
    prop: Mat<f64>,
    dev: Mat<f64>,
    devw: Mat<f64>,
    pm: Mat<f64>,
    xm: Vec<f64>,
    dx: Vec<f64>,
    eig: Eigen,
}

/// Scratch of the eigen decomposition of the nearest-SPD repair, and the
/// Cholesky's stack, for one dimension.
struct Eigen {
    a: Mat<f64>,
    v: Mat<f64>,
    buf: MemBuffer,
}

impl Eigen {
    fn new(d: usize) -> Self {
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            d,
            Par::Seq,
            Default::default(),
        );
        Self {
            a: Mat::zeros(d, d),
            v: Mat::zeros(d, d),
            buf: MemBuffer::new(req),
        }
    }
}

/// One sensor dimension's scratch and record; `r` is the `R` of the update
/// in progress.
struct Channel {
    r: Mat<f64>,
    ly: Mat<f64>,
    zs: Mat<f64>,
    dz: Mat<f64>,
    pyy: Mat<f64>,
    spread: Mat<f64>,
    pxy: Mat<f64>,
    kt: Mat<f64>,
    pp: Mat<f64>,
    zm: Vec<f64>,
    nu: Vec<f64>,
    zp: Vec<f64>,
    xp: Vec<f64>,
    dx: Vec<f64>,
    eig: Eigen,
    record: DynStepRecord,
}

impl Channel {
    fn new(n: usize, m: usize, count: usize) -> Self {
        let mut c = Self {
            r: Mat::zeros(m, m),
            ly: Mat::zeros(m, m),
            zs: Mat::zeros(m, count),
            dz: Mat::zeros(m, count),
            pyy: Mat::zeros(m, m),
            spread: Mat::zeros(m, m),
            pxy: Mat::zeros(n, m),
            kt: Mat::zeros(m, n),
            pp: Mat::zeros(n, n),
            zm: vec![0.0; m],
            nu: vec![0.0; m],
            zp: vec![0.0; m],
            xp: vec![0.0; n],
            dx: vec![0.0; n],
            eig: Eigen::new(m),
            record: DynStepRecord::new(n, m),
        };
        // Touch the GEMM paths once with these shapes, so any lazily created
        // (thread-local) packing buffer of the matmul kernels is allocated
        // here and not in the first step.
        let devw = Mat::<f64>::zeros(n, count);
        lower_product(
            &mut c.pyy,
            Accum::Replace,
            c.zs.as_ref(),
            c.dz.transpose(),
            1.0,
        );
        lower_product(&mut c.pp, Accum::Add, c.pxy.as_ref(), c.kt.as_ref(), -1.0);
        faer::linalg::matmul::matmul(
            c.pxy.as_mut(),
            Accum::Replace,
            devw.as_ref(),
            c.dz.transpose(),
            1.0,
            Par::Seq,
        );
        c
    }
    fn dim(&self) -> usize {
        self.r.nrows()
    }
}

impl core::fmt::Debug for Channel {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Channel")
            .field("m", &self.dim())
            .finish_non_exhaustive()
    }
}

/// The state side of the filter: mean, covariance, noise, weights.
struct DynState<X> {
    space: X,
    n: usize,
    u_dim: usize,
    x: Vec<f64>,
    p: Mat<f64>,
    q: Mat<f64>,
    options: FilterOptions,
    wm: Vec<f64>,
    wc: Vec<f64>,
    gamma: f64,
    count: usize,
    fresh: bool,
    w: StateWork,
}

impl<X> core::fmt::Debug for DynState<X> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DynState")
            .field("n", &self.n)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

/// The run-time-sized additive UKF (eqs 14–18) on faer.
///
/// Its own sensor has dimension `r.nrows()`; other sensors of any dimension
/// are fused with [`update_sensor`](Self::update_sensor) after their
/// workspace is reserved with [`reserve_sensor`](Self::reserve_sensor).
/// [`Fixed`] gives it the [`SigmaFilter`] interface.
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
    st: DynState<X>,
    /// The own sensor's `R`.
    own_r: Mat<f64>,
    own: Channel,
    others: Vec<Channel>,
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

fn square(a: MatRef<'_, f64>, d: usize) -> Result<(), UkfError> {
    if a.nrows() != d || a.ncols() != d {
        return Err(UkfError::DimensionMismatch {
            expected: d,
            found: if a.nrows() != d { a.nrows() } else { a.ncols() },
        });
    }
    Ok(())
}

fn length(v: &[f64], d: usize) -> Result<(), UkfError> {
    if v.len() != d {
        return Err(UkfError::DimensionMismatch {
            expected: d,
            found: v.len(),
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

/// A faer matrix, its factor and the repair scratch, for [`apply_policy`].
struct FaerPolicy<'a> {
    a: &'a mut Mat<f64>,
    l: &'a mut Mat<f64>,
    eig: &'a mut Eigen,
}

impl PolicyMatrix for FaerPolicy<'_> {
    fn dim(&self) -> usize {
        self.a.nrows()
    }
    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[(i, j)]
    }
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[(i, j)] = v;
    }
    fn try_factor(&mut self) -> bool {
        llt_into(self.a.as_ref(), self.l, &mut self.eig.buf)
    }
    fn project_spd(&mut self, min_ratio: f64) {
        let n = self.a.nrows();
        let e = &mut *self.eig;
        e.a.copy_from(self.a.as_ref());
        crate::chol::jacobi_in_place(&mut e.a, &mut e.v, n);
        let lmax = (0..n)
            .map(|i| e.a[(i, i)])
            .fold(f64::MIN_POSITIVE, f64::max);
        let floor = min_ratio * lmax;
        // a = V diag(max(λ, floor)) Vᵀ without temporaries.
        for j in 0..n {
            for i in 0..n {
                let mut s = 0.0;
                for k in 0..n {
                    s += e.v[(i, k)] * e.a[(k, k)].max(floor) * e.v[(j, k)];
                }
                self.a[(i, j)] = s;
            }
        }
    }
}

/// Factorise `a` under `policy` into `l`; `a` holds the repaired matrix when
/// a repair happens.
fn factor(
    a: &mut Mat<f64>,
    l: &mut Mat<f64>,
    policy: CholeskyPolicy,
    what: Quantity,
    eig: &mut Eigen,
) -> Result<Repair, UkfError> {
    apply_policy(&mut FaerPolicy { a, l, eig }, policy, what)
}

impl<X: DynManifold> DynState<X> {
    /// Factorise P (under the policy; P itself is not changed) and draw the
    /// sigma points from it.
    fn draw(&mut self) -> Result<Repair, UkfError> {
        let w = &mut self.w;
        w.pm.copy_from(self.p.as_ref());
        let rep = factor(
            &mut w.pm,
            &mut w.l,
            self.options.cholesky,
            Quantity::StateCovariance,
            &mut w.eig,
        )?;
        let (n, g) = (self.n, self.gamma);
        for c in 0..self.count {
            match self.options.family.offset(n, c) {
                Offset::Centre => {
                    w.pts.col_as_slice_mut(c).copy_from_slice(&self.x);
                    continue;
                }
                Offset::Column { k, sign } => {
                    for i in 0..n {
                        w.dx[i] = w.l[(i, k)] * (sign * g);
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
        Ok(rep)
    }

    /// The points the update maps: the propagated ones (reuse) or fresh ones.
    fn update_points(&mut self) -> Result<Repair, UkfError> {
        if self.fresh && self.options.redraw == SigmaRedraw::Reuse {
            let w = &mut self.w;
            w.pts.copy_from(w.prop.as_ref());
            Ok(Repair::None)
        } else {
            self.draw()
        }
    }

    /// Map the points through `h` into `c.zs`, and the weighted deviations:
    /// `c.dz` (measurement), `w.dev`/`w.devw` (state), `c.spread`.
    fn measure_points<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        u: &[f64],
        c: &mut Channel,
    ) -> Result<(), UkfError> {
        let count = self.count;
        let w = &mut self.w;
        for j in 0..count {
            h.measure(w.pts.col_as_slice(j), u, c.zs.col_as_slice_mut(j));
            finite(c.zs.col_as_slice(j), Quantity::MeasurementModelOutput)?;
        }
        h.mean(c.zs.as_ref(), &self.wm, count, &mut c.zm);
        for j in 0..count {
            h.residual(c.zs.col_as_slice(j), &c.zm, c.dz.col_as_slice_mut(j));
            self.space
                .residual(w.pts.col_as_slice(j), &self.x, w.dev.col_as_slice_mut(j));
        }
        scale_columns(&mut w.devw, &w.dev, &self.wc, count);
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
    fn correct<H: DynMeasurementModel + ?Sized>(
        &mut self,
        h: &H,
        z: &[f64],
        u: &[f64],
        c: &mut Channel,
        predict_repair: Repair,
    ) -> Result<(), UkfError> {
        let m = c.dim();
        let rep = self.update_points()?;
        self.measure_points(h, u, c)?;
        c.pyy.copy_from(c.spread.as_ref());
        for b in 0..m {
            for a in 0..m {
                c.pyy[(a, b)] += c.r[(a, b)];
            }
        }
        faer::linalg::matmul::matmul(
            c.pxy.as_mut(),
            Accum::Replace,
            self.w.devw.as_ref(),
            c.dz.transpose(),
            1.0,
            Par::Seq,
        );
        let rep_y = factor(
            &mut c.pyy,
            &mut c.ly,
            self.options.cholesky,
            Quantity::InnovationCovariance,
            &mut c.eig,
        )?;
        // Kᵀ = P_yy⁻¹ P_xyᵀ.
        c.kt.copy_from(c.pxy.transpose());
        faer::linalg::cholesky::llt::solve::solve_in_place(
            c.ly.as_ref(),
            c.kt.as_mut(),
            Par::Seq,
            MemStack::new(&mut []),
        );
        // ν, x⁺ = x ⊕ K ν.
        h.residual(z, &c.zm, &mut c.nu);
        for (i, d) in c.dx.iter_mut().enumerate() {
            *d =
                c.kt.col_as_slice(i)
                    .iter()
                    .zip(&c.nu)
                    .map(|(k, v)| k * v)
                    .sum();
        }
        self.space.add(&self.x, &c.dx, &mut c.xp);
        // P⁺ = P⁻ − P_xy Kᵀ.
        c.pp.copy_from(self.p.as_ref());
        lower_product(&mut c.pp, Accum::Add, c.pxy.as_ref(), c.kt.as_ref(), -1.0);
        let (nis, ll) = crate::likelihood::nis_and_loglik_of(&c.ly, &c.nu, &mut c.zp);
        h.measure(&c.xp, u, &mut c.zp);
        finite(&c.xp, Quantity::State)?;
        finite_mat(c.pp.as_ref(), Quantity::StateCovariance)?;
        finite(&c.zp, Quantity::MeasurementModelOutput)?;
        // Commit: nothing above changed the filter or the record.
        let rec = &mut c.record;
        h.residual(z, &c.zp, &mut rec.residual);
        rec.prior_mean.copy_from_slice(&self.x);
        rec.prior_cov.copy_from(self.p.as_ref());
        rec.innovation.copy_from_slice(&c.nu);
        rec.predicted_measurement.copy_from_slice(&c.zm);
        rec.measurement_spread.copy_from(c.spread.as_ref());
        rec.innovation_cov.copy_from(c.pyy.as_ref());
        rec.cross_cov.copy_from(c.pxy.as_ref());
        rec.gain.copy_from(c.kt.transpose());
        rec.process_noise.copy_from(self.q.as_ref());
        rec.measurement_noise.copy_from(c.r.as_ref());
        rec.nis = nis;
        rec.log_likelihood = ll;
        rec.measured = true;
        rec.predict_repair = predict_repair;
        rec.update_repair = rep.or(rep_y);
        self.x.copy_from_slice(&c.xp);
        self.p.copy_from(c.pp.as_ref());
        rec.posterior_mean.copy_from_slice(&self.x);
        rec.posterior_cov.copy_from(self.p.as_ref());
        self.fresh = false;
        Ok(())
    }

    /// A missing measurement: the record says so, the estimate stays.
    fn skip(&mut self, rec: &mut DynStepRecord) {
        self.fresh = false;
        rec.prior_mean.copy_from_slice(&self.x);
        rec.prior_cov.copy_from(self.p.as_ref());
        rec.posterior_mean.copy_from_slice(&self.x);
        rec.posterior_cov.copy_from(self.p.as_ref());
        rec.innovation.fill(0.0);
        rec.residual.fill(0.0);
        rec.gain.fill(0.0);
        rec.nis = 0.0;
        rec.log_likelihood = 0.0;
        rec.measured = false;
        rec.update_repair = Repair::None;
    }

    fn check_update(&self, z: Option<&[f64]>, u: &[f64], m: usize) -> Result<(), UkfError> {
        length(u, self.u_dim)?;
        finite(u, Quantity::Input)?;
        if let Some(z) = z {
            length(z, m)?;
            finite(z, Quantity::Measurement)?;
        }
        Ok(())
    }
}

/// Validate a noise matrix of dimension `d` (`pd`: positive definite, else
/// PSD) into `dst`, using `l` and `buf` as scratch.
fn install_noise(
    src: MatRef<'_, f64>,
    d: usize,
    pd: bool,
    what: Quantity,
    dst: &mut Mat<f64>,
    l: &mut Mat<f64>,
    eig: &mut Eigen,
) -> Result<(), UkfError> {
    square(src, d)?;
    symmetric(src, what)?;
    let t = &mut eig.a;
    t.copy_from(src);
    if !pd {
        let tau = (1e-12 * (0..d).map(|i| src[(i, i)].abs()).sum::<f64>() / d.max(1) as f64)
            .max(f64::MIN_POSITIVE);
        for i in 0..d {
            t[(i, i)] += tau;
        }
    }
    if !llt_into(t.as_ref(), l, &mut eig.buf) {
        return Err(UkfError::NotPositiveDefinite(what));
    }
    dst.copy_from(src);
    Ok(())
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
            options,
            wm,
            wc,
            gamma,
            count,
            fresh: false,
            w: StateWork {
                l: Mat::zeros(n, n),
                pts: Mat::zeros(n, count),
                prop: Mat::zeros(n, count),
                dev: Mat::zeros(n, count),
                devw: Mat::zeros(n, count),
                pm: Mat::zeros(n, n),
                xm: vec![0.0; n],
                dx: vec![0.0; n],
                eig: Eigen::new(n),
            },
        };
        let mut own = Channel::new(n, m, count);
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
        rec.prior_cov.copy_from(p0.as_ref());
        rec.posterior_cov.copy_from(p0.as_ref());
        Ok(Self {
            st,
            own_r,
            own,
            others: Vec::new(),
        })
    }

    /// Preallocate the workspace of another sensor of dimension `k`, so
    /// that [`update_sensor`](Self::update_sensor) with it allocates
    /// nothing. Reserving a dimension twice does nothing.
    pub fn reserve_sensor(&mut self, k: usize) {
        if !self.others.iter().any(|c| c.dim() == k) {
            self.others.push(Channel::new(self.st.n, k, self.st.count));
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
        install_noise(q, st.n, false, what, &mut st.q, &mut st.w.l, &mut st.w.eig)
    }

    /// Replace the own sensor's `R`.
    ///
    /// # Errors
    ///
    /// Unless `r` is `m × m`, finite, symmetric and positive definite.
    pub fn set_measurement_noise(&mut self, r: MatRef<'_, f64>) -> Result<(), UkfError> {
        let (c, m) = (&mut self.own, self.own_r.nrows());
        let what = Quantity::MeasurementNoise;
        install_noise(r, m, true, what, &mut self.own_r, &mut c.ly, &mut c.eig)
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
    /// As [`SigmaFilter::predict`], plus a wrong input length.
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
        st.space.mean(w.prop.as_ref(), &st.wm, count, &mut w.xm);
        for j in 0..count {
            st.space
                .residual(w.prop.col_as_slice(j), &w.xm, w.dev.col_as_slice_mut(j));
        }
        scale_columns(&mut w.devw, &w.dev, &st.wc, count);
        w.pm.copy_from(st.q.as_ref());
        lower_product(
            &mut w.pm,
            Accum::Add,
            w.devw.as_ref(),
            w.dev.transpose(),
            1.0,
        );
        finite(&w.xm, Quantity::ProcessModelOutput)?;
        finite_mat(w.pm.as_ref(), Quantity::StateCovariance)?;
        st.x.copy_from_slice(&w.xm);
        st.p.copy_from(w.pm.as_ref());
        st.fresh = true;
        let rec = &mut self.own.record;
        rec.prior_mean.copy_from_slice(&st.x);
        rec.posterior_mean.copy_from_slice(&st.x);
        rec.prior_cov.copy_from(st.p.as_ref());
        rec.posterior_cov.copy_from(st.p.as_ref());
        rec.process_noise.copy_from(st.q.as_ref());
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
    /// As [`SigmaFilter::update_with`], plus wrong lengths. The filter and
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
            Some(r) => {
                let what = Quantity::MeasurementNoise;
                install_noise(r, m, true, what, &mut c.r, &mut c.ly, &mut c.eig)?;
            }
            None => c.r.copy_from(self.own_r.as_ref()),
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
            c.record.process_noise.copy_from(self.st.q.as_ref());
            c.record.predict_repair = self.own.record.predict_repair;
            return Ok(&self.others[i].record);
        };
        let what = Quantity::MeasurementNoise;
        install_noise(r, k, true, what, &mut c.r, &mut c.ly, &mut c.eig)?;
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
    fn spread_into<H: DynMeasurementModel + ?Sized>(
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

/// A [`DynUkf`] whose sizes were checked once against `N` (state), `M`
/// (own sensor) and `U` (input), so that it implements [`SigmaFilter`] with
/// the static models and records of the other filters. The state hooks `X`
/// stay dynamic (e.g. [`DynAngles`], or any static [`Manifold`] through
/// [`StaticModel`]).
///
/// The first update with a sensor of a new dimension reserves its
/// workspace; call [`DynUkf::reserve_sensor`] before wrapping to keep every
/// step allocation-free.
///
/// # Example
///
/// ```
/// use faer::Mat;
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::dynamic::{DynEuclidean, DynUkf, Fixed};
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter};
/// struct Walk;
/// impl Manifold<1> for Walk {}
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// impl MeasurementModel<1, 1, 1> for Walk {
///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
/// }
/// let c = |v: f64| Mat::<f64>::from_fn(1, 1, |_, _| v);
/// let d = DynUkf::new(DynEuclidean, &[0.0], c(1.0), c(0.01), c(0.1), 1, FilterOptions::default())?;
/// let mut f = Fixed::<1, 1, 1, _>::new(d)?;
/// let u = SVector::<f64, 1>::zeros();
/// f.predict(&Walk, &u, 0.1)?;
/// let rec = f.update(&Walk, &SVector::<f64, 1>::new(1.0), &u)?;
/// assert!((rec.posterior_mean[0] - 1.01 / 1.11).abs() < 1e-12);
/// # Ok::<(), ukf_core::UkfError>(())
/// ```
#[derive(Debug)]
pub struct Fixed<const N: usize, const M: usize, const U: usize, X> {
    inner: DynUkf<X>,
    records: Records<N, M>,
}

impl<const N: usize, const M: usize, const U: usize, X: DynManifold> Fixed<N, M, U, X> {
    /// Wrap `inner` after checking its sizes.
    ///
    /// # Errors
    ///
    /// [`UkfError::DimensionMismatch`] unless the state, own-sensor and
    /// input sizes are `N`, `M` and `U`.
    pub fn new(inner: DynUkf<X>) -> Result<Self, UkfError> {
        for (expected, found) in [(N, inner.st.n), (M, inner.own.dim()), (U, inner.st.u_dim)] {
            if expected != found {
                return Err(UkfError::DimensionMismatch { expected, found });
            }
        }
        let mut records = Records::new(SVector::zeros(), SMatrix::zeros());
        inner.own.record.to_static(records.pending());
        records.commit();
        Ok(Self { inner, records })
    }
    /// Build the dynamic filter from static matrices (the sizes are then
    /// right by construction): as [`DynUkf::new`], then [`Fixed::new`].
    ///
    /// # Errors
    ///
    /// As [`DynUkf::new`].
    pub fn from_static(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        let own = |m: MatRef<'_, f64>| m.to_owned();
        let d = DynUkf::new(
            space,
            x0.as_slice(),
            own(as_faer(&p0)),
            own(as_faer(&q)),
            own(as_faer(&r)),
            U,
            options,
        )?;
        Self::new(d)
    }
    /// The dynamic filter.
    pub fn inner(&self) -> &DynUkf<X> {
        &self.inner
    }
    /// Unwrap.
    pub fn into_inner(self) -> DynUkf<X> {
        self.inner
    }
    /// Copy the own record into the static double buffer.
    fn sync(&mut self) -> &StepRecord<N, M> {
        self.inner.own.record.to_static(self.records.pending());
        self.records.commit()
    }
}

impl<const N: usize, const M: usize, const U: usize, X: DynManifold> SigmaFilter<N, M, U>
    for Fixed<N, M, U, X>
{
    fn predict<F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.inner
            .predict(&StaticModel::<&F, N, M, U>(f), u.as_slice(), dt)?;
        Ok(self.sync())
    }

    fn update_with<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, M, M>>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.inner.update_with(
            &StaticModel::<&H, N, M, U>(h),
            z.map(|z| z.as_slice()),
            u.as_slice(),
            r.map(as_faer),
        )?;
        Ok(self.sync())
    }

    fn update_sensor<'s, const K: usize, H: MeasurementModel<N, K, U> + ?Sized>(
        &mut self,
        sensor: &'s mut Sensor<N, K>,
        h: &H,
        z: Option<&SVector<f64, K>>,
        u: &SVector<f64, U>,
    ) -> Result<&'s StepRecord<N, K>, UkfError> {
        self.inner.reserve_sensor(K);
        let rec = self.inner.update_sensor(
            &StaticModel::<&H, N, K, U>(h),
            z.map(|z| z.as_slice()),
            u.as_slice(),
            as_faer(&sensor.r),
        )?;
        rec.to_static(&mut sensor.record);
        Ok(&sensor.record)
    }

    fn measurement_spread<const K: usize, H: MeasurementModel<N, K, U> + ?Sized>(
        &mut self,
        h: &H,
        u: &SVector<f64, U>,
    ) -> Result<SMatrix<f64, K, K>, UkfError> {
        if K != M {
            self.inner.reserve_sensor(K);
        }
        let s = self
            .inner
            .spread_into(&StaticModel::<&H, N, K, U>(h), u.as_slice(), K)?;
        Ok(load_mat(s))
    }

    fn state(&self) -> SVector<f64, N> {
        SVector::from_column_slice(self.inner.state())
    }
    fn covariance(&self) -> SMatrix<f64, N, N> {
        load_mat(self.inner.covariance())
    }
    fn process_noise(&self) -> SMatrix<f64, N, N> {
        load_mat(self.inner.process_noise())
    }
    fn measurement_noise(&self) -> SMatrix<f64, M, M> {
        load_mat(self.inner.measurement_noise())
    }
    fn last_step(&self) -> &StepRecord<N, M> {
        self.records.current()
    }
    fn set_process_noise(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        self.inner.set_process_noise(as_faer(&q))
    }
    fn set_measurement_noise(&mut self, r: SMatrix<f64, M, M>) -> Result<(), UkfError> {
        self.inner.set_measurement_noise(as_faer(&r))
    }
    fn set_state(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        self.inner.set_state(x.as_slice(), as_faer(&p))
    }
    fn nees(&self, truth: &SVector<f64, N>) -> Result<f64, UkfError> {
        crate::finite::check_finite(truth, Quantity::State)?;
        let mut e = SVector::<f64, N>::zeros();
        self.inner
            .space()
            .residual(self.inner.state(), truth.as_slice(), e.as_mut_slice());
        crate::likelihood::nees(&e, &self.covariance())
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
        let mut eig = Eigen::new(3);
        let mut l = Mat::zeros(3, 3);
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::Fail,
            Quantity::InnovationCovariance,
            &mut eig,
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
            &mut eig,
        )
        .unwrap();
        assert!(matches!(r, Repair::Jitter { added } if added > 0.56));
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::NEAREST_SPD,
            Quantity::InnovationCovariance,
            &mut eig,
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
