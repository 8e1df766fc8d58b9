//! Property tests of the Lyapunov argument (eqs 40–48) in continuous time,
//! for the printed law (eq 33) and the repaired feed-forward law (R23).
//! V = ½(e₁² + e₂² + e₃²) + V_ob.

use avoidance_potential::{Obstacle, Region};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use unified_control::lyapunov::{ClosedLoop, lyapunov};
use unified_control::{ControllerConfig, Gains, Law, Reference, SignConvention};
use wmr_slip::{Pose, Robot, SlipParams};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    }
}

prop_compose! {
    fn slip()(il in -0.4..0.4f64, ir in -0.4..0.4f64, d in -0.6..0.6f64) -> SlipParams {
        SlipParams { i_l: il, i_r: ir, delta: d }
    }
}
prop_compose! {
    fn gains()(k1 in 0.1..60.0f64, k2 in 0.1..30.0f64) -> Gains { Gains { k1, k2 } }
}
prop_compose! {
    fn pose()(x in -10.0..10.0f64, y in -10.0..10.0f64, th in -3.1..3.1f64) -> Pose { Pose { x, y, theta: th } }
}

fn stable() -> impl Strategy<Value = SignConvention> {
    prop_oneof![Just(SignConvention::Forward), Just(SignConvention::Reverse)]
}

fn closed_loop(g: Gains, s: SlipParams, convention: SignConvention, eta: f64) -> ClosedLoop {
    ClosedLoop {
        controller: ControllerConfig {
            gains: g,
            robot: Robot::PAPER,
            convention,
            ..ControllerConfig::paper()
        },
        true_slip: s,
        est_slip: s,
        rate_error: eta,
    }
}

/// The repaired law with gains `g` and feedback limit `limit`.
fn feed_forward(g: Gains, s: SlipParams, limit: Option<f64>, eta: f64) -> ClosedLoop {
    ClosedLoop {
        controller: ControllerConfig {
            law: Law::FeedForward,
            gains: g,
            feedback_limit: limit,
            ..ControllerConfig::default()
        },
        true_slip: s,
        est_slip: s,
        rate_error: eta,
    }
}

/// `V̇` by a central difference of V along the closed-loop vector field
/// (robot and reference moving), and by eq 41.
fn fd_and_analytic(
    cl: &ClosedLoop,
    p: &Pose,
    s: &SlipParams,
    r: &Reference,
    ob: &[Obstacle],
    f: &unified_control::lyapunov::Flow,
) -> (f64, f64) {
    let analytic = cl.vdot(p, r, ob).unwrap();
    let h = 1e-6 / (1.0 + f.pose_rate.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    let at = |sign: f64| {
        let q = Pose {
            x: p.x + sign * h * f.pose_rate[0],
            y: p.y + sign * h * f.pose_rate[1],
            theta: p.theta + sign * h * f.pose_rate[2],
        };
        let rr = Reference {
            x: r.x + sign * h * r.xdot,
            y: r.y + sign * h * r.ydot,
            ..*r
        };
        lyapunov(&q, s, &rr, ob, &cl.controller)
    };
    ((at(1.0) - at(-1.0)) / (2.0 * h), analytic)
}

fn limit() -> impl Strategy<Value = Option<f64>> {
    prop_oneof![Just(None), (0.5..5.0f64).prop_map(Some)]
}

/// An obstacle whose detection region is `dist` (in units of L) from the pose.
fn obstacle_at(p: &Pose, dist: f64, ang: f64, l: f64, big_l: f64) -> Obstacle {
    let d = dist * big_l;
    Obstacle::circle(p.x + d * ang.cos(), p.y + d * ang.sin(), l, big_l).unwrap()
}

fn scale(v: &[f64]) -> f64 {
    v.iter().fold(1.0f64, |m, x| m.max(x.abs()))
}

proptest! {
    #![proptest_config(config())]

    /// Outside the detection region (eq 44): V̇ ≤ −k₁‖e‖²(cos e₃ + δ̂ sin e₃)²
    /// − e₁ẋ_r − e₂ẏ_r − |e₃|(k₂|e₃| − ε), feed-forward terms included.
    #[test]
    fn outside_detection_vdot_obeys_eq44(
        p in pose(), rx in -10.0..10.0f64, ry in -10.0..10.0f64, vx in -3.0..3.0f64, vy in -3.0..3.0f64,
        g in gains(), s in slip(), conv in stable(), eps in 0.0..2.0f64, frac in -1.0..1.0f64,
        far in 1.1..5.0f64, ang in -3.1..3.1f64,
    ) {
        let ob = [obstacle_at(&p, far, ang, 1.0, 2.0)];
        prop_assume!(ob[0].region(p.x, p.y) == Region::Outside);
        let r = Reference { x: rx, y: ry, xdot: vx, ydot: vy, ..Reference::default() };
        prop_assume!((p.x - rx).hypot(p.y - ry) > 1e-3);
        let cl = closed_loop(g, s, conv, frac * eps);
        let vdot = cl.vdot(&p, &r, &ob).unwrap();
        let bound = cl.vdot_bound(&p, &r, &ob, eps).unwrap();
        prop_assert!(vdot <= bound + 1e-9 * scale(&[vdot, bound]), "V̇ {vdot} > bound {bound}");
    }

    /// Inside the detection region with a frozen reference (eq 46):
    /// V̇ ≤ −|e₃|(k₂|e₃| − ε).
    #[test]
    fn inside_detection_vdot_obeys_eq46(
        p in pose(), rx in -10.0..10.0f64, ry in -10.0..10.0f64,
        g in gains(), s in slip(), conv in stable(), eps in 0.0..2.0f64, frac in -1.0..1.0f64,
        dist in 0.55..0.95f64, ang in -3.1..3.1f64, l in 0.5..2.0f64,
    ) {
        let ob = [obstacle_at(&p, dist, ang, l, 2.0 * l)];
        prop_assume!(ob[0].region(p.x, p.y) == Region::Detection);
        let r = Reference { x: rx, y: ry, xdot: 0.0, ydot: 0.0, ..Reference::default() };
        let cl = closed_loop(g, s, conv, frac * eps);
        let f = cl.flow(&p, &r, &ob);
        prop_assume!(f.is_ok());
        let e3 = f.unwrap().e[2];
        let vdot = cl.vdot(&p, &r, &ob).unwrap();
        let bound = -e3.abs() * (g.k2 * e3.abs() - eps);
        prop_assert!(vdot <= bound + 1e-9 * scale(&[vdot, bound]), "V̇ {vdot} > {bound}");
    }

    /// V̇ a second way: a central difference of V along the closed-loop
    /// vector field (robot and moving reference) equals eq 41, for the
    /// printed law (either stable convention) and for R23 (`ff` = its
    /// feedback bound).
    #[test]
    fn vdot_matches_a_finite_difference_along_the_flow(
        p in pose(), rx in -10.0..10.0f64, ry in -10.0..10.0f64, vx in -3.0..3.0f64, vy in -3.0..3.0f64,
        g in gains(), s in slip(), conv in stable(), ff in proptest::option::of(limit()), eta in -1.0..1.0f64,
        dist in 0.6..3.0f64, ang in -3.1..3.1f64,
    ) {
        let ob = [obstacle_at(&p, dist, ang, 1.0, 2.0)];
        prop_assume!(ob[0].region(p.x, p.y) != Region::Avoidance);
        // Away from the detection boundary, where V_ob is only C¹.
        let d = ob[0].distance(p.x, p.y);
        prop_assume!((d - 2.0).abs() > 0.05);
        let r = Reference { x: rx, y: ry, xdot: vx, ydot: vy, ..Reference::default() };
        let cl = match ff {
            None => closed_loop(g, s, conv, eta),
            Some(lim) => feed_forward(g, s, lim, eta),
        };
        let f = cl.flow(&p, &r, &ob);
        prop_assume!(f.is_ok());
        let f = f.unwrap();
        // The vector θ_r is the direction of: E (printed) or w (R23).
        let dir = match ff {
            None => f.big_e,
            Some(lim) => unified_control::equations::r23_desired_velocity(&r, f.big_e, g.k1, lim),
        };
        // Away from the singularity and the ±π wrap.
        prop_assume!(dir[0].hypot(dir[1]) > 0.05 && f.e[2].abs() < 3.0);
        let (fd, analytic) = fd_and_analytic(&cl, &p, &s, &r, &ob, &f);
        prop_assert!((fd - analytic).abs() <= 1e-4 * scale(&[fd, analytic]), "finite difference {fd} vs eq 41 {analytic}");
    }
}

proptest! {
    #![proptest_config(config())]

    /// R23 outside the detection region: V̇ ≤ −σ(‖e‖)‖e‖ − |e₃|(k₂|e₃| − ε)
    /// with a moving reference: no `e·ż_r` term survives the feed-forward.
    #[test]
    fn feed_forward_outside_detection_vdot_is_negative_definite(
        p in pose(), rx in -10.0..10.0f64, ry in -10.0..10.0f64, vx in -3.0..3.0f64, vy in -3.0..3.0f64,
        ax in -1.0..1.0f64, ay in -1.0..1.0f64,
        g in gains(), s in slip(), lim in limit(), eps in 0.0..2.0f64, frac in -1.0..1.0f64,
        far in 1.1..5.0f64, ang in -3.1..3.1f64,
    ) {
        let ob = [obstacle_at(&p, far, ang, 1.0, 2.0)];
        prop_assume!(ob[0].region(p.x, p.y) == Region::Outside);
        let r = Reference { x: rx, y: ry, xdot: vx, ydot: vy, xddot: ax, yddot: ay };
        let cl = feed_forward(g, s, lim, frac * eps);
        let f = cl.flow(&p, &r, &ob);
        prop_assume!(f.is_ok());
        let vdot = cl.vdot(&p, &r, &ob).unwrap();
        let bound = cl.vdot_bound(&p, &r, &ob, eps).unwrap();
        prop_assert!(vdot <= bound + 1e-9 * scale(&[vdot, bound]), "V̇ {vdot} > bound {bound}");
        // The bound itself is ≤ 0 and is 0 only on the reference with e₃ = 0.
        let e = f.unwrap().e;
        prop_assert!(bound <= eps * e[2].abs() - g.k2 * e[2] * e[2] + 1e-12);
        prop_assert!(cl.vdot_bound(&p, &r, &ob, 0.0).unwrap() <= 1e-12);
    }

    /// R23 inside the detection region, with a frozen reference (eq 46's
    /// setting): V̇ ≤ −σ(‖E‖)‖E‖ − |e₃|(k₂|e₃| − ε); with a moving one,
    /// V̇ ≤ ∇V_ob·ż_r − σ‖E‖ − |e₃|(k₂|e₃| − ε).
    #[test]
    fn feed_forward_inside_detection_vdot_obeys_its_bound(
        p in pose(), rx in -10.0..10.0f64, ry in -10.0..10.0f64, vx in -3.0..3.0f64, vy in -3.0..3.0f64,
        moving in any::<bool>(), g in gains(), s in slip(), lim in limit(), eps in 0.0..2.0f64,
        frac in -1.0..1.0f64, dist in 0.55..0.95f64, ang in -3.1..3.1f64, l in 0.5..2.0f64,
    ) {
        let ob = [obstacle_at(&p, dist, ang, l, 2.0 * l)];
        prop_assume!(ob[0].region(p.x, p.y) == Region::Detection);
        let (vx, vy) = if moving { (vx, vy) } else { (0.0, 0.0) };
        let r = Reference { x: rx, y: ry, xdot: vx, ydot: vy, ..Reference::default() };
        let cl = feed_forward(g, s, lim, frac * eps);
        prop_assume!(cl.flow(&p, &r, &ob).is_ok());
        let vdot = cl.vdot(&p, &r, &ob).unwrap();
        let bound = cl.vdot_bound(&p, &r, &ob, eps).unwrap();
        prop_assert!(vdot <= bound + 1e-9 * scale(&[vdot, bound]), "V̇ {vdot} > bound {bound}");
    }
}

/// The feed-forward bound fails when the sign of the feed-forward is
/// flipped (the controller sees −ż_r): the property test above can fail.
#[test]
fn flipping_the_feed_forward_breaks_the_bound() {
    use proptest::test_runner::{Config, TestRunner};
    let mut runner = TestRunner::new(Config {
        cases: 256,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (
        pose(),
        -10.0..10.0f64,
        -10.0..10.0f64,
        -3.0..3.0f64,
        -3.0..3.0f64,
        gains(),
        slip(),
    );
    let result = runner.run(&strategy, |(p, rx, ry, vx, vy, g, s)| {
        let r = Reference {
            x: rx,
            y: ry,
            xdot: vx,
            ydot: vy,
            ..Reference::default()
        };
        let flipped = Reference {
            xdot: -vx,
            ydot: -vy,
            ..r
        };
        let cl = feed_forward(g, s, None, 0.0);
        let Ok(vdot) = cl.vdot_seen(&p, &r, &flipped, &[]) else {
            return Ok(());
        };
        let bound = cl.vdot_bound(&p, &r, &[], 0.0).unwrap();
        prop_assert!(vdot <= bound + 1e-9 * scale(&[vdot, bound]));
        Ok(())
    });
    assert!(
        result.is_err(),
        "a flipped feed-forward must violate V̇ ≤ −σ‖e‖ − k₂e₃²"
    );
    // And a concrete state, k₁ = 5: 20 cm behind a reference moving at 2 m/s along
    // x, each law's robot facing its own w (e₃ = 0). Right: V̇ = −k₁‖e‖²
    // = −0.2; flipped: w = (−1, 0), the robot backs away, V̇ = +0.6.
    let r = Reference {
        xdot: 2.0,
        ..Reference::default()
    };
    let cl = feed_forward(Gains { k1: 5.0, k2: 5.0 }, SlipParams::NONE, None, 0.0);
    let right = cl
        .vdot(
            &Pose {
                x: -0.2,
                y: 0.0,
                theta: 0.0,
            },
            &r,
            &[],
        )
        .unwrap();
    let p = Pose {
        x: -0.2,
        y: 0.0,
        theta: core::f64::consts::PI,
    };
    let wrong = cl
        .vdot_seen(&p, &r, &Reference { xdot: -2.0, ..r }, &[])
        .unwrap();
    assert!((right + 0.2).abs() < 1e-9, "{right}");
    assert!((wrong - 0.6).abs() < 1e-9, "flipped: V̇ = {wrong}");
}

#[test]
fn the_literal_paper_signs_make_vdot_positive() {
    // θ_r = atan2(−E_y, −E_x) with v = −k₁‖E‖(cos e₃ + δ̂ sin e₃), both as
    // printed: on a state with the robot 3 m behind a frozen reference and
    // already facing it, V̇ = +k₁‖E‖² − … > 0.
    let g = Gains::PAPER;
    let s = SlipParams {
        i_l: 0.15,
        i_r: -0.15,
        delta: 0.1,
    };
    let p = Pose {
        x: -3.0,
        y: 0.0,
        theta: 0.0,
    };
    let r = Reference {
        x: 0.0,
        y: 0.0,
        xdot: 0.0,
        ydot: 0.0,
        ..Reference::default()
    };
    let literal = closed_loop(g, s, SignConvention::PaperLiteral, 0.0);
    let vdot = literal.vdot(&p, &r, &[]).unwrap();
    assert!(vdot > 100.0, "{vdot}");
    assert!((vdot - 50.0 * 9.0).abs() < 1e-9, "V̇ = +k₁‖E‖² here: {vdot}");
    // The robot drives away: ẋ < 0 although the reference is ahead.
    assert!(literal.flow(&p, &r, &[]).unwrap().pose_rate[0] < 0.0);
    // The same state under the stable convention.
    let forward = closed_loop(g, s, SignConvention::Forward, 0.0);
    assert!((forward.vdot(&p, &r, &[]).unwrap() + 450.0).abs() < 1e-9);
    assert!(forward.flow(&p, &r, &[]).unwrap().pose_rate[0] > 0.0);
}
