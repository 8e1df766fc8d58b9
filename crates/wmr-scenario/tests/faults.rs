//! Sensor faults in the closed loop: a camera outage, a stuck encoder, and
//! outliers with and without innovation gating. Run with `--nocapture` to
//! see the numbers quoted in `docs/reliability.md`.

use wmr_scenario::{
    Estimator, Fault, LogRow, Problem, Region, Scenario, ScenarioError, Wheel, simulate,
};

/// The straight-line experiment with its camera at 50 Hz, seed 0, UKF.
fn base() -> Scenario {
    let mut sc = Scenario::builtin("exp-line").unwrap();
    sc.sensors.stream[0].rate = None;
    sc.duration = 20.0;
    sc
}

fn pose_error(r: &LogRow) -> f64 {
    (r.est_x - r.x).hypot(r.est_y - r.y)
}

fn rms(rows: &[LogRow]) -> f64 {
    (rows.iter().map(|r| pose_error(r).powi(2)).sum::<f64>() / rows.len() as f64).sqrt()
}

fn run(sc: &Scenario) -> Vec<LogRow> {
    sc.validate().unwrap();
    simulate(sc, Estimator::Ukf, 0).unwrap().rows
}

#[test]
fn the_filter_coasts_through_a_one_second_camera_outage() {
    let clean = run(&base());
    let mut sc = base();
    sc.faults.push(Fault::Outage {
        stream: 0,
        from: 5.0,
        to: 6.0,
    });
    let rows = run(&sc);
    let during: Vec<&LogRow> = rows.iter().filter(|r| (5.0..6.0).contains(&r.t)).collect();
    assert_eq!(during.len(), 50);
    assert!(during.iter().all(|r| r.fused == 0));
    // The variance grows while it coasts, and the estimate stays usable.
    assert!(during.last().unwrap().var_x > 2.0 * during[0].var_x);
    let worst = during.iter().map(|r| pose_error(r)).fold(0.0, f64::max);
    println!(
        "outage: worst pose error {worst:.4} m; clean run rms {:.4} m",
        rms(&clean)
    );
    assert!(worst < 0.2, "{worst}");
    // Back after the outage.
    let after: Vec<LogRow> = rows.iter().filter(|r| r.t >= 8.0).copied().collect();
    assert!(
        rms(&after) < 2.0 * rms(&clean),
        "{} vs {}",
        rms(&after),
        rms(&clean)
    );
    assert!(rows.iter().all(|r| r.region != Region::Avoidance));
}

#[test]
fn a_stuck_encoder_misleads_the_filter_input_and_the_camera_pulls_it_back() {
    let clean = run(&base());
    let mut sc = base();
    sc.faults.push(Fault::StuckEncoder {
        wheel: Wheel::Left,
        from: 5.0,
        to: 7.0,
    });
    let rows = run(&sc);
    // The filter's input is wrong (the wheel keeps turning), so the slip
    // estimate absorbs it while the camera keeps the pose.
    let during: Vec<LogRow> = rows
        .iter()
        .filter(|r| (5.0..7.0).contains(&r.t))
        .copied()
        .collect();
    let slip_clean: f64 = clean
        .iter()
        .filter(|r| (5.0..7.0).contains(&r.t))
        .map(|r| r.est_i_l.abs())
        .fold(0.0, f64::max);
    let slip_stuck = during.iter().map(|r| r.est_i_l.abs()).fold(0.0, f64::max);
    println!(
        "stuck encoder: pose rms {:.4} m (clean {:.4} m), max |i_L estimate| {slip_stuck:.3} (clean {slip_clean:.3})",
        rms(&during),
        rms(&clean)
    );
    assert!(slip_stuck > slip_clean);
    assert!(rms(&during) < 0.2);
    assert!(rows.iter().all(|r| r.region != Region::Avoidance));
}

#[test]
fn gating_rejects_outliers_and_keeps_the_pose_error_within_twice_the_clean_run() {
    let clean = run(&base());
    let outliers = |gate: Option<f64>| {
        let mut sc = base();
        sc.estimator.gate = gate;
        sc.faults.push(Fault::Outliers {
            stream: 0,
            fraction: 0.05,
            magnitude: 1.0,
        });
        run(&sc)
    };
    let gated = outliers(Some(0.999));
    let ungated = outliers(None);
    let rejected: usize = gated.iter().map(|r| r.gated).sum();
    let steps = gated.len();
    println!(
        "outliers (5 %, 1 m): pose rms clean {:.4} m, gated {:.4} m ({rejected} of {steps} readings rejected), ungated {:.4} m",
        rms(&clean),
        rms(&gated),
        rms(&ungated)
    );
    // About 5 % of the readings are outliers; the gate rejects them (and a
    // few clean readings beyond the 99.9 % quantile).
    assert!((40..=80).contains(&rejected), "{rejected}");
    assert!(
        rms(&gated) <= 2.0 * rms(&clean),
        "{} vs {}",
        rms(&gated),
        rms(&clean)
    );
    // Without the gate the outliers go through.
    assert!(ungated.iter().all(|r| r.gated == 0));
    assert!(rms(&ungated) > 2.0 * rms(&clean), "{}", rms(&ungated));
    // Reported at every step.
    assert!(gated.iter().all(|r| r.gated + r.fused == 1));
    // Without the streak cap the gate locks the filter out: once it has
    // drifted (the sand), it rejects every good reading from then on.
    let mut sc = base();
    sc.estimator.gate = Some(0.999);
    sc.estimator.gate_streak = usize::MAX;
    sc.faults.push(Fault::Outliers {
        stream: 0,
        fraction: 0.05,
        magnitude: 1.0,
    });
    let locked = run(&sc);
    let rejected: usize = locked.iter().map(|r| r.gated).sum();
    println!(
        "gate without a streak cap: pose rms {:.4} m, {rejected} of {steps} readings rejected",
        rms(&locked)
    );
    assert!(rejected > steps / 2 && rms(&locked) > 1.0);
}

#[test]
fn fault_sections_name_the_field() {
    let invalid = |f: &str, p| Err(ScenarioError::invalid(f, p));
    let mut sc = base();
    sc.faults.push(Fault::Outage {
        stream: 3,
        from: 1.0,
        to: 2.0,
    });
    let streams = sc.sensors.stream.len();
    assert_eq!(
        sc.validate(),
        invalid("faults[0].stream", Problem::NoSuchStream(streams))
    );
    let mut sc = base();
    sc.faults.push(Fault::StuckEncoder {
        wheel: Wheel::Right,
        from: 2.0,
        to: 1.0,
    });
    assert_eq!(sc.validate(), invalid("faults[0].to", Problem::EmptyWindow));
    let mut sc = base();
    sc.faults.push(Fault::Outliers {
        stream: 0,
        fraction: 1.5,
        magnitude: 1.0,
    });
    assert_eq!(
        sc.validate(),
        invalid("faults[0].fraction", Problem::NotInUnit(1.5))
    );
    let mut sc = base();
    for _ in 0..2 {
        sc.faults.push(Fault::Outliers {
            stream: 0,
            fraction: 0.1,
            magnitude: 1.0,
        });
    }
    assert_eq!(
        sc.validate(),
        invalid("faults[1].stream", Problem::TwoOutlierFaults)
    );
    let mut sc = base();
    sc.estimator.gate = Some(1.0);
    assert_eq!(
        sc.validate(),
        invalid("estimator.gate", Problem::NotInOpenUnit(1.0))
    );
}
