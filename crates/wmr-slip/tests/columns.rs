//! The slip models propagate and measure a batch of sigma points with one
//! sine and cosine for the points that share the first point's heading.
//! Every column must carry exactly the bits of the one-point call.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use ukf_core::{Manifold, MeasurementModel, ProcessModel};
use wmr_slip::filter::{
    Kinematics, PoseVelocitySensor, SlipProcess, SlipStateSpace, State, VelocitySensor,
};
use wmr_slip::{IcrParams, IcrProcess, Integrator, Robot, SlipDynamics, SlipParams};

type Points = SMatrix<f64, 6, 13>;

/// The 13 points `x`, `x ⊕ Lⱼ`, `x ⊕ −Lⱼ` of a lower-triangular `L`, as
/// the filter places them: the three slip columns keep the heading.
fn sigma_points(x: [f64; 6], l: &[f64; 21]) -> Points {
    let x = State::from(x);
    let mut lower = SMatrix::<f64, 6, 6>::zeros();
    let mut k = 0;
    for j in 0..6 {
        for i in j..6 {
            lower[(i, j)] = l[k];
            k += 1;
        }
    }
    let mut pts = Points::zeros();
    pts.set_column(0, &x);
    for j in 0..6 {
        let d = lower.column(j).into_owned();
        pts.set_column(1 + j, &SlipStateSpace.add(&x, &d));
        pts.set_column(7 + j, &SlipStateSpace.add(&x, &(-d)));
    }
    pts
}

fn same_bits<const E: usize>(a: &SMatrix<f64, E, 13>, b: &SMatrix<f64, E, 13>) -> bool {
    a.iter()
        .zip(b.iter())
        .all(|(p, q)| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()))
}

fn processes() -> Vec<Kinematics> {
    let robot = Robot::PAPER;
    let mean = SlipParams {
        i_l: 0.05,
        i_r: -0.05,
        delta: 0.02,
    };
    let mut out = Vec::new();
    for integrator in [Integrator::Euler, Integrator::Rk4, Integrator::Exact] {
        for dynamics in [
            SlipDynamics::RandomWalk,
            SlipDynamics::Travel,
            SlipDynamics::default(),
        ] {
            out.push(Kinematics::SlipRatios(SlipProcess {
                robot,
                integrator,
                dynamics,
                mean,
            }));
        }
    }
    out.push(Kinematics::Icr(IcrProcess {
        robot,
        dynamics: SlipDynamics::default(),
        mean: IcrParams::of_robot(&robot),
    }));
    out
}

/// Each column of `batch` against the one-point `single`, and the columns
/// past `count` untouched.
fn check<const E: usize>(
    pts: &Points,
    count: usize,
    batch: impl Fn(&mut SMatrix<f64, E, 13>),
    single: impl Fn(&State) -> SVector<f64, E>,
) -> bool {
    let sentinel = -7.25;
    let mut got = SMatrix::<f64, E, 13>::repeat(sentinel);
    batch(&mut got);
    let mut want = SMatrix::<f64, E, 13>::repeat(sentinel);
    for i in 0..count {
        want.set_column(i, &single(&pts.column(i).into_owned()));
    }
    same_bits(&got, &want)
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn a_batch_of_points_gets_the_one_point_bits(
        pose in proptest::array::uniform2(-20.0..20.0f64),
        theta in prop_oneof![-3.1..3.1f64, Just(core::f64::consts::PI - 1e-12), Just(-0.0)],
        slip in proptest::array::uniform3(-0.4..0.4f64),
        l in proptest::array::uniform21(-0.3..0.3f64),
        u in proptest::array::uniform2(-30.0..30.0f64),
        count in 1usize..=13,
        nan in proptest::bool::weighted(0.05),
    ) {
        let mut x = [pose[0], pose[1], theta, slip[0], slip[1], slip[2]];
        if nan {
            x[2] = f64::NAN;
        }
        let pts = sigma_points(x, &l);
        let u = SVector::<f64, 2>::from(u);
        let dt = 0.02;
        for f in processes() {
            prop_assert!(check(&pts, count,
                |out| f.transition_columns(&pts, count, &u, dt, out),
                |x| f.transition(x, &u, dt)), "{f:?}");
        }
        let v = VelocitySensor { robot: Robot::PAPER };
        prop_assert!(check(&pts, count, |out| v.measure_columns(&pts, count, &u, out),
            |x| v.measure(x, &u)));
        let pv = PoseVelocitySensor { robot: Robot::PAPER };
        prop_assert!(check(&pts, count, |out| pv.measure_columns(&pts, count, &u, out),
            |x| pv.measure(x, &u)));
    }
}

#[test]
fn points_with_other_headings_get_their_own_sine_and_cosine() {
    // Every point's heading differs from the first's: a cache that gave the
    // first point's sine and cosine to all would move every other column.
    let l: [f64; 21] = core::array::from_fn(|k| 0.01 * (k as f64 + 1.0));
    let mut pts = sigma_points([1.0, 2.0, 0.5, 0.1, -0.1, 0.05], &l);
    for i in 1..13 {
        pts[(2, i)] = 0.5 + 0.01 * i as f64;
    }
    let u = SVector::<f64, 2>::new(8.0, 9.0);
    for f in processes() {
        assert!(check(
            &pts,
            13,
            |out| f.transition_columns(&pts, 13, &u, 0.02, out),
            |x| f.transition(x, &u, 0.02)
        ));
    }
}
