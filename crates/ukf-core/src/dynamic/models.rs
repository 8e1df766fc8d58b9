//! The model traits on slices, the linear and angle-aware hooks, and
//! static models as dynamic ones.

use faer::{Mat, MatRef};
use nalgebra::SVector;

use crate::model::{Manifold, MeasurementModel, ProcessModel};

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
    /// Whether all three hooks are the linear defaults (`a − b`, `x + dx`,
    /// `Σ wᵢ pᵢ`), as [`Manifold::LINEAR`]. With `true`, the filter places
    /// each sigma point in one pass `xᵢ + f·Lᵢₖ` instead of an offset and
    /// then [`add`](Self::add) (the same operations, so the same bits), and
    /// an update that has just drawn its points `x ± γ Lₖ` takes their
    /// offsets as the state deviations: `P_xy = γ L Dᵀ`, a triangular
    /// product, instead of `(x + γ Lₖ) − x` multiplied out (equal up to
    /// rounding).
    ///
    /// Default `false`, which is always correct. Set it to `true` only if
    /// none of the three methods is overridden; [`DynEuclidean`] does.
    ///
    /// ```
    /// use ukf_core::dynamic::{DynAngles, DynEuclidean, DynManifold};
    /// assert!(DynEuclidean::LINEAR && !DynAngles::LINEAR);
    /// ```
    const LINEAR: bool = false;

    /// `out = a ⊖ b`.
    #[inline]
    fn residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
            *o = x - y;
        }
    }
    /// `out = x ⊕ dx`.
    #[inline]
    fn add(&self, x: &[f64], dx: &[f64], out: &mut [f64]) {
        for ((o, a), d) in out.iter_mut().zip(x).zip(dx) {
            *o = a + d;
        }
    }
    /// `out = Σ wᵢ pᵢ` over the first `count` columns of `points`.
    #[inline(always)]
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
pub(crate) fn scale_columns(dst: &mut Mat<f64>, src: &Mat<f64>, weights: &[f64], count: usize) {
    super::simd::wide(
        #[inline(always)]
        || {
            for (j, w) in weights.iter().enumerate().take(count) {
                for (d, s) in dst.col_as_slice_mut(j).iter_mut().zip(src.col_as_slice(j)) {
                    *d = w * s;
                }
            }
        },
    );
}

/// The linear hooks.
#[derive(Clone, Copy, Debug, Default)]
pub struct DynEuclidean;
impl DynManifold for DynEuclidean {
    const LINEAR: bool = true;
}

/// Any static model (and its [`Manifold`] hooks) as a dynamic one, so the
/// same model types run in both filters. Copies through fixed-size vectors,
/// so it does not allocate.
#[derive(Clone, Copy, Debug, Default)]
pub struct StaticModel<T, const N: usize, const M: usize, const U: usize>(pub T);

pub(crate) fn load<const D: usize>(s: &[f64]) -> SVector<f64, D> {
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
