//! The paper's straight-line study (section 5.1) with known slip: every
//! detection policy, the discrete barrier on and off.

use avoidance_potential::{Obstacle, Obstacles, Region};
use core::f64::consts::FRAC_PI_4;
use unified_control::{
    ControllerConfig, DetectionPolicy, ReferenceGovernor, UnicycleReference, UnifiedController,
};
use wmr_slip::{Integrator, Pose, SlipParams, body_velocity};

/// Summary of one closed-loop run.
#[derive(Debug)]
struct Run {
    min_clearance: f64,
    collided: bool,
    /// Time (s) spent inside the detection region.
    inside: f64,
    /// Tracking error ‖e‖ at the end.
    final_error: f64,
    /// Progress along the line at the end (m).
    progress: f64,
}

fn simulate(
    policy: DetectionPolicy,
    config: ControllerConfig,
    slip: SlipParams,
    seconds: f64,
) -> Run {
    let ob = [Obstacle::circle(8.0, 10.0, 2.0, 4.0).unwrap()];
    let line = UnicycleReference {
        x0: 0.0,
        y0: 0.0,
        theta0: FRAC_PI_4,
        v: 2.0,
        omega: 0.0,
    };
    let mut gov = ReferenceGovernor::new(line, policy);
    let mut ctl = UnifiedController::new(config).unwrap();
    let mut pose = Pose {
        x: -2.0,
        y: -2.0,
        theta: FRAC_PI_4,
    };
    let ts = config.ts;
    let steps = (seconds / ts).round() as usize;
    let mut run = Run {
        min_clearance: f64::INFINITY,
        collided: false,
        inside: 0.0,
        final_error: 0.0,
        progress: 0.0,
    };
    for k in 0..steps {
        let t = k as f64 * ts;
        let field = Obstacles(&ob);
        let region = field.region(pose.x, pose.y);
        if region == Region::Avoidance {
            run.collided = true;
            break;
        }
        if region == Region::Detection {
            run.inside += ts;
        }
        let r = gov.reference(t, region, &ob);
        let out = match ctl.step(&pose, &slip, &r, &ob) {
            Ok(o) => o,
            Err(_) => {
                run.collided = true;
                break;
            }
        };
        // The error of this step's pose against this step's reference.
        run.final_error = ((pose.x - r.x).powi(2) + (pose.y - r.y).powi(2)).sqrt();
        let body = body_velocity(&config.robot, &slip, &out.wheels);
        pose = Integrator::Euler.step(&pose, &slip, &body, ts).unwrap();
        run.min_clearance = run
            .min_clearance
            .min(field.clearance(pose.x, pose.y).unwrap().1);
        run.progress = (pose.x + pose.y) / 2f64.sqrt();
    }
    run
}

const SLIP: SlipParams = SlipParams {
    i_l: 0.15,
    i_r: -0.15,
    delta: 0.05,
};

#[test]
fn continue_and_freeze_beyond_pass_the_obstacle_and_return_to_tracking() {
    for barrier in [true, false] {
        for policy in [DetectionPolicy::Continue, DetectionPolicy::FreezeBeyond] {
            let mut c = ControllerConfig::paper();
            if !barrier {
                c.barrier = None;
            }
            let r = simulate(policy, c, SLIP, 20.0);
            println!("{policy:?} (barrier {barrier}): {r:?}");
            assert!(!r.collided && r.min_clearance > 0.5, "{policy:?}: {r:?}");
            assert!(
                r.inside > 0.5 && r.inside < 6.0,
                "{policy:?} must enter and leave the detection region: {r:?}"
            );
            assert!(r.progress > 35.0, "{policy:?} stalled: {r:?}");
            // Back on the reference: the steady lag is v_r / k1 = 4 cm.
            assert!(r.final_error < 0.1, "{policy:?}: {r:?}");
        }
    }
    assert_eq!(DetectionPolicy::default(), DetectionPolicy::Continue);
}

#[test]
fn the_papers_freeze_stalls_inside_the_detection_region() {
    // Assumption 4 as printed freezes the reference where it is when the
    // robot enters the detection region — 4 cm ahead of the robot, on the
    // detection boundary. E = e + ∇V_ob then has a zero inside the region:
    // the robot parks there for good, and the reference never unfreezes.
    for policy in [
        DetectionPolicy::FreezeAndJump,
        DetectionPolicy::FreezeAndResume,
    ] {
        let r = simulate(policy, ControllerConfig::paper(), SLIP, 20.0);
        println!("{policy:?}: {r:?}");
        assert!(!r.collided);
        assert!(r.inside > 15.0, "{policy:?} expected to stall: {r:?}");
        assert!(r.progress < 12.0, "{policy:?} expected to stall: {r:?}");
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    use unified_control::{ControlError, Gains, Reference};
    let ok = ControllerConfig::paper();
    let cases: [(ControllerConfig, &str); 5] = [
        (
            ControllerConfig {
                gains: Gains { k1: 0.0, k2: 20.0 },
                ..ok
            },
            "k1",
        ),
        (
            ControllerConfig {
                gains: Gains { k1: 50.0, k2: -1.0 },
                ..ok
            },
            "k2",
        ),
        (ControllerConfig { ts: 0.0, ..ok }, "ts"),
        (
            ControllerConfig {
                limits: wmr_slip::WheelLimits {
                    left: 0.0,
                    right: 10.0,
                },
                ..ok
            },
            "omega_max",
        ),
        (
            ControllerConfig {
                barrier: Some(unified_control::DiscreteBarrier { gamma: 1.5 }),
                ..ok
            },
            "gamma",
        ),
    ];
    for (c, name) in cases {
        match UnifiedController::new(c) {
            Err(ControlError::InvalidConfig(msg)) => assert!(msg.contains(name), "{msg}"),
            other => panic!("{name}: {other:?}"),
        }
    }
    let mut ctl = UnifiedController::new(ok).unwrap();
    let r = Reference {
        x: 0.0,
        y: 0.0,
        xdot: 0.0,
        ydot: 0.0,
        ..Reference::default()
    };
    let nan = Pose {
        x: f64::NAN,
        y: 0.0,
        theta: 0.0,
    };
    assert!(matches!(
        ctl.step(&nan, &SlipParams::NONE, &r, &[]),
        Err(ControlError::NonFinite(_))
    ));
    // l ≥ L in an obstacle built by hand (the fields are public).
    let bad = Obstacle {
        x: 5.0,
        y: 5.0,
        l: 4.0,
        big_l: 2.0,
        alpha_c: 1.0,
        beta_c: 1.0,
    };
    let p = Pose {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };
    assert!(matches!(
        ctl.step(&p, &SlipParams::NONE, &r, &[bad]),
        Err(ControlError::Obstacle(_))
    ));
    // Inside the avoidance region.
    let ob = Obstacle::circle(0.5, 0.0, 2.0, 4.0).unwrap();
    assert!(matches!(
        ctl.step(&p, &SlipParams::NONE, &r, &[ob]),
        Err(ControlError::Collision { .. })
    ));
    // î = 1 does not blow up: the wheel speed saturates (Remark 6).
    let out = ctl
        .step(
            &Pose {
                x: -3.0,
                y: 0.0,
                theta: 0.0,
            },
            &SlipParams {
                i_l: 1.0,
                i_r: 1.0,
                delta: 0.0,
            },
            &r,
            &[],
        )
        .unwrap();
    assert!(out.saturated && out.wheels.left.is_finite());
}

#[test]
fn remark7_zero_controller_at_e_zero() {
    use unified_control::Reference;
    let mut ctl = UnifiedController::new(ControllerConfig::paper()).unwrap();
    let p = Pose {
        x: 1.0,
        y: 2.0,
        theta: 0.3,
    };
    let out = ctl
        .step(
            &p,
            &SlipParams::NONE,
            &Reference {
                x: 1.0,
                y: 2.0,
                xdot: 0.0,
                ydot: 0.0,
                ..Reference::default()
            },
            &[],
        )
        .unwrap();
    assert!(out.singular);
    assert_eq!((out.command.v, out.command.omega), (0.0, 0.0));
    assert_eq!(out.wheels, wmr_slip::WheelSpeeds::default());
}

#[test]
fn theta_r_rate_is_causal_and_unwrapped() {
    use unified_control::{Reference, ThetaRate};
    // θ_r sweeps through ±π: the backward difference must not spike by 2π/T.
    for method in [ThetaRate::BackwardDifference, ThetaRate::ErrorDifference] {
        let mut ctl = UnifiedController::new(ControllerConfig {
            theta_rate: method,
            barrier: None,
            ..ControllerConfig::paper()
        })
        .unwrap();
        let mut last = None;
        for k in 0..200 {
            let a = 3.0 + 0.01 * k as f64; // reference direction angle, crosses π at k ≈ 14
            let r = Reference {
                x: 5.0 * a.cos(),
                y: 5.0 * a.sin(),
                xdot: 0.0,
                ydot: 0.0,
                ..Reference::default()
            };
            let out = ctl
                .step(&Pose::default(), &SlipParams::NONE, &r, &[])
                .unwrap();
            if k > 0 {
                // θ_r = a, so θ̇_r = 0.01 / 0.02 = 0.5 rad/s (eq 28 on the
                // chord of E is O(Δa²) off).
                let tol = if method == ThetaRate::BackwardDifference {
                    1e-9
                } else {
                    1e-4
                };
                assert!(
                    (out.theta_r_rate - 0.5).abs() < tol,
                    "{method:?} step {k}: {}",
                    out.theta_r_rate
                );
            }
            last = Some(out.theta_r);
        }
        assert!(last.unwrap() < 0.0, "θ_r must have wrapped");
    }
}

#[test]
fn the_repaired_law_and_kanayama_pass_the_obstacle_and_converge_to_zero() {
    use unified_control::Law;
    // Known slip, no sensor noise: the feed-forward law leaves no v_r/k₁ lag.
    for law in [Law::FeedForward, Law::Kanayama] {
        let c = ControllerConfig {
            law,
            ..ControllerConfig::default()
        };
        let r = simulate(DetectionPolicy::Continue, c, SLIP, 20.0);
        println!("{law:?}: {r:?}");
        assert!(!r.collided && r.min_clearance > 0.5, "{law:?}: {r:?}");
        assert!(r.inside > 0.5 && r.progress > 35.0, "{law:?}: {r:?}");
        assert!(r.final_error < 2e-3, "{law:?} must converge: {r:?}");
    }
    // The printed law keeps its lag of v_r/k₁ = 4 cm.
    let p = simulate(
        DetectionPolicy::Continue,
        ControllerConfig::paper(),
        SLIP,
        20.0,
    );
    assert!(p.final_error > 0.03, "{p:?}");
}

#[test]
fn the_default_law_turns_smoothly_on_the_reference() {
    use unified_control::{Reference, Trajectory};
    // On a circle of radius 10 m at 2 m/s, starting on it and aligned, the
    // feed-forward law commands exactly the reference's v_r and ω_r.
    let circle = UnicycleReference {
        x0: 10.0,
        y0: 0.0,
        theta0: core::f64::consts::FRAC_PI_2,
        v: 2.0,
        omega: 0.2,
    };
    let r = Reference::from(circle.sample(0.0));
    let mut ctl = UnifiedController::new(ControllerConfig::default()).unwrap();
    let pose = Pose {
        x: 10.0,
        y: 0.0,
        theta: core::f64::consts::FRAC_PI_2,
    };
    let out = ctl.step(&pose, &SlipParams::NONE, &r, &[]).unwrap();
    assert!((out.command.v - 2.0).abs() < 1e-12, "{:?}", out.command);
    assert!((out.command.omega - 0.2).abs() < 1e-12, "{:?}", out.command);
}
