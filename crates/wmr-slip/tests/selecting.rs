//! The pose and heading sensors declare `MeasurementModel::SELECTS`, and
//! the pose-and-velocity sensor `MeasurementModel::SELECTS_LEADING`, so the
//! filter updates them (the latter's pose rows) in closed form. Checked
//! against the same sensors with the declaration hidden (the sigma-point
//! update), on the joint slip state with its wrapped heading.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use ukf_core::{FilterOptions, Manifold, MeasurementModel, SigmaFilter, Ukf};
use wmr_slip::Robot;
use wmr_slip::filter::{HeadingSensor, PoseSensor, PoseVelocitySensor, SlipStateSpace, idx};

/// `H` with its declaration hidden: the update runs on sigma points.
struct Points<H>(H);

impl<const K: usize, H: Manifold<K>> Manifold<K> for Points<H> {
    fn residual(&self, a: &SVector<f64, K>, b: &SVector<f64, K>) -> SVector<f64, K> {
        self.0.residual(a, b)
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, K, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, K> {
        self.0.mean(p, w, n)
    }
}

impl<const K: usize, H: MeasurementModel<6, K, 2>> MeasurementModel<6, K, 2> for Points<H> {
    fn measure(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, K> {
        self.0.measure(x, u)
    }
}

type Filter<const K: usize> = Ukf<6, K, 2, 13, SlipStateSpace>;

fn filter<const K: usize>(x: [f64; 6], spread: [f64; 6], r: f64) -> Filter<K> {
    // A correlated P: diag(spread) plus a rank-one coupling of x, θ and δ.
    let mut p = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from(spread));
    let c = SVector::<f64, 6>::from([0.3, 0.0, 0.2, 0.0, 0.0, 0.1]);
    p += c * c.transpose() * 0.05;
    let q = SMatrix::<f64, 6, 6>::identity() * 1e-4;
    let r = SMatrix::<f64, K, K>::identity() * r;
    Filter::<K>::with_space(SlipStateSpace, x.into(), p, q, r, FilterOptions::default())
        .expect("valid filter")
}

fn close<const K: usize>(a: &ukf_core::StepRecord<6, K>, b: &ukf_core::StepRecord<6, K>) {
    let tol = 1e-12;
    assert!((a.posterior_mean - b.posterior_mean).amax() < tol);
    assert!((a.posterior_cov - b.posterior_cov).amax() < tol);
    assert!((a.gain - b.gain).amax() < tol);
    assert!((a.innovation - b.innovation).amax() < tol);
    assert!((a.innovation_cov - b.innovation_cov).amax() < tol);
    assert!((a.nis - b.nis).abs() < 1e-9 * (1.0 + a.nis.abs()));
    assert!((a.log_likelihood - b.log_likelihood).abs() < 1e-9 * (1.0 + a.nis.abs()));
}

#[test]
fn the_declared_rows_are_what_the_sensors_measure() {
    let x = SVector::<f64, 6>::from([1.5, -2.5, 3.1, 0.1, -0.2, 0.05]);
    let u = SVector::<f64, 2>::new(3.0, 4.0);
    let rows = PoseSensor::SELECTS.expect("the pose sensor selects");
    assert_eq!(rows, [idx::X, idx::Y, idx::THETA]);
    let z = PoseSensor.measure(&x, &u);
    for (i, &r) in rows.iter().enumerate() {
        assert_eq!(z[i], x[r]);
    }
    let rows = HeadingSensor::SELECTS.expect("the heading sensor selects");
    assert_eq!(HeadingSensor.measure(&x, &u)[0], x[rows[0]]);
    let pv = PoseVelocitySensor {
        robot: Robot::PAPER,
    };
    let rows = PoseVelocitySensor::SELECTS_LEADING;
    assert_eq!(rows, [idx::X, idx::Y, idx::THETA]);
    let z = pv.measure(&x, &u);
    for (i, &r) in rows.iter().enumerate() {
        assert_eq!(z[i].to_bits(), x[r].to_bits());
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// One update from a random prior: the closed form equals the sigma
    /// points, the heading written a turn away half the time (the wrapped
    /// residual) and near ±π (the wrapped state).
    #[test]
    fn the_closed_form_update_equals_the_sigma_points(
        pose in proptest::array::uniform2(-5.0..5.0f64),
        theta in -3.1..3.1f64,
        slip in proptest::array::uniform3(-0.5..0.5f64),
        spread in proptest::array::uniform6(1e-4..0.2f64),
        z in proptest::array::uniform3(-0.3..0.3f64),
        turn in proptest::bool::ANY,
        r in 1e-4..1e-1f64,
    ) {
        let x = [pose[0], pose[1], theta, slip[0], slip[1], slip[2]];
        let u = SVector::<f64, 2>::new(2.0, 2.5);
        let wrap = if turn { 2.0 * core::f64::consts::PI } else { 0.0 };
        let zp = SVector::<f64, 3>::new(x[0] + z[0], x[1] + z[1], x[2] + z[2] + wrap);
        let (mut a, mut b) = (filter::<3>(x, spread, r), filter::<3>(x, spread, r));
        let ra = *a.update(&PoseSensor, &zp, &u).expect("closed form");
        let rb = *b.update(&Points(PoseSensor), &zp, &u).expect("sigma points");
        close(&ra, &rb);
        let zh = SVector::<f64, 1>::new(x[2] + z[2] - wrap);
        let (mut a, mut b) = (filter::<1>(x, spread, r), filter::<1>(x, spread, r));
        let ra = *a.update(&HeadingSensor, &zh, &u).expect("closed form");
        let rb = *b.update(&Points(HeadingSensor), &zh, &u).expect("sigma points");
        close(&ra, &rb);
        let pv = PoseVelocitySensor { robot: Robot::PAPER };
        let v = pv.measure(&x.into(), &u);
        let zv = SVector::<f64, 6>::from([
            zp[0], zp[1], zp[2], v[3] + z[0], v[4] - z[1], v[5] + z[2],
        ]);
        let (mut a, mut b) = (filter::<6>(x, spread, r), filter::<6>(x, spread, r));
        let ra = *a.update(&pv, &zv, &u).expect("leading rows in closed form");
        let rb = *b.update(&Points(pv), &zv, &u).expect("sigma points");
        close(&ra, &rb);
        // The pose rows' spread is P⁻'s own block: the closed form ran.
        prop_assert_eq!(ra.measurement_spread[(1, 0)], ra.prior_cov[(1, 0)]);
    }
}
