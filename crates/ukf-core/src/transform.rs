//! The unscented transform, as a free function and as the building blocks the
//! filters share.

use nalgebra::{SMatrix, SVector};

use crate::chol::{CholeskyPolicy, Repair, cholesky};
use crate::columns::{column, put_column, with_count};
use crate::error::{Quantity, UkfError};
use crate::model::Manifold;
use crate::sigma::SigmaWeights;

/// Result of an unscented transform `y = g(x)`, `x ~ N(mean, cov)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transformed<const N: usize, const M: usize> {
    /// `ȳ = Σ Wᵢᵐ g(𝒳ᵢ)` (through the output manifold's mean hook).
    pub mean: SVector<f64, M>,
    /// `P_yy = Σ Wᵢᶜ (𝒴ᵢ ⊖ ȳ)(𝒴ᵢ ⊖ ȳ)ᵀ`.
    pub cov: SMatrix<f64, M, M>,
    /// `P_xy = Σ Wᵢᶜ (𝒳ᵢ ⊖ x̄)(𝒴ᵢ ⊖ ȳ)ᵀ`.
    pub cross_cov: SMatrix<f64, N, M>,
    /// Whether the input covariance had to be repaired to draw the points.
    pub repair: Repair,
}

/// Euclidean space of any dimension: the linear default hooks.
#[derive(Clone, Copy, Debug, Default)]
pub struct Euclidean;
impl<const D: usize> Manifold<D> for Euclidean {
    const LINEAR: bool = true;
}

/// The unscented transform of `g` at `N(mean, cov)` with Euclidean input and
/// output (eqs 14–15 without noise).
///
/// # Errors
///
/// [`UkfError::NotPositiveDefinite`] / [`UkfError::NonFinite`] for a bad `cov`
/// (subject to `policy`); [`UkfError::NonFinite`] if `g` returns NaN/∞;
/// [`UkfError::DimensionMismatch`] if `weights` were computed for a
/// dimension other than `N`.
///
/// # Example
///
/// Moments of `y = x²` for `x ~ N(μ, σ²)`: `E y = μ² + σ²`,
/// `Var y = 4μ²σ² + 2σ⁴`. The symmetric 3-point set with κ = 2 (`n + κ = 3`)
/// matches the Gaussian kurtosis, so both come out exact.
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{unscented_transform, CholeskyPolicy, SigmaFamily};
/// let (mu, s2) = (1.5, 0.25);
/// let w = SigmaFamily::Julier { kappa: 2.0 }.weights::<3>(1).unwrap();
/// let t = unscented_transform(
///     &w,
///     &SVector::<f64, 1>::new(mu),
///     &SMatrix::<f64, 1, 1>::new(s2),
///     CholeskyPolicy::Fail,
///     |x| SVector::<f64, 1>::new(x[0] * x[0]),
/// )
/// .unwrap();
/// assert!((t.mean[0] - (mu * mu + s2)).abs() < 1e-12);
/// assert!((t.cov[(0, 0)] - (4.0 * mu * mu * s2 + 2.0 * s2 * s2)).abs() < 1e-12);
/// ```
pub fn unscented_transform<const N: usize, const M: usize, const S: usize>(
    weights: &SigmaWeights<S>,
    mean: &SVector<f64, N>,
    cov: &SMatrix<f64, N, N>,
    policy: CholeskyPolicy,
    g: impl FnMut(&SVector<f64, N>) -> SVector<f64, M>,
) -> Result<Transformed<N, M>, UkfError> {
    unscented_transform_on(weights, mean, cov, policy, &Euclidean, &Euclidean, g)
}

/// The unscented transform with manifold hooks on the input (`in_space`:
/// point generation by `add`, deviations by `residual`) and output
/// (`out_space`: `mean` and `residual`), e.g. for headings.
///
/// # Errors
///
/// As [`unscented_transform`].
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{unscented_transform_on, CholeskyPolicy, Euclidean, SigmaFamily};
/// let w = SigmaFamily::PAPER.weights::<5>(2).unwrap();
/// let a = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 0.0, 1.0);
/// let p = SMatrix::<f64, 2, 2>::new(2.0, 0.3, 0.3, 1.0);
/// let t = unscented_transform_on(&w, &SVector::zeros(), &p, CholeskyPolicy::Fail,
///     &Euclidean, &Euclidean, |x| a * x).unwrap();
/// assert!((t.cov - a * p * a.transpose()).norm() < 1e-12);
/// ```
pub fn unscented_transform_on<
    const N: usize,
    const M: usize,
    const S: usize,
    A: Manifold<N> + ?Sized,
    B: Manifold<M> + ?Sized,
>(
    weights: &SigmaWeights<S>,
    mean: &SVector<f64, N>,
    cov: &SMatrix<f64, N, N>,
    policy: CholeskyPolicy,
    in_space: &A,
    out_space: &B,
    mut g: impl FnMut(&SVector<f64, N>) -> SVector<f64, M>,
) -> Result<Transformed<N, M>, UkfError> {
    if weights.dim != N {
        return Err(UkfError::DimensionMismatch {
            expected: N,
            found: weights.dim,
        });
    }
    if !crate::all_finite(mean.as_slice()) {
        return Err(UkfError::NonFinite(Quantity::State));
    }
    let f = cholesky(cov, policy, Quantity::StateCovariance)?;
    let mut pts = SMatrix::<f64, N, S>::zeros();
    weights.points(mean, &f.l, in_space, &mut pts);
    let mut ys = SMatrix::<f64, M, S>::zeros();
    map_points(
        &pts,
        weights.count,
        |x| g(x),
        Quantity::MeasurementModelOutput,
        &mut ys,
    )?;
    let mut dy = SMatrix::<f64, M, S>::zeros();
    let (ym, pyy) = moments(&ys, weights, out_space, &mut dy);
    let mut dx = SMatrix::<f64, N, S>::zeros();
    deviations(&pts, mean, weights.count, in_space, &mut dx);
    let pxy = cross_covariance(&dx, &dy, weights);
    Ok(Transformed {
        mean: ym,
        cov: pyy,
        cross_cov: pxy,
        repair: f.repair,
    })
}

/// Apply `g` to the first `count` columns into `out`, checking every output
/// is finite (columns past `count` are left as they are).
pub(crate) fn map_points<const D: usize, const E: usize, const S: usize>(
    pts: &SMatrix<f64, D, S>,
    count: usize,
    g: impl FnMut(&SVector<f64, D>) -> SVector<f64, E>,
    what: Quantity,
    out: &mut SMatrix<f64, E, S>,
) -> Result<(), UkfError> {
    crate::columns::map_columns(pts, count, g, out);
    check_columns(out, count, what)
}

/// Every entry of the first `count` columns of `out` finite, or
/// `NonFinite(what)`.
fn check_columns<const E: usize, const S: usize>(
    out: &SMatrix<f64, E, S>,
    count: usize,
    what: Quantity,
) -> Result<(), UkfError> {
    let used = with_count::<S, _>(count.min(S), |count| {
        crate::finite::all_finite(&out.as_slice()[..E * count])
    });
    if used {
        Ok(())
    } else {
        Err(UkfError::NonFinite(what))
    }
}

/// `f(𝒳ᵢ, u, dt)` of the first `count` points through the model's
/// [`ProcessModel::transition_columns`](crate::ProcessModel::transition_columns),
/// checked finite, into `out`.
pub(crate) fn propagate_points<const N: usize, const U: usize, const S: usize, F>(
    f: &F,
    pts: &SMatrix<f64, N, S>,
    count: usize,
    u: &SVector<f64, U>,
    dt: f64,
    out: &mut SMatrix<f64, N, S>,
) -> Result<(), UkfError>
where
    F: crate::ProcessModel<N, U> + ?Sized,
{
    f.transition_columns(pts, count, u, dt, out);
    check_columns(out, count, Quantity::ProcessModelOutput)
}

/// `h(𝒳ᵢ, u)` of the first `w.count` points (checked finite), written into
/// `ys` (the caller's buffer, so the result is never moved).
pub(crate) fn measure_points<const N: usize, const K: usize, const U: usize, const S: usize, H>(
    pts: &SMatrix<f64, N, S>,
    w: &SigmaWeights<S>,
    h: &H,
    u: &SVector<f64, U>,
    ys: &mut SMatrix<f64, K, S>,
) -> Result<(), UkfError>
where
    H: crate::MeasurementModel<N, K, U> + ?Sized,
{
    h.measure_columns(pts, w.count, u, ys);
    check_columns(ys, w.count, Quantity::MeasurementModelOutput)
}

/// The sigma-point spread `Σ Wᶜ (h(𝒳ᵢ) ⊖ ȳ)(…)ᵀ` of `h` over `pts`.
pub(crate) fn spread_of<const N: usize, const K: usize, const U: usize, const S: usize, H>(
    pts: &SMatrix<f64, N, S>,
    w: &SigmaWeights<S>,
    h: &H,
    u: &SVector<f64, U>,
) -> Result<SMatrix<f64, K, K>, UkfError>
where
    H: crate::MeasurementModel<N, K, U> + ?Sized,
{
    let mut ys = SMatrix::<f64, K, S>::zeros();
    measure_points(pts, w, h, u, &mut ys)?;
    let mut dy = SMatrix::<f64, K, S>::zeros();
    Ok(moments(&ys, w, h, &mut dy).1)
}

/// Deviations `𝒳ᵢ ⊖ x̄` of the first `count` columns, into `out`.
#[inline]
pub(crate) fn deviations<const D: usize, const S: usize, Sp: Manifold<D> + ?Sized>(
    pts: &SMatrix<f64, D, S>,
    mean: &SVector<f64, D>,
    count: usize,
    space: &Sp,
    out: &mut SMatrix<f64, D, S>,
) {
    let count = count.min(S);
    if Sp::LINEAR {
        // The default `residual`, `a − b`, on the contiguous columns.
        let (p, o, m) = (pts.as_slice(), out.as_mut_slice(), mean.as_slice());
        for (oi, pi) in o
            .chunks_exact_mut(D.max(1))
            .zip(p.chunks_exact(D.max(1)))
            .take(count)
        {
            for ((o, p), m) in oi.iter_mut().zip(pi).zip(m) {
                *o = p - m;
            }
        }
        return;
    }
    for i in 0..count {
        put_column(out, i, &space.residual(&column(pts, i), mean));
    }
}

/// Mean and covariance `Σ Wᶜ d dᵀ` of a point set; the deviations `d` go
/// into `dev`.
#[inline]
pub(crate) fn moments<const D: usize, const S: usize, Sp: Manifold<D> + ?Sized>(
    pts: &SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    space: &Sp,
    dev: &mut SMatrix<f64, D, S>,
) -> (SVector<f64, D>, SMatrix<f64, D, D>) {
    let mut cov = SMatrix::zeros();
    let mean = space.mean(pts, &w.mean, w.count);
    deviations(pts, &mean, w.count, space, dev);
    sym_covariance_into(dev, w, &mut cov);
    (mean, cov)
}

/// [`moments`] of the points in `pts`, which become their deviations
/// (a measurement's points are not needed after them, so no second
/// buffer is zeroed for the deviations), with the covariance written over
/// `cov`; returns the mean.
///
/// Never inlined: inlined into `correct::correct`, LLVM stopped inlining
/// the measurement space's mean into it in `adapt_loop` (+104 instructions
/// a step there, against −11 in `step_loop`; `cargo xtask callgrind`).
#[inline(never)]
pub(crate) fn moments_in_place<const D: usize, const S: usize, Sp: Manifold<D> + ?Sized>(
    pts: &mut SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    space: &Sp,
    cov: &mut SMatrix<f64, D, D>,
) -> SVector<f64, D> {
    let mean = mean_and_deviations_in_place(pts, w, space);
    sym_covariance_into(pts, w, cov);
    mean
}

/// [`moments_in_place`] with the covariance summed over the points only in
/// the columns from `first` on (`first ≤ D`; from each column's diagonal
/// down when `D · D` is past the registers, then mirrored): every entry in
/// a row or a column before `first` is the caller's to write (the
/// closed-form rows of
/// [`MeasurementModel::SELECTS_LEADING`](crate::MeasurementModel::SELECTS_LEADING)).
/// The mean and every deviation are still the points'. Always inlined, so
/// `first` is a constant in the sums.
#[inline(always)]
pub(crate) fn moments_in_place_from<const D: usize, const S: usize, Sp: Manifold<D> + ?Sized>(
    pts: &mut SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    space: &Sp,
    first: usize,
    cov: &mut SMatrix<f64, D, D>,
) -> SVector<f64, D> {
    let mean = mean_and_deviations_in_place(pts, w, space);
    if D * D > ACCUMULATORS {
        blocked_cross_covariance_from::<D, D, S, true>(pts, pts, w, first, cov);
    } else {
        cross_covariance_from(pts, pts, w, first, cov);
    }
    mirror_lower(cov);
    mean
}

/// The points' mean, returned, and their deviations from it, written over
/// them.
#[inline(always)]
fn mean_and_deviations_in_place<const D: usize, const S: usize, Sp: Manifold<D> + ?Sized>(
    pts: &mut SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    space: &Sp,
) -> SVector<f64, D> {
    let mean = space.mean(pts, &w.mean, w.count);
    let count = w.count.min(S);
    if Sp::LINEAR {
        // [`deviations`]' contiguous `a − b`, over the points themselves.
        for oi in pts.as_mut_slice().chunks_exact_mut(D.max(1)).take(count) {
            for (o, m) in oi.iter_mut().zip(mean.as_slice()) {
                *o -= m;
            }
        }
    } else {
        for i in 0..count {
            let d = space.residual(&column(pts, i), &mean);
            put_column(pts, i, &d);
        }
    }
    mean
}

/// `Σ Wᵢᶜ aᵢ bᵢᵀ` over the first `count` columns: for every point, an
/// axpy of `a`'s contiguous column into each column of the result.
#[inline]
pub(crate) fn cross_covariance<const D: usize, const E: usize, const S: usize>(
    a: &SMatrix<f64, D, S>,
    b: &SMatrix<f64, E, S>,
    w: &SigmaWeights<S>,
) -> SMatrix<f64, D, E> {
    let mut c = SMatrix::<f64, D, E>::zeros();
    cross_covariance_into(a, b, w, &mut c);
    c
}

/// [`cross_covariance`] written over `c`.
#[inline]
pub(crate) fn cross_covariance_into<const D: usize, const E: usize, const S: usize>(
    a: &SMatrix<f64, D, S>,
    b: &SMatrix<f64, E, S>,
    w: &SigmaWeights<S>,
    c: &mut SMatrix<f64, D, E>,
) {
    if D * E > ACCUMULATORS {
        return blocked_cross_covariance_into::<D, E, S, false>(a, b, w, c);
    }
    // Summed in a local and stored once, so the sums may stay in registers
    // whatever `c` points into (a field of a step record).
    let mut acc = SMatrix::<f64, D, E>::zeros();
    let (av, bv, cv) = (a.as_slice(), b.as_slice(), acc.as_mut_slice());
    for k in 0..w.count.min(S) {
        let ak = &av[k * D..(k + 1) * D];
        let bk = &bv[k * E..(k + 1) * E];
        let wk = w.cov[k];
        for (j, bj) in bk.iter().enumerate() {
            let f = wk * bj;
            for (ci, ai) in cv[j * D..(j + 1) * D].iter_mut().zip(ak) {
                crate::math::add_product!(*ci, f, ai);
            }
        }
    }
    *c = acc;
}

/// [`cross_covariance_into`] for the columns from `first` on; the columns
/// before it are zero (one pass) or left as they were (blocked), the
/// caller's to write. Always inlined, so `first` is a constant in the sums.
#[inline(always)]
pub(crate) fn cross_covariance_from<const D: usize, const E: usize, const S: usize>(
    a: &SMatrix<f64, D, S>,
    b: &SMatrix<f64, E, S>,
    w: &SigmaWeights<S>,
    first: usize,
    c: &mut SMatrix<f64, D, E>,
) {
    if first == 0 {
        // The other products' own function, whose inlining is LLVM's.
        return cross_covariance_into(a, b, w, c);
    }
    if D * E > ACCUMULATORS {
        return blocked_cross_covariance_from::<D, E, S, false>(a, b, w, first, c);
    }
    let mut acc = SMatrix::<f64, D, E>::zeros();
    let (av, bv, cv) = (a.as_slice(), b.as_slice(), acc.as_mut_slice());
    for k in 0..w.count.min(S) {
        let ak = &av[k * D..(k + 1) * D];
        let wk = w.cov[k];
        for j in first..E {
            let f = wk * bv[k * E + j];
            for (ci, ai) in cv[j * D..(j + 1) * D].iter_mut().zip(ak) {
                crate::math::add_product!(*ci, f, ai);
            }
        }
    }
    *c = acc;
}

/// The most result entries [`cross_covariance_into`] sums in one pass over
/// the points: 16 SSE registers hold 32 doubles, and a 6 × 6 result (36)
/// spills.
const ACCUMULATORS: usize = 32;

/// How many result columns a pass of [`blocked_cross_covariance_into`]
/// sums: for a 6-row result, nine accumulating SSE registers beside the
/// point's column (callgrind: the 20 s AUKF scenario 28.2 → 26.8 million
/// instructions; 2 and 4 measured worse).
const BLOCK: usize = 3;

/// [`cross_covariance_into`] for results too large for the registers:
/// [`BLOCK`] columns per pass over the points. Every entry still sums over
/// the points in order from zero, so the bits are those of the one-pass form.
///
/// With `LOWER` (a symmetric result, mirrored afterwards) each block sums
/// only its rows from its first column's diagonal down: at 6 × 6, 27 of the
/// 36 entries. Entries above are left zero.
#[inline]
fn blocked_cross_covariance_into<
    const D: usize,
    const E: usize,
    const S: usize,
    const LOWER: bool,
>(
    a: &SMatrix<f64, D, S>,
    b: &SMatrix<f64, E, S>,
    w: &SigmaWeights<S>,
    c: &mut SMatrix<f64, D, E>,
) {
    let count = w.count.min(S);
    let mut j0 = 0;
    if LOWER {
        // The first blocks by constant index, so that each block's first
        // row and the test of which columns it has are constants and its
        // loops unroll (the row start as a run-time value measured worse
        // where LLVM inlined it, `docs/performance.md`). The general product
        // keeps the loop: by constant index it measured worse in the
        // smoother's step and no better in the scenario's.
        macro_rules! by_constant_block {
            ($($block:literal)*) => {
                $(
                    if $block * BLOCK < E {
                        cross_block::<D, E, S, true>($block * BLOCK, count, (a, b, w), c);
                    }
                )*
            };
        }
        by_constant_block!(0 1 2 3 4);
        j0 = 5 * BLOCK;
    }
    while j0 < E {
        cross_block::<D, E, S, LOWER>(j0, count, (a, b, w), c);
        j0 += BLOCK;
    }
}

/// [`blocked_cross_covariance_into`] for the columns from `first` on (the
/// columns before it are left as they were), for
/// [`MeasurementModel::SELECTS_LEADING`](crate::MeasurementModel::SELECTS_LEADING)'s
/// trailing rows. Always inlined, so `first` is a constant and the blocks
/// unroll; a separate function from the one the other products call,
/// whose inlining a shared body changed (built native, the prediction's
/// spread inlined into it ran 15 % slower).
#[inline(always)]
fn blocked_cross_covariance_from<
    const D: usize,
    const E: usize,
    const S: usize,
    const LOWER: bool,
>(
    a: &SMatrix<f64, D, S>,
    b: &SMatrix<f64, E, S>,
    w: &SigmaWeights<S>,
    first: usize,
    c: &mut SMatrix<f64, D, E>,
) {
    let count = w.count.min(S);
    let mut j0 = first;
    while j0 < E {
        cross_block::<D, E, S, LOWER>(j0, count, (a, b, w), c);
        j0 += BLOCK;
    }
}

/// Columns `j0 .. j0 + BLOCK` (those below `E`) of
/// [`blocked_cross_covariance_into`]: one pass over the first `count`
/// points, each entry summed in point order from zero; with `LOWER`, rows
/// `j0..D` only.
#[inline(always)]
fn cross_block<const D: usize, const E: usize, const S: usize, const LOWER: bool>(
    j0: usize,
    count: usize,
    (a, b, w): (&SMatrix<f64, D, S>, &SMatrix<f64, E, S>, &SigmaWeights<S>),
    c: &mut SMatrix<f64, D, E>,
) {
    let (av, bv) = (a.as_slice(), b.as_slice());
    let r0 = if LOWER { j0.min(D) } else { 0 };
    let mut acc = [SVector::<f64, D>::zeros(); BLOCK];
    for k in 0..count {
        let ak = &av[k * D + r0..(k + 1) * D];
        let wk = w.cov[k];
        for (jj, acc) in acc.iter_mut().enumerate() {
            if j0 + jj < E {
                let f = wk * bv[k * E + j0 + jj];
                for (ci, ai) in acc.as_mut_slice()[r0..].iter_mut().zip(ak) {
                    crate::math::add_product!(*ci, f, ai);
                }
            }
        }
    }
    for (jj, acc) in acc.iter().enumerate() {
        if j0 + jj < E {
            c.set_column(j0 + jj, acc);
        }
    }
}

/// `Σ Wᵢᶜ dᵢ dᵢᵀ` written over `c` (no copy of the result), made exactly
/// symmetric by mirroring the lower triangle (full-width columns vectorise
/// better than the triangle alone).
#[inline]
pub(crate) fn sym_covariance_into<const D: usize, const S: usize>(
    d: &SMatrix<f64, D, S>,
    w: &SigmaWeights<S>,
    c: &mut SMatrix<f64, D, D>,
) {
    if D * D > ACCUMULATORS {
        blocked_cross_covariance_into::<D, D, S, true>(d, d, w, c);
    } else {
        cross_covariance_into(d, d, w, c);
    }
    mirror_lower(c);
}

/// `P − A Bᵀ` for a product known to be symmetric (`P_xy Kᵀ`), written over
/// `c`: lower triangle computed, upper mirrored.
#[inline]
pub(crate) fn sym_update_into<const D: usize, const E: usize>(
    p: &SMatrix<f64, D, D>,
    a: &SMatrix<f64, D, E>,
    b: &SMatrix<f64, D, E>,
    c: &mut SMatrix<f64, D, D>,
) {
    if E == 0 {
        c.copy_from(p);
        return;
    }
    let (pv, av, bv, cv) = (p.as_slice(), a.as_slice(), b.as_slice(), c.as_mut_slice());
    // The first column of the product reads `P` instead of a copy of it
    // (`cᵢⱼ = pᵢⱼ − b₀ⱼ a₀ᵢ`, the value `c = P; c −= b₀ⱼ a₀ᵢ` gives), so
    // no copy of `P` is made; the upper triangle is mirrored below.
    for j in 0..D {
        let f = bv[j];
        let lower = j * D + j..(j + 1) * D;
        for ((ci, pi), ai) in cv[lower.clone()].iter_mut().zip(&pv[lower]).zip(&av[j..D]) {
            *ci = *pi;
            crate::math::sub_product!(*ci, f, ai);
        }
    }
    for l in 1..E {
        let al = &av[l * D..(l + 1) * D];
        let bl = &bv[l * D..(l + 1) * D];
        for j in 0..D {
            let f = bl[j];
            for (ci, ai) in cv[j * D + j..(j + 1) * D].iter_mut().zip(&al[j..]) {
                crate::math::sub_product!(*ci, f, ai);
            }
        }
    }
    mirror_lower(c);
}

/// Copy the strict lower triangle onto the upper.
#[inline]
fn mirror_lower<const D: usize>(c: &mut SMatrix<f64, D, D>) {
    for j in 0..D {
        for i in (j + 1)..D {
            c[(j, i)] = c[(i, j)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sigma::SigmaFamily;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2x3, Matrix3, Vector3};

    /// `Σ Wᵢᶜ aᵢ bᵢᵀ` entry by entry, each sum over the points in order from
    /// zero, each term added by `math::add_product!` as the kernels add it
    /// (fused in a build with the `fma` feature on an FMA target): the
    /// rounding both forms of
    /// `cross_covariance_into` must give.
    fn reference<const D: usize, const E: usize, const S: usize>(
        a: &SMatrix<f64, D, S>,
        b: &SMatrix<f64, E, S>,
        w: &SigmaWeights<S>,
    ) -> SMatrix<f64, D, E> {
        SMatrix::from_fn(|i, j| {
            let mut s = 0.0;
            for k in 0..w.count {
                crate::math::add_product!(s, w.cov[k] * b[(j, k)], a[(i, k)]);
            }
            s
        })
    }

    fn check_cross<const D: usize, const E: usize, const S: usize>(seed: u64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut draw = |_, _| -> f64 { StandardNormal.sample(&mut rng) };
        let a = SMatrix::<f64, D, S>::from_fn(&mut draw);
        let b = SMatrix::<f64, E, S>::from_fn(&mut draw);
        for family in families() {
            let Ok(w) = family.weights::<S>((S - 1) / 2) else {
                continue;
            };
            let got = cross_covariance(&a, &b, &w);
            assert_eq!(got, reference(&a, &b, &w), "{D}×{E}, {family:?}");
        }
    }

    #[test]
    fn cross_covariance_sums_each_entry_in_point_order() {
        // One pass (D·E ≤ 32) and the blocked passes (6 × 6, a last block
        // of one column in 6 × 7, the augmented 15 × 15), bit for bit.
        for seed in 0..8 {
            check_cross::<6, 3, 13>(seed);
            check_cross::<3, 3, 13>(seed);
            check_cross::<6, 6, 13>(seed);
            check_cross::<6, 7, 13>(seed);
            check_cross::<15, 15, 31>(seed);
            check_cross::<17, 17, 35>(seed);
        }
    }

    /// The lower triangle of the reference, mirrored: what
    /// `sym_covariance_into` must give in one pass and in the blocked passes.
    fn check_sym<const D: usize, const S: usize>(seed: u64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let d = SMatrix::<f64, D, S>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        for family in families() {
            let Ok(w) = family.weights::<S>((S - 1) / 2) else {
                continue;
            };
            let mut want = reference(&d, &d, &w);
            mirror_lower(&mut want);
            let mut got = SMatrix::<f64, D, D>::repeat(f64::NAN);
            sym_covariance_into(&d, &w, &mut got);
            assert_eq!(got, want, "{D}×{D}, {family:?}");
        }
    }

    #[test]
    fn sym_covariance_is_the_mirrored_lower_triangle_bit_for_bit() {
        // One pass (3 × 3, 5 × 5) and blocked (6 × 6, 7 × 7 with a last
        // block of one column, the augmented 15 × 15), where each block
        // sums its rows from the diagonal down; the NaN start shows every
        // entry is written.
        for seed in 0..8 {
            check_sym::<3, 7>(seed);
            check_sym::<5, 11>(seed);
            check_sym::<6, 13>(seed);
            check_sym::<7, 15>(seed);
            check_sym::<15, 31>(seed);
            // Past the constant-index blocks: a last block of one column
            // (16), two (17) and a full one (18 = 6 blocks).
            check_sym::<16, 33>(seed);
            check_sym::<17, 35>(seed);
            check_sym::<18, 37>(seed);
        }
    }

    /// A heading in the first component: the hooks' path of the deviations.
    struct Heading;
    impl Manifold<3> for Heading {
        fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
            crate::model::residual_with_angles(a, b, &[0])
        }
        fn mean<const S: usize>(
            &self,
            p: &SMatrix<f64, 3, S>,
            w: &SVector<f64, S>,
            n: usize,
        ) -> SVector<f64, 3> {
            crate::model::mean_with_angles(p, w, n, &[0])
        }
    }

    /// A linear space declared so: the contiguous path.
    struct Flat;
    impl Manifold<3> for Flat {
        const LINEAR: bool = true;
    }

    /// `moments_in_place` against `moments` (separate deviations): the
    /// same mean, deviations and covariance, bit for bit, on both paths.
    fn check_in_place<Sp: Manifold<3>>(space: &Sp, seed: u64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // Headings near ±π, so that the residuals wrap.
        let pts = SMatrix::<f64, 3, 7>::from_fn(|i, _| {
            let v: f64 = StandardNormal.sample(&mut rng);
            if i == 0 { 3.0 + v } else { v }
        });
        let w = SigmaFamily::PAPER.weights::<7>(3).unwrap();
        let mut dev = SMatrix::<f64, 3, 7>::zeros();
        let (mean, cov) = moments(&pts, &w, space, &mut dev);
        let (mut got, mut got_cov) = (pts, SMatrix::<f64, 3, 3>::repeat(f64::NAN));
        let got_mean = moments_in_place(&mut got, &w, space, &mut got_cov);
        assert_eq!((got_mean, got, got_cov), (mean, dev, cov));
    }

    #[test]
    fn moments_in_place_match_the_two_buffers_bit_for_bit() {
        for seed in 0..8 {
            check_in_place(&Heading, seed);
            check_in_place(&Flat, seed);
        }
    }

    /// `moments_in_place_from` and `cross_covariance_from` for each `first`
    /// against the full sums: the same mean and deviations, and the same
    /// bits in every entry whose row and column are from `first` on (the
    /// cross covariance: every column from `first` on). `D = 3` sums in one
    /// pass, `D = 6` in blocks.
    fn check_from<const D: usize, Sp: Manifold<D>>(space: &Sp, seed: u64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let pts =
            SMatrix::<f64, D, 13>::from_fn(|i, _| if i == 0 { 3.0 + normal() } else { normal() });
        let dx = SMatrix::<f64, 6, 13>::from_fn(|_, _| normal());
        let w = SigmaFamily::PAPER.weights::<13>(6).unwrap();
        let (mut full, mut cov) = (pts, SMatrix::<f64, D, D>::zeros());
        let mean = moments_in_place(&mut full, &w, space, &mut cov);
        let mut cross = SMatrix::<f64, 6, D>::zeros();
        cross_covariance_into(&dx, &full, &w, &mut cross);
        for first in 0..=D {
            let (mut got, mut got_cov) = (pts, SMatrix::<f64, D, D>::repeat(f64::NAN));
            let got_mean = moments_in_place_from(&mut got, &w, space, first, &mut got_cov);
            assert_eq!((got_mean, got), (mean, full), "first {first}");
            let mut got_cross = SMatrix::<f64, 6, D>::repeat(f64::NAN);
            cross_covariance_from(&dx, &got, &w, first, &mut got_cross);
            for j in first..D {
                assert_eq!(got_cross.column(j), cross.column(j), "first {first}");
                for i in first..D {
                    assert_eq!(
                        got_cov[(i, j)].to_bits(),
                        cov[(i, j)].to_bits(),
                        "first {first}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_sums_from_a_first_column_match_the_full_sums_bit_for_bit() {
        for seed in 0..8 {
            check_from::<3, _>(&Heading, seed);
            check_from::<3, _>(&Flat, seed);
            check_from::<6, _>(&Euclidean, seed);
        }
    }

    fn families() -> [SigmaFamily; 6] {
        [
            SigmaFamily::PAPER,
            SigmaFamily::MerweScaled {
                alpha: 1e-3,
                beta: 2.0,
                kappa: 0.0,
            },
            SigmaFamily::MerweScaled {
                alpha: 0.5,
                beta: 2.0,
                kappa: 1.0,
            },
            SigmaFamily::Julier { kappa: 0.0 },
            SigmaFamily::Simplex,
            SigmaFamily::SphericalCubature,
        ]
    }

    #[test]
    fn linear_map_is_exact_for_every_family() {
        let a = Matrix2x3::new(1.0, -2.0, 0.5, 0.3, 1.0, 4.0);
        let b = nalgebra::Vector2::new(0.7, -1.1);
        let m = Vector3::new(0.5, -1.0, 2.0);
        let c = Matrix3::new(1.0, 0.2, 0.1, 0.2, 2.0, -0.3, 0.1, -0.3, 0.5);
        for fam in families() {
            let w = fam.weights::<7>(3).unwrap();
            let t = unscented_transform(&w, &m, &c, CholeskyPolicy::Fail, |x| a * x + b).unwrap();
            // alpha = 1e-3 puts weights of ~1e6 on both signs, so rounding of
            // ~1e6 ulps is inherent; every other setting is exact to 1e-12.
            let tol = if matches!(fam, SigmaFamily::MerweScaled { alpha, .. } if alpha < 0.01) {
                1e-7
            } else {
                1e-12
            };
            assert_relative_eq!(t.mean, a * m + b, epsilon = tol);
            assert_relative_eq!(t.cov, a * c * a.transpose(), epsilon = tol);
            assert_relative_eq!(t.cross_cov, c * a.transpose(), epsilon = tol);
        }
    }

    #[test]
    fn moments_of_square_closed_form() {
        // E[x²] = μ² + σ² is matched by every family (second moment).
        let (mu, s2) = (0.8_f64, 0.3_f64);
        for fam in families() {
            let w = fam.weights::<3>(1).unwrap();
            let t = unscented_transform(
                &w,
                &SVector::<f64, 1>::new(mu),
                &SMatrix::<f64, 1, 1>::new(s2),
                CholeskyPolicy::Fail,
                |x| SVector::<f64, 1>::new(x[0] * x[0]),
            )
            .unwrap();
            assert_relative_eq!(t.mean[0], mu * mu + s2, epsilon = 1e-9);
        }
        // The variance 4μ²σ² + 2σ⁴ needs the fourth moment 3σ⁴, which the
        // scaled family with α = 1, κ = 2 (n + λ = 3) and β = 0 reproduces
        // (β = 2 would add 2σ⁴ to it).
        let w = SigmaFamily::MerweScaled {
            alpha: 1.0,
            beta: 0.0,
            kappa: 2.0,
        }
        .weights::<3>(1)
        .unwrap();
        let t = unscented_transform(
            &w,
            &SVector::<f64, 1>::new(mu),
            &SMatrix::<f64, 1, 1>::new(s2),
            CholeskyPolicy::Fail,
            |x| SVector::<f64, 1>::new(x[0] * x[0]),
        )
        .unwrap();
        assert_relative_eq!(
            t.cov[(0, 0)],
            4.0 * mu * mu * s2 + 2.0 * s2 * s2,
            epsilon = 1e-12
        );
    }

    #[test]
    fn rejects_wrong_dimension_and_nan_output() {
        let w = SigmaFamily::PAPER.weights::<9>(4).unwrap();
        let r = unscented_transform(
            &w,
            &Vector3::zeros(),
            &Matrix3::identity(),
            CholeskyPolicy::Fail,
            |x| *x,
        );
        assert!(matches!(r, Err(UkfError::DimensionMismatch { .. })));
        let w = SigmaFamily::PAPER.weights::<7>(3).unwrap();
        let r = unscented_transform(
            &w,
            &Vector3::zeros(),
            &Matrix3::identity(),
            CholeskyPolicy::Fail,
            |x| {
                if x[0] > 0.5 {
                    Vector3::repeat(f64::NAN)
                } else {
                    *x
                }
            },
        );
        assert_eq!(
            r,
            Err(UkfError::NonFinite(Quantity::MeasurementModelOutput))
        );
    }
}
