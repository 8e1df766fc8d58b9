//! Slip kinematics against closed forms, integrator error orders, profiles,
//! and the estimation models.

use approx::assert_relative_eq;
use nalgebra::{Matrix2, SVector};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use ukf_core::{Manifold, MeasurementModel, ProcessModel};
use wmr_slip::filter::{
    PoseSensor, PoseVelocitySensor, SlipProcess, SlipStateSpace, VelocitySensor, idx, join_state,
};
use wmr_slip::*;

fn slip() -> SlipParams {
    SlipParams {
        i_l: 0.15,
        i_r: -0.15,
        delta: 0.1,
    }
}

#[test]
fn validation_follows_assumptions_1_and_2() {
    assert!(slip().validate(0.01, 0.01).is_ok());
    assert!(matches!(
        SlipParams {
            i_l: 0.995,
            ..slip()
        }
        .validate(0.01, 0.01),
        Err(SlipError::CompleteSlip {
            field: SlipField::IL,
            ..
        })
    ));
    assert!(matches!(
        SlipParams { i_r: 1.0, ..slip() }.validate(1e-9, 0.01),
        Err(SlipError::CompleteSlip {
            field: SlipField::IR,
            ..
        })
    ));
    // δ = tan(π/2 − 0.005) is within 0.01 rad of complete lateral slip.
    let big = (core::f64::consts::FRAC_PI_2 - 0.005).tan();
    assert!(matches!(
        SlipParams {
            delta: big,
            ..slip()
        }
        .validate(0.01, 0.01),
        Err(SlipError::LateralSlipTooLarge { .. })
    ));
    assert!(matches!(
        SlipParams {
            delta: f64::NAN,
            ..slip()
        }
        .validate(0.01, 0.01),
        Err(SlipError::NonFinite(_))
    ));
    assert!(Robot::new(0.125, -0.5).is_err());
}

#[test]
fn integrator_error_orders() {
    let body = BodyVelocity { v: 2.0, omega: 0.8 };
    let start = Pose {
        x: 0.3,
        y: -0.2,
        theta: 0.4,
    };
    let run = |int: Integrator, dt: f64| {
        let mut p = start;
        let n = (1.0 / dt).round() as usize;
        for _ in 0..n {
            p = int.step(&p, &slip(), &body, dt).unwrap();
        }
        p
    };
    let exact = run(Integrator::Exact, 1.0);
    let exact_fine = run(Integrator::Exact, 0.001);
    // Exact is exact for held inputs: one step of 1 s equals 1000 of 1 ms.
    assert_relative_eq!(exact.x, exact_fine.x, epsilon = 1e-12);
    assert_relative_eq!(exact.y, exact_fine.y, epsilon = 1e-12);
    let err = |p: Pose| ((p.x - exact.x).powi(2) + (p.y - exact.y).powi(2)).sqrt();
    let (e1, e2) = (
        err(run(Integrator::Euler, 0.02)),
        err(run(Integrator::Euler, 0.01)),
    );
    let (r1, r2) = (
        err(run(Integrator::Rk4, 0.1)),
        err(run(Integrator::Rk4, 0.05)),
    );
    println!(
        "Euler 1 s: dt 0.02 -> {e1:.3e} m, dt 0.01 -> {e2:.3e} m; RK4: dt 0.1 -> {r1:.3e}, 0.05 -> {r2:.3e}"
    );
    assert_relative_eq!(e1 / e2, 2.0, epsilon = 0.05); // first order
    assert_relative_eq!(r1 / r2, 16.0, epsilon = 1.0); // fourth order
    // Euler at the paper's Ts over 1 s of this turn: centimetre level.
    assert!(e1 > 1e-3 && e1 < 5e-2, "{e1}");
}

#[test]
fn profiles_compose_and_round_trip_through_serde() {
    let p = SlipProfile {
        i_l: Profile::Step {
            t0: 8.0,
            before: Box::new(Profile::constant(0.0)),
            after: Box::new(Profile::constant(0.15)),
        },
        i_r: Profile::Piecewise {
            segments: vec![
                Segment {
                    from: 0.0,
                    profile: Profile::constant(0.0),
                },
                Segment {
                    from: 5.0,
                    profile: Profile::Sum {
                        terms: vec![
                            Profile::constant(-0.15),
                            Profile::Sinusoid {
                                offset: 0.0,
                                amplitude: 0.01,
                                omega: 1.0,
                                phase: 0.0,
                            },
                        ],
                    },
                },
            ],
        },
        delta: Profile::Sinusoid {
            offset: 0.0,
            amplitude: 0.6,
            omega: 0.2,
            phase: core::f64::consts::FRAC_PI_2,
        },
        noise: Some(SlipNoise {
            std: 0.05,
            clip: 0.1,
        }),
    };
    p.validate().unwrap();
    assert_eq!(p.nominal(7.0).i_l, 0.0);
    assert_eq!(p.nominal(8.0).i_l, 0.15);
    assert_relative_eq!(
        p.nominal(6.0).i_r,
        -0.15 + 0.01 * 6.0_f64.sin(),
        epsilon = 1e-15
    );
    assert_relative_eq!(p.nominal(0.0).delta, 0.6, epsilon = 1e-15);
    let json = serde_json::to_string(&p).unwrap();
    let back: SlipProfile = serde_json::from_str(&json).unwrap();
    assert_eq!(back, p);
    let t = toml::to_string(&p).unwrap();
    let back: SlipProfile = toml::from_str(&t).unwrap();
    assert_eq!(back, p);
    // Unknown keys are rejected, naming the key.
    let bad = r#"{"i_l":{"kind":"constant","value":0.1,"oops":1},"i_r":{"kind":"constant","value":0},"delta":{"kind":"constant","value":0}}"#;
    let e = serde_json::from_str::<SlipProfile>(bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("oops"), "{e}");
    // Invalid profiles.
    let unsorted = Profile::Piecewise {
        segments: vec![
            Segment {
                from: 1.0,
                profile: Profile::constant(0.0),
            },
            Segment {
                from: 0.5,
                profile: Profile::constant(0.0),
            },
        ],
    };
    assert!(unsorted.validate().is_err());
    assert!(
        SlipNoise {
            std: -1.0,
            clip: 0.1
        }
        .validate()
        .is_err()
    );
}

#[test]
fn noise_is_clipped_and_seeded() {
    let p = SlipProfile {
        noise: Some(SlipNoise {
            std: 1.0,
            clip: 0.1,
        }),
        ..SlipProfile::constant(slip())
    };
    let draw = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..200)
            .map(|k| p.sample(k as f64 * 0.02, &mut rng))
            .collect::<Vec<_>>()
    };
    let a = draw(3);
    assert_eq!(a, draw(3), "same seed, same samples");
    assert_ne!(a, draw(4));
    for s in &a {
        assert!((s.i_l - 0.15).abs() <= 0.1 + 1e-15 && (s.delta - 0.1).abs() <= 0.1 + 1e-15);
    }
    // With std = 1 and clip 0.1 most samples sit on the clip.
    assert!(a.iter().filter(|s| (s.i_l - 0.15).abs() > 0.0999).count() > 150);
}

#[test]
fn velocity_sensor_is_the_time_derivative_of_the_process() {
    let f = SlipProcess::paper(Robot::PAPER, Integrator::Exact);
    let x = join_state(
        &Pose {
            x: 1.0,
            y: 2.0,
            theta: 0.5,
        },
        &slip(),
    );
    let u = SVector::<f64, 2>::new(14.0, 18.0);
    let h = 1e-6;
    let fd = (f.transition(&x, &u, h) - x) / h;
    let v = VelocitySensor {
        robot: Robot::PAPER,
    }
    .measure(&x, &u);
    for k in 0..3 {
        assert_relative_eq!(fd[k], v[k], epsilon = 1e-5);
    }
    // The velocity measurement depends on the input.
    let v2 = VelocitySensor {
        robot: Robot::PAPER,
    }
    .measure(&x, &(u * 2.0));
    assert_relative_eq!(v2, v * 2.0, epsilon = 1e-12);
    let pv = PoseVelocitySensor {
        robot: Robot::PAPER,
    }
    .measure(&x, &u);
    assert_eq!(pv[3], v[0]);
    assert_eq!(pv[0], 1.0);
    // Slip states are a random walk.
    assert_eq!(f.transition(&x, &u, 0.02)[idx::DELTA], 0.1);
    // NaN input becomes a non-finite output (a typed error in the filter).
    assert!(f.transition(&x, &SVector::<f64, 2>::new(f64::NAN, 0.0), 0.02)[0].is_nan());
}

#[test]
fn heading_residuals_wrap() {
    let a = SVector::<f64, 3>::new(0.0, 0.0, 3.1);
    let b = SVector::<f64, 3>::new(0.0, 0.0, -3.1);
    assert_relative_eq!(
        PoseSensor.residual(&a, &b)[2],
        6.2 - 2.0 * core::f64::consts::PI,
        epsilon = 1e-12
    );
    let mut x = join_state(
        &Pose {
            x: 0.0,
            y: 0.0,
            theta: 3.1,
        },
        &slip(),
    );
    let mut dx = SVector::<f64, 6>::zeros();
    dx[idx::THETA] = 0.1;
    x = SlipStateSpace.add(&x, &dx);
    assert!(x[idx::THETA] < 0.0, "wrapped into [-π, π)");
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn t_times_t_inverse_is_identity(il in -0.9..0.9f64, ir in -0.9..0.9f64, r in 0.05..0.5f64, b in 0.2..1.0f64) {
        let robot = Robot::new(r, b).unwrap();
        let s = SlipParams { i_l: il, i_r: ir, delta: 0.0 };
        let t = t_matrix(&robot, &s);
        let ti = t_inverse(&robot, &s, 1e-6).unwrap();
        prop_assert!((t * ti - Matrix2::identity()).norm() < 1e-10);
        prop_assert!((ti * t - Matrix2::identity()).norm() < 1e-10);
    }

    #[test]
    fn exact_integrator_derivative_is_eq9(th in -3.0..3.0f64, d in -0.5..0.5f64, v in -3.0..3.0f64, w in -2.0..2.0f64) {
        let s = SlipParams { i_l: 0.0, i_r: 0.0, delta: d };
        let p = Pose { x: 0.0, y: 0.0, theta: th };
        let body = BodyVelocity { v, omega: w };
        let h = 1e-6;
        let a = Integrator::Exact.step(&p, &s, &body, h).unwrap();
        let r = pose_rate(&p, &s, &body);
        prop_assert!(((a.x - p.x) / h - r.x).abs() < 1e-4);
        prop_assert!(((a.y - p.y) / h - r.y).abs() < 1e-4);
    }
}

/// The process model as it was written before it skipped the checks of
/// `Integrator::step` (the public, checked step): `None` where that step
/// refuses its input.
fn checked_transition(
    f: &SlipProcess,
    x: &SVector<f64, 6>,
    u: &SVector<f64, 2>,
    dt: f64,
) -> Option<SVector<f64, 6>> {
    let (pose, slip) = filter::split_state(x);
    let wheels = WheelSpeeds {
        left: u[0],
        right: u[1],
    };
    let body = body_velocity(&f.robot, &slip, &wheels);
    let p = f.integrator.step(&pose, &slip, &body, dt).ok()?;
    let mut y = *x;
    (y[idx::X], y[idx::Y], y[idx::THETA]) = (p.x, p.y, ukf_core::wrap_angle(p.theta));
    let d = wheel_travel(&f.robot, [u[0], u[1]], dt);
    let m = [f.mean.i_r, f.mean.i_l, f.mean.delta];
    let a = f
        .dynamics
        .advance([x[idx::I_R], x[idx::I_L], x[idx::DELTA]], m, d);
    (y[idx::I_R], y[idx::I_L], y[idx::DELTA]) = (a[0], a[1], a[2]);
    Some(y)
}

const INTEGRATORS: [Integrator; 3] = [Integrator::Euler, Integrator::Rk4, Integrator::Exact];

fn process(integrator: usize, dynamics: usize) -> SlipProcess {
    let dynamics = [
        SlipDynamics::RandomWalk,
        SlipDynamics::Travel,
        SlipDynamics::GaussMarkov { length: 20.0 },
    ][dynamics];
    SlipProcess {
        robot: Robot::PAPER,
        integrator: INTEGRATORS[integrator],
        dynamics,
        mean: SlipParams {
            i_l: 0.05,
            i_r: -0.02,
            delta: 0.01,
        },
    }
}

#[test]
fn a_step_that_is_not_a_positive_finite_time_gives_nan() {
    let x = join_state(
        &Pose {
            x: 1.0,
            y: 2.0,
            theta: 0.3,
        },
        &slip(),
    );
    let u = SVector::<f64, 2>::new(14.0, 18.0);
    for dt in [0.0, -0.02, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for k in 0..3 {
            let y = process(k, 0).transition(&x, &u, dt);
            assert!(y.iter().all(|v| v.is_nan()), "{dt}: {y}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// Where the checked step accepts its input the transition computes
    /// the same bits; where it refuses (a body speed that overflows), the
    /// transition's output is not finite either.
    #[test]
    fn the_transition_is_the_checked_step_bit_for_bit(
        pose in proptest::array::uniform3(-10.0..10.0f64),
        slip in proptest::array::uniform3(-0.9..0.9f64),
        u in proptest::array::uniform2(prop_oneof![-40.0..40.0f64, Just(1e308), Just(-1e308)]),
        dt in 1e-4..0.5f64, integrator in 0..3usize, dynamics in 0..3usize,
    ) {
        let f = process(integrator, dynamics);
        let x = SVector::<f64, 6>::from([pose[0], pose[1], pose[2], slip[0], slip[1], slip[2]]);
        let u = SVector::<f64, 2>::from(u);
        let y = f.transition(&x, &u, dt);
        match checked_transition(&f, &x, &u, dt) {
            Some(r) => for k in 0..6 {
                prop_assert_eq!(y[k].to_bits(), r[k].to_bits(), "entry {}: {} against {}", k, y[k], r[k]);
            },
            None => prop_assert!(y.iter().any(|v| !v.is_finite()), "{}", y),
        }
    }

    /// The Euler step along eq 9's direction is the Euler step, bit for
    /// bit, and the direction is what `pose_rate` moves along per unit
    /// `v`; against the closed form of the direction, `(cos θ + δ sin θ,
    /// sin θ − δ cos θ)` with `f64`'s own sine and cosine, to rounding.
    #[test]
    fn euler_along_the_direction_is_the_euler_step(
        pose in proptest::array::uniform3(-10.0..10.0f64),
        slip in proptest::array::uniform3(-0.9..0.9f64),
        body in proptest::array::uniform2(-5.0..5.0f64),
        dt in 1e-4..0.5f64,
    ) {
        let p = wmr_slip::Pose { x: pose[0], y: pose[1], theta: pose[2] };
        let s = wmr_slip::SlipParams { i_l: slip[0], i_r: slip[1], delta: slip[2] };
        let b = wmr_slip::BodyVelocity { v: body[0], omega: body[1] };
        let d = wmr_slip::motion_direction(p.theta, s.delta);
        let along = wmr_slip::Integrator::euler_along(&p, d, &b, dt);
        let euler = wmr_slip::Integrator::Euler.step(&p, &s, &b, dt).unwrap();
        let bits = |q: &wmr_slip::Pose| [q.x.to_bits(), q.y.to_bits(), q.theta.to_bits()];
        prop_assert_eq!(bits(&along), bits(&euler));
        let r = wmr_slip::pose_rate(&p, &s, &b);
        prop_assert_eq!([r.x.to_bits(), r.y.to_bits()], [(b.v * d[0]).to_bits(), (b.v * d[1]).to_bits()]);
        let (sn, cs) = p.theta.sin_cos();
        prop_assert!((d[0] - (cs + s.delta * sn)).abs() <= 1e-15 && (d[1] - (sn - s.delta * cs)).abs() <= 1e-15);
    }

    /// A NaN or an infinity anywhere in the state or the input reaches
    /// the output: the filter's finiteness check catches it without a
    /// check per sigma point in the model.
    #[test]
    fn non_finite_input_gives_non_finite_output(
        pose in proptest::array::uniform3(-10.0..10.0f64),
        slip in proptest::array::uniform3(prop_oneof![-0.9..0.9f64, Just(0.0), Just(1.0)]),
        u in proptest::array::uniform2(prop_oneof![-40.0..40.0f64, Just(0.0)]),
        at in 0..8usize, bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        dt in 1e-4..0.5f64, integrator in 0..3usize, dynamics in 0..3usize,
    ) {
        let f = process(integrator, dynamics);
        let mut v = [pose[0], pose[1], pose[2], slip[0], slip[1], slip[2], u[0], u[1]];
        v[at] = bad;
        let x = SVector::<f64, 6>::from([v[0], v[1], v[2], v[3], v[4], v[5]]);
        let y = f.transition(&x, &SVector::<f64, 2>::new(v[6], v[7]), dt);
        prop_assert!(y.iter().any(|e| !e.is_finite()), "{:?} -> {}", v, y);
    }
}
