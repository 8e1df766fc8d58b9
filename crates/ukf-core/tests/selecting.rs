//! `MeasurementModel::SELECTS`: the additive filter's closed-form update
//! for a measurement that picks state components, against the sigma-point
//! update it replaces (the same sensor without the declaration) and against
//! an independently written Kalman filter.

mod common;

use common::{PaperSlip, PoseSelect, PoseSensor, PoseSpace, p0, paper_x0, q, r};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use ukf_core::{
    FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFamily, SigmaFilter, SigmaRedraw,
    StepRecord, Ukf,
};

type Pose = Ukf<6, 3, 2, 13, PoseSpace>;

fn families() -> [SigmaFamily; 5] {
    [
        SigmaFamily::PAPER,
        SigmaFamily::MerweScaled {
            alpha: 0.5,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaFamily::Julier { kappa: 1.0 },
        SigmaFamily::Simplex,
        SigmaFamily::SphericalCubature,
    ]
}

fn filter(x: SVector<f64, 6>, p: SMatrix<f64, 6, 6>, family: SigmaFamily) -> Pose {
    let opts = FilterOptions {
        family,
        ..FilterOptions::default()
    };
    Pose::with_space(PoseSpace, x, p, q(), r(), opts).unwrap()
}

/// The largest difference between two records' matrices and scores, each
/// relative to the larger of 1 and the sigma-point record's entry size.
fn record_gap(a: &StepRecord<6, 3>, b: &StepRecord<6, 3>) -> f64 {
    fn gap<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
        (a - b).amax() / b.amax().max(1.0)
    }
    let scores = [
        (a.nis - b.nis).abs() / b.nis.abs().max(1.0),
        (a.log_likelihood - b.log_likelihood).abs() / b.log_likelihood.abs().max(1.0),
    ];
    [
        gap(&a.posterior_mean, &b.posterior_mean),
        gap(&a.posterior_cov, &b.posterior_cov),
        gap(&a.gain, &b.gain),
        gap(&a.cross_cov, &b.cross_cov),
        gap(&a.measurement_spread, &b.measurement_spread),
        gap(&a.innovation_cov, &b.innovation_cov),
        gap(&a.predicted_measurement, &b.predicted_measurement),
        gap(&a.innovation, &b.innovation),
        gap(&a.residual, &b.residual),
    ]
    .into_iter()
    .chain(scores)
    .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// One update from a random `(x, P)` (the heading anywhere, the fix's
    /// heading across ±π from it as often as not): every field of the
    /// record agrees with the sigma points' to 1e-12, for five families.
    #[test]
    fn the_closed_form_update_agrees_with_the_sigma_points(
        v in prop::collection::vec(-1.0..1.0f64, 36),
        x in prop::collection::vec(-3.0..3.0f64, 6),
        dz in prop::collection::vec(-0.5..0.5f64, 3),
        across in any::<bool>(),
        fam in 0..5usize,
    ) {
        let a = SMatrix::<f64, 6, 6>::from_iterator(v);
        let p = a * a.transpose() * 0.1 + SMatrix::<f64, 6, 6>::identity() * 1e-3;
        let p = ukf_core::symmetrize(&p);
        let x = SVector::<f64, 6>::from_iterator(x);
        let mut z = SVector::<f64, 3>::new(x[0] + dz[0], x[1] + dz[1], x[2] + dz[2]);
        if across {
            // The same heading fix, written one turn away.
            z[2] -= 2.0 * core::f64::consts::PI * z[2].signum();
        }
        let family = families()[fam];
        let u = SVector::<f64, 2>::new(16.0, 17.0);
        let (mut points, mut closed) = (filter(x, p, family), filter(x, p, family));
        let want = *points.update(&PoseSensor, &z, &u).unwrap();
        let got = *closed.update(&PoseSelect, &z, &u).unwrap();
        let g = record_gap(&got, &want);
        prop_assert!(g < 1e-12, "{family:?}: records differ by {g:e}");
        prop_assert_eq!(got.measured, want.measured);
        prop_assert_eq!(got.update_repair, want.update_repair);
    }
}

/// 500 steps of the paper's slip model with a pose fix every step: the two
/// updates stay within 1e-10 of each other for every family, and do differ
/// in the last bits (the closed form is not the points' arithmetic).
#[test]
fn the_closed_form_tracks_the_sigma_points_over_a_run() {
    for family in families() {
        let (mut points, mut closed) = (
            filter(paper_x0(), p0(), family),
            filter(paper_x0(), p0(), family),
        );
        let (mut worst, mut differed) = (0.0_f64, false);
        for k in 0..500 {
            let t = f64::from(k) * 0.02;
            let u = SVector::<f64, 2>::new(16.0 + t.sin(), 17.0 - t.cos());
            let z = SVector::<f64, 3>::new(0.4 * t, 0.3 * t, 0.8 + 0.3 * t.sin());
            points.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
            closed.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
            let want = *points.update(&PoseSensor, &z, &u).unwrap();
            let got = *closed.update(&PoseSelect, &z, &u).unwrap();
            worst = worst.max(record_gap(&got, &want));
            differed |= got.posterior_cov != want.posterior_cov;
        }
        assert!(worst < 1e-10, "{family:?}: {worst:e}");
        assert!(differed, "{family:?}: the closed form was never taken");
    }
}

/// Under `SigmaRedraw::Reuse` the update after a prediction uses the
/// propagated points (whose spread is `P⁻ − Q`, not `P⁻`): the declaration
/// is ignored there, bit for bit.
#[test]
fn reused_points_ignore_the_declaration_bit_for_bit() {
    let opts = FilterOptions {
        redraw: SigmaRedraw::Reuse,
        ..FilterOptions::default()
    };
    let make = || Pose::with_space(PoseSpace, paper_x0(), p0(), q(), r(), opts).unwrap();
    let (mut points, mut closed) = (make(), make());
    for k in 0..200 {
        let t = f64::from(k) * 0.02;
        let u = SVector::<f64, 2>::new(16.0, 17.0 + t.cos());
        let z = SVector::<f64, 3>::new(0.4 * t, 0.3 * t, 0.8);
        points.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
        closed.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
        let want = *points.update(&PoseSensor, &z, &u).unwrap();
        let got = *closed.update(&PoseSelect, &z, &u).unwrap();
        assert_eq!(got, want, "step {k}");
    }
    // A second update of the same step draws afresh, so it takes the
    // closed form, and agrees to rounding.
    let z = SVector::<f64, 3>::new(0.0, 0.1, 0.7);
    let u = SVector::<f64, 2>::zeros();
    let want = *points.update(&PoseSensor, &z, &u).unwrap();
    let got = *closed.update(&PoseSelect, &z, &u).unwrap();
    assert!(got != want && record_gap(&got, &want) < 1e-12);
}

const N: usize = 4;

/// A constant-velocity pair of axes: `x = [p₁, v₁, p₂, v₂]`.
struct ConstVel;
impl ProcessModel<N, 1> for ConstVel {
    fn transition(&self, x: &SVector<f64, N>, u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, N> {
        let dt = 0.1;
        SVector::<f64, N>::new(x[0] + dt * x[1], x[1] + dt * u[0], x[2] + dt * x[3], x[3])
    }
}

/// Positions `[p₂, p₁]` (out of order, to catch a row mix-up).
struct Positions;
impl Manifold<2> for Positions {}
impl MeasurementModel<N, 2, 1> for Positions {
    const SELECTS: Option<[usize; 2]> = Some([2, 0]);
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[2], x[0])
    }
}

/// The selecting update is the Kalman filter's: 200 steps against a
/// textbook Kalman filter (Joseph form, no ukf-core code) to 1e-9, every
/// family.
#[test]
fn a_selecting_sensor_equals_the_kalman_filter() {
    let f = SMatrix::<f64, N, N>::new(
        1.0, 0.1, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.1, //
        0.0, 0.0, 0.0, 1.0,
    );
    let b = SMatrix::<f64, N, 1>::new(0.0, 0.1, 0.0, 0.0);
    let h = SMatrix::<f64, 2, N>::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let qn = SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::new(1e-3, 2e-3, 1e-3, 3e-3));
    let rn = SMatrix::<f64, 2, 2>::new(0.04, 0.01, 0.01, 0.09);
    let p0 = SMatrix::<f64, N, N>::identity() * 2.0;
    for family in families() {
        let opts = FilterOptions {
            family,
            ..FilterOptions::default()
        };
        let mut ukf = Ukf::<N, 2, 1, 9>::new(SVector::zeros(), p0, qn, rn, opts).unwrap();
        let (mut x, mut p) = (SVector::<f64, N>::zeros(), p0);
        for k in 0..200 {
            let t = f64::from(k) * 0.1;
            let u = SVector::<f64, 1>::new(t.sin());
            let z = SVector::<f64, 2>::new(0.3 * t + 0.1 * t.cos(), 0.5 * t - 0.2 * t.sin());
            ukf.predict(&ConstVel, &u, 0.1).unwrap();
            ukf.update(&Positions, &z, &u).unwrap();
            x = f * x + b * u;
            p = f * p * f.transpose() + qn;
            let s = h * p * h.transpose() + rn;
            let gain = p * h.transpose() * s.try_inverse().unwrap();
            x += gain * (z - h * x);
            let i_kh = SMatrix::<f64, N, N>::identity() - gain * h;
            p = i_kh * p * i_kh.transpose() + gain * rn * gain.transpose();
            approx::assert_relative_eq!(ukf.state(), x, epsilon = 1e-9);
            approx::assert_relative_eq!(ukf.covariance(), p, epsilon = 1e-9);
        }
    }
}
