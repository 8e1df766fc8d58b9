//! The filters propagate and measure their sigma points through the
//! models' batch methods (`ProcessModel::transition_columns`,
//! `MeasurementModel::measure_columns`), so a model's override is what they
//! see. Checked with a model whose batch methods deliberately add one to
//! every point, against the closed form of a scalar random walk.

use nalgebra::{SMatrix, SVector};
use ukf_core::{
    FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter, SquareRootUkf, Ukf,
};

type V1 = SVector<f64, 1>;

/// `f(x) = x`, `h(x) = x`; the batch forms give `x + 1`.
struct Shifted;

impl Manifold<1> for Shifted {}

impl ProcessModel<1, 1> for Shifted {
    fn transition(&self, x: &V1, _u: &V1, _dt: f64) -> V1 {
        *x
    }
    fn transition_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 1, S>,
        count: usize,
        _u: &V1,
        _dt: f64,
        out: &mut SMatrix<f64, 1, S>,
    ) {
        for i in 0..count.min(S) {
            out[i] = points[i] + 1.0;
        }
    }
}

impl MeasurementModel<1, 1, 1> for Shifted {
    fn measure(&self, x: &V1, _u: &V1) -> V1 {
        *x
    }
    fn measure_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 1, S>,
        count: usize,
        _u: &V1,
        out: &mut SMatrix<f64, 1, S>,
    ) {
        for i in 0..count.min(S) {
            out[i] = points[i] + 1.0;
        }
    }
}

fn run<F: SigmaFilter<1, 1, 1>>(mut f: F) {
    let u = V1::zeros();
    // x⁻ = x + 1 with the points' spread unchanged: P⁻ = P + Q.
    let rec = *f.predict(&Shifted, &u, 0.1).unwrap();
    assert!((rec.prior_mean[0] - 3.0).abs() < 1e-12);
    assert!((rec.prior_cov[(0, 0)] - 1.5).abs() < 1e-12);
    // ŷ = x⁻ + 1 from the batch; the spread is P⁻.
    let rec = *f.update(&Shifted, &V1::new(4.0), &u).unwrap();
    assert!((rec.predicted_measurement[0] - 4.0).abs() < 1e-12);
    assert!((rec.measurement_spread[(0, 0)] - 1.5).abs() < 1e-12);
    // The spread of the posterior's points through h: the batch again.
    let spread = f.measurement_spread::<1, _>(&Shifted, &u).unwrap();
    let p = f.covariance()[(0, 0)];
    assert!((spread[(0, 0)] - p).abs() < 1e-12);
}

fn parts() -> (
    V1,
    SMatrix<f64, 1, 1>,
    SMatrix<f64, 1, 1>,
    SMatrix<f64, 1, 1>,
) {
    (
        V1::new(2.0),
        SMatrix::identity(),
        SMatrix::identity() * 0.5,
        SMatrix::identity() * 0.25,
    )
}

#[test]
fn the_additive_filter_uses_the_batch_methods() {
    let (x, p, q, r) = parts();
    run(Ukf::<1, 1, 1, 3>::new(x, p, q, r, FilterOptions::default()).unwrap());
}

#[test]
fn the_square_root_filter_uses_the_batch_methods() {
    let (x, p, q, r) = parts();
    run(SquareRootUkf::<1, 1, 1, 3>::new(x, p, q, r, FilterOptions::default()).unwrap());
}
