//! The safety issue in closed loop (R29): a reference no wheel can follow
//! is refused, a standing or stopping reference parks the robot quietly,
//! the clock slows to a weak drive, and the safety filter keeps a law that
//! collides without it clear of every obstacle.

use unified_control::{Law, Stop};
use wmr_scenario::{
    Estimator, Metrics, PAPER_LINE, Problem, RateSpec, RunLog, Scenario, ScenarioError,
    monte_carlo, simulate,
};
use wmr_slip::Actuator;

fn line() -> Scenario {
    Scenario::builtin("paper-line").unwrap()
}

#[test]
fn a_reference_beyond_the_wheels_is_refused_naming_the_field() {
    for (text, field) in [
        (PAPER_LINE.replace("v = 2.0", "v = 1e9"), "reference.v"),
        (
            PAPER_LINE.replace("omega = 0.0", "omega = 1e6"),
            "reference.omega",
        ),
        // 5.2 m/s is 41.6 rad/s of a 0.125 m wheel: just beyond 40.
        (PAPER_LINE.replace("v = 2.0", "v = 5.2"), "reference.v"),
    ] {
        match Scenario::from_toml(&text) {
            Err(ScenarioError::Invalid {
                field: f,
                problem: p @ Problem::BeyondWheels { .. },
            }) => {
                assert_eq!(f, field);
                assert!(p.to_string().contains("omega_max = 40"), "{p}");
            }
            other => panic!("{other:?}"),
        }
    }
    // 4.9 m/s (39.2 rad/s) is accepted with a warning; the paper's 2 m/s
    // without.
    let near = Scenario::from_toml(&PAPER_LINE.replace("v = 2.0", "v = 4.9")).unwrap();
    let w = near.warnings();
    assert_eq!((w.len(), w[0].field), (1, "reference.v"));
    assert!((w[0].needed - 39.2).abs() < 1e-12);
    assert!(w[0].to_string().contains("98 %"), "{}", w[0]);
    for (name, _) in wmr_scenario::BUILTINS {
        assert!(
            Scenario::builtin(name).unwrap().warnings().is_empty(),
            "{name}"
        );
    }
}

/// The larger wheel's mean |Δω| of the commands over the steps where the
/// true position is within `radius` of the reference, and how many there
/// are.
fn quiet_within(log: &RunLog, radius: f64) -> (f64, usize) {
    let steps: Vec<f64> = log
        .rows
        .windows(2)
        .filter(|w| w[1].e1.hypot(w[1].e2) < radius)
        .map(|w| {
            let l = (w[1].cmd_omega_l - w[0].cmd_omega_l).abs();
            l.max((w[1].cmd_omega_r - w[0].cmd_omega_r).abs())
        })
        .collect();
    (
        steps.iter().sum::<f64>() / steps.len().max(1) as f64,
        steps.len(),
    )
}

#[test]
fn a_standing_reference_parks_the_robot_at_rest() {
    let mut sc = line();
    sc.reference.v = 0.0;
    for seed in 0..3 {
        let log = simulate(&sc, Estimator::Aukf, seed).unwrap();
        let (mean, n) = quiet_within(&log, 0.01);
        assert!(n > 200, "seed {seed}: only {n} steps within 1 cm");
        assert!(
            mean <= 0.1,
            "seed {seed}: {mean} rad/s per step within 1 cm"
        );
        let last = log.rows.last().unwrap();
        assert_eq!((last.cmd_omega_l.abs(), last.cmd_omega_r.abs()), (0.0, 0.0));
        assert!(last.e1.hypot(last.e2) < 0.01, "seed {seed}");
    }
    // Without the goal tolerance the wheels chatter (the 7.8 rad/s
    // per step): the test would see it.
    sc.controller.parking.enabled = false;
    let (mean, _) = quiet_within(&simulate(&sc, Estimator::Aukf, 0).unwrap(), 0.01);
    assert!(mean > 1.0, "{mean}");
}

#[test]
fn a_stopping_reference_parks_the_robot_where_it_stops() {
    let mut sc = line();
    sc.reference_timing.stop = Some(Stop {
        at: 12.0,
        over: 3.0,
    });
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    let last = log.rows.last().unwrap();
    // The reference stands after 15 s, 27 m along the line (12 · 2 + 3).
    let along = last.ref_x.hypot(last.ref_y);
    assert!((along - 27.0).abs() < 1e-9, "{along}");
    assert!(last.e1.hypot(last.e2) < 0.02);
    assert_eq!((last.cmd_omega_l.abs(), last.cmd_omega_r.abs()), (0.0, 0.0));
    // Quiet once stopped: the larger wheel's mean |Δω| after 17 s.
    let after: Vec<_> = log.rows.iter().filter(|r| r.t > 17.0).collect();
    let steps = after.windows(2).map(|w| {
        let l = (w[1].cmd_omega_l - w[0].cmd_omega_l).abs();
        l.max((w[1].cmd_omega_r - w[0].cmd_omega_r).abs())
    });
    let mean = steps.sum::<f64>() / (after.len() - 1) as f64;
    assert!(mean <= 0.1, "{mean}");
}

#[test]
fn the_clock_slows_to_a_weak_drive_and_rejects_a_bad_rate() {
    let mut sc = line();
    assert_eq!(sc.timed_reference().rate, 1.0);
    sc.actuator = Actuator {
        time_constant: 0.1,
        accel_limit: Some(20.0),
    };
    // min(0.125 · 20 · 0.4, 0.1 / 0.1) = 1 m/s of the reference's 2.
    assert!((sc.timed_reference().rate - 0.5).abs() < 1e-12);
    sc.reference_timing.rate = RateSpec::Fixed(1.5);
    assert!(matches!(
        sc.validate(),
        Err(ScenarioError::Invalid { field, .. }) if field == "reference_timing.rate"
    ));
}

#[test]
fn the_filter_keeps_a_colliding_law_clear() {
    // Kanayama on the sluggish drive collides in some runs without the
    // filter (docs/results/safety); with it, none does, and the true
    // clearance stays ≥ 0 in every step.
    let mut sc = line();
    sc.controller.law = Law::Kanayama;
    sc.actuator = Actuator {
        time_constant: 0.05,
        accel_limit: Some(40.0),
    };
    let l = sc.obstacles[0].l;
    let run = |on: bool| {
        let mut s = sc.clone();
        s.controller.safety.enabled = on;
        monte_carlo(&s, Estimator::Aukf, 0, 10, 1, &|| {})
            .unwrap()
            .runs
    };
    let with: Vec<Metrics> = run(true);
    assert!(with.iter().all(|m| !m.collided && m.min_distance >= l));
    assert!(run(false).iter().any(|m| m.collided));
}
