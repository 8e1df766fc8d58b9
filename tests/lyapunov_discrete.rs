//! The Lyapunov argument in discrete time, across crates: the plant
//! (`wmr-slip`, explicit Euler at T_s = 0.02 s as in the paper), the
//! controller with wheel saturation and the discrete barier
//! (`unified-control`), the potential (`avoidance-potential`).

use avoidance_potential::{Obstacle, Obstacles, Region};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use unified_control::{ControllerConfig, Reference, UnifiedController};
use wmr_slip::{Integrator, Pose, SlipParams, body_velocity};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 128,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    }
}

/// Run the closed loop with a frozen reference; returns (V per step,
/// minimal clearance d − l).
fn run(
    start: Pose,
    reference: Reference,
    ob: &[Obstacle],
    slip: SlipParams,
    cfg: ControllerConfig,
    steps: usize,
) -> (Vec<f64>, f64) {
    // The law's V (eqs 40–46): parking holds the heading at the goal and
    // leaves eq 40's e₃ term alone, so it is outside this argument (R29).
    let cfg = ControllerConfig {
        parking: None,
        ..cfg
    };
    let mut ctl = UnifiedController::new(cfg).unwrap();
    let mut pose = start;
    let mut vs = Vec::with_capacity(steps);
    let mut min_h = f64::INFINITY;
    for _ in 0..steps {
        let field = Obstacles(ob);
        if field.region(pose.x, pose.y) == Region::Avoidance {
            min_h = min_h.min(field.clearance(pose.x, pose.y).unwrap().1);
            break;
        }
        let out = ctl.step(&pose, &slip, &reference, ob).unwrap();
        vs.push(out.lyapunov);
        let body = body_velocity(&cfg.robot, &slip, &out.wheels);
        pose = Integrator::Euler.step(&pose, &slip, &body, cfg.ts).unwrap();
        min_h = min_h.min(field.clearance(pose.x, pose.y).unwrap().1);
    }
    (vs, min_h)
}

/// The printed law at the paper's gains and the repaired default.
fn laws() -> impl Strategy<Value = ControllerConfig> {
    prop_oneof![
        Just(ControllerConfig::paper()),
        Just(ControllerConfig::default())
    ]
}

prop_compose! {
    fn slip()(il in -0.3..0.3f64, ir in -0.3..0.3f64, d in -0.3..0.3f64) -> SlipParams {
        SlipParams { i_l: il, i_r: ir, delta: d }
    }
}

proptest! {
    #![proptest_config(config())]

    /// Starting inside the detection region with the reference frozen
    /// (Assumption 4), V(k+1) ≤ V(k) + tol at every step.
    #[test]
    fn v_does_not_increase_inside_detection(
        frac in 0.1..0.9f64, ang in -3.1..3.1f64, th in -3.1..3.1f64,
        rd in 0.0..8.0f64, rang in -3.1..3.1f64, s in slip(), cfg in laws(),
    ) {
        let ob = [Obstacle::circle(0.0, 0.0, 2.0, 4.0).unwrap()];
        let d = 2.0 + 2.0 * frac;
        let start = Pose { x: d * ang.cos(), y: d * ang.sin(), theta: th };
        let reference = Reference { x: rd * rang.cos(), y: rd * rang.sin(), xdot: 0.0, ydot: 0.0, ..Reference::default() };
        let (vs, _) = run(start, reference, &ob, s, cfg, 50);
        for w in vs.windows(2) {
            prop_assert!(w[1] <= w[0] + 1e-2 * w[0].max(1.0), "V rose from {} to {}", w[0], w[1]);
        }
    }

    /// From any start outside the avoidance region, heading anywhere, with a
    /// reference anywhere (even inside the obstacle), the robot never
    /// reaches d ≤ l.
    #[test]
    fn never_reaches_the_avoidance_radius(
        dist in 2.01..12.0f64, ang in -3.1..3.1f64, th in -3.1..3.1f64,
        rd in 0.0..12.0f64, rang in -3.1..3.1f64, s in slip(), cfg in laws(),
    ) {
        let ob = [Obstacle::circle(0.0, 0.0, 2.0, 4.0).unwrap()];
        let start = Pose { x: dist * ang.cos(), y: dist * ang.sin(), theta: th };
        let reference = Reference { x: rd * rang.cos(), y: rd * rang.sin(), xdot: 0.0, ydot: 0.0, ..Reference::default() };
        let (_, min_h) = run(start, reference, &ob, s, cfg, 300);
        prop_assert!(min_h > 0.0, "reached d − l = {min_h}");
    }

    /// The default policy keeps the reference moving: with a reference that
    /// drives straight through the obstacle at up to 2 m/s, the repaired
    /// default (feed-forward, and v̄ < v_r possible) never reaches d ≤ l.
    #[test]
    fn a_moving_reference_through_the_obstacle_never_drags_the_robot_in(
        dist in 4.5..10.0f64, ang in -3.1..3.1f64, th in -3.1..3.1f64,
        speed in 0.5..2.0f64, offset in -1.5..1.5f64, s in slip(),
    ) {
        let ob = [Obstacle::circle(0.0, 0.0, 2.0, 4.0).unwrap()];
        let cfg = ControllerConfig::default();
        let (c, sn) = (ang.cos(), ang.sin());
        // The reference starts where the robot is and heads past the centre.
        let (x0, y0) = (dist * c, dist * sn);
        let (vx, vy) = (-speed * c, -speed * sn);
        let mut ctl = UnifiedController::new(cfg).unwrap();
        let mut pose = Pose { x: x0 - offset * sn, y: y0 + offset * c, theta: th };
        let field = Obstacles(&ob);
        for k in 0..600 {
            let t = k as f64 * cfg.ts;
            let r = Reference { x: x0 + vx * t, y: y0 + vy * t, xdot: vx, ydot: vy, ..Reference::default() };
            prop_assert!(field.region(pose.x, pose.y) != Region::Avoidance, "collided at step {k}");
            let out = ctl.step(&pose, &s, &r, &ob).unwrap();
            let body = body_velocity(&cfg.robot, &s, &out.wheels);
            pose = Integrator::Euler.step(&pose, &s, &body, cfg.ts).unwrap();
        }
        prop_assert!(field.clearance(pose.x, pose.y).unwrap().1 > 0.0);
    }
}

#[test]
fn without_the_barrier_a_fast_robot_tunnels_through_l() {
    // Discrete time breaks eq 48: with generous wheel limits the Euler step
    // T_s · v can jump across the thin shell where V_ob blows up. Start
    // 2.2 m from a 2 m obstacle, the reference on its far side.
    let ob = [Obstacle::circle(0.0, 0.0, 2.0, 4.0).unwrap()];
    let start = Pose {
        x: -2.2,
        y: 0.0,
        theta: 0.0,
    };
    let reference = Reference {
        x: 6.0,
        y: 0.0,
        xdot: 0.0,
        ydot: 0.0,
        ..Reference::default()
    };
    let mut cfg = ControllerConfig::paper();
    cfg.limits = wmr_slip::WheelLimits {
        left: 1000.0,
        right: 1000.0,
    };
    // The law as printed: no discrete-time guard at all.
    cfg.barrier = None;
    cfg.lyapunov_guard = false;
    let (_, h_raw) = run(start, reference, &ob, SlipParams::NONE, cfg, 100);
    // The barrier alone (what protects a moving reference, where the
    // Lyapunov guard is inactive).
    cfg.barrier = Some(unified_control::DiscreteBarrier { gamma: 0.5 });
    let (_, h_barrier) = run(start, reference, &ob, SlipParams::NONE, cfg, 100);
    // The Lyapunov step guard alone (frozen reference).
    cfg.barrier = None;
    cfg.lyapunov_guard = true;
    let (_, h_guard) = run(start, reference, &ob, SlipParams::NONE, cfg, 100);
    println!(
        "min clearance: raw law {h_raw:.3}, barrier {h_barrier:.3}, Lyapunov guard {h_guard:.3}"
    );
    assert!(
        h_raw <= 0.0,
        "expected tunnelling without any guard: {h_raw}"
    );
    assert!(h_barrier > 0.0, "the barrier must prevent it: {h_barrier}");
    assert!(
        h_guard > 0.0,
        "the Lyapunov guard must prevent it: {h_guard}"
    );
}

#[test]
fn without_the_lyapunov_guard_v_jumps_when_e_overshoots_zero() {
    // k₁ T_s = 1: one Euler step can carry E through zero, θ_r flips by π
    // and ½e₃² jumps by ~π²/2 — the discrete law alone does not give eq 46.
    let ob = [Obstacle::circle(0.0, 0.0, 2.0, 4.0).unwrap()];
    let start = Pose {
        x: 2.2,
        y: 0.0,
        theta: 0.0,
    };
    let reference = Reference {
        x: 0.0,
        y: 0.0,
        xdot: 0.0,
        ydot: 0.0,
        ..Reference::default()
    };
    let mut cfg = ControllerConfig::paper();
    cfg.lyapunov_guard = false;
    let (vs, _) = run(start, reference, &ob, SlipParams::NONE, cfg, 50);
    let worst = vs
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::NEG_INFINITY, f64::max);
    println!("largest V increase without the guard: {worst:.3}");
    assert!(worst > 1.0, "{worst}");
    let (vs, _) = run(
        start,
        reference,
        &ob,
        SlipParams::NONE,
        ControllerConfig::paper(),
        50,
    );
    assert!(vs.windows(2).all(|w| w[1] <= w[0] + 1e-9 * w[0].max(1.0)));
}
