//! The slip models on synthetic logs whose answer is known: a standstill
//! (nothing may move), wheels that spin without moving the robot (the
//! bounds), and body-velocity input (the same estimate as wheel speeds).

use wmr_logs::estimate::{Online, estimate};
use wmr_logs::robotlog::{Channel, Input, RobotLog, Sample};
use wmr_scenario::{Estimator, Scenario};
use wmr_slip::SlipDynamics;

/// `paper-line` with a pose camera only and the given slip dynamics.
fn scenario(dynamics: SlipDynamics, standstill: f64) -> Scenario {
    let text = wmr_scenario::PAPER_LINE.replace("kind = \"pose_velocity\"", "kind = \"pose\"");
    let mut sc = Scenario::from_toml(&text).unwrap();
    sc.initial = wmr_slip::Pose::default();
    sc.estimator.slip.dynamics = dynamics;
    sc.estimator.slip.standstill = standstill;
    sc
}

/// Drive straight at `speed` rad/s for `drive` s (the slip makes the true
/// robot cover 0.9 of the wheels' arc), then stand with the wheels reading
/// `still` rad/s for `stand` s; a noiseless camera pose every row at 50 Hz.
fn log(speed: f64, drive: f64, still: f64, stand: f64) -> RobotLog {
    let (dt, r) = (0.02, 0.125);
    let n_drive = (drive / dt) as usize;
    let n = n_drive + (stand / dt) as usize;
    let mut x = 0.0;
    let mut samples = Vec::with_capacity(n);
    for k in 0..n {
        let w = if k < n_drive { speed } else { still };
        if k > 0 && k < n_drive {
            x += 0.9 * r * w * dt;
        }
        let mut s = Sample {
            t: k as f64 * dt,
            wheels: Some([w, w]),
            readings: [None; 4],
        };
        s.set_reading(Channel::Pose, [x, 0.0, 0.0]);
        samples.push(s);
    }
    RobotLog {
        input: Input::Wheels,
        channels: vec![Channel::Pose],
        samples,
    }
}

/// The largest change of any filtered slip estimate over the rows from
/// `from`.
fn moved(sc: &Scenario, log: &RobotLog, from: usize) -> f64 {
    let e = estimate(sc, Estimator::Ukf, log, &mut |_| {}).unwrap();
    let mut worst = 0.0_f64;
    for i in 3..6 {
        let v: Vec<f64> = e.rows[from..].iter().map(|r| r.filtered[i]).collect();
        let (lo, hi) = v
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        worst = worst.max(hi - lo);
    }
    worst
}

#[test]
fn standing_still_for_ten_seconds_moves_no_slip_estimate() {
    // The target: wheels at rest for 10 s, pose readings all along.
    let l = log(8.0, 5.0, 0.0, 10.0);
    let still_from = 250;
    for d in [
        SlipDynamics::default(),
        SlipDynamics::Travel,
        SlipDynamics::RandomWalk,
    ] {
        let m = moved(&scenario(d, 0.0), &l, still_from);
        assert!(m <= 0.01, "{d:?}: {m}");
    }
    // The slip it learned while driving (i = 0.1) is kept.
    let e = estimate(
        &scenario(SlipDynamics::default(), 0.0),
        Estimator::Ukf,
        &l,
        &mut |_| {},
    )
    .unwrap();
    let last = e.rows.last().unwrap().filtered;
    assert!(
        (last[3] - 0.1).abs() < 0.03 && (last[4] - 0.1).abs() < 0.03,
        "{last:?}"
    );
}

#[test]
fn an_odometry_bias_at_rest_is_slip_unless_the_deadband_removes_it() {
    // The wheels read 0.16 rad/s (2 cm/s) while the robot stands: without
    // the deadband only a slip ratio near 1 explains it, and the estimate
    // runs off; with it nothing moves.
    let l = log(8.0, 5.0, 0.16, 10.0);
    let biased = moved(&scenario(SlipDynamics::RandomWalk, 0.0), &l, 250);
    assert!(biased > 0.3, "{biased}");
    let deadband = moved(&scenario(SlipDynamics::default(), 0.03), &l, 250);
    assert!(deadband <= 0.01, "{deadband}");
}

#[test]
fn the_bounds_keep_the_slip_physical() {
    // The wheels turn and the robot never moves: the data say i = 1, which
    // eq 8 cannot invert. The estimate stays on the bound.
    let mut l = log(8.0, 0.0, 8.0, 10.0);
    for s in &mut l.samples {
        s.set_reading(Channel::Pose, [0.0, 0.0, 0.0]);
    }
    let mut sc = scenario(SlipDynamics::RandomWalk, 0.0);
    let largest_ratio = |sc: &Scenario| {
        let e = estimate(sc, Estimator::Ukf, &l, &mut |_| {}).unwrap();
        e.rows
            .iter()
            .map(|r| r.filtered[3].max(r.filtered[4]))
            .fold(0.0, f64::max)
    };
    let max = largest_ratio(&sc);
    assert!(max <= sc.estimator.slip.bounds.ratio_max, "{max}");
    assert!(max > 0.85, "{max}");
    // With the bounds out of the way the ratio passes them.
    sc.estimator.slip.bounds.ratio_max = 0.999_999;
    let max = largest_ratio(&sc);
    assert!(max > 0.9, "{max}");
}

#[test]
fn body_velocity_input_gives_the_wheel_speed_estimate() {
    let l = log(8.0, 4.0, 0.0, 1.0);
    let (r, b) = (0.125, 0.5);
    let mut body = l.clone();
    body.input = Input::Body;
    for s in &mut body.samples {
        let [wl, wr] = s.wheels.unwrap();
        s.wheels = Some([0.5 * r * (wl + wr), r * (wr - wl) / b]);
    }
    let sc = scenario(SlipDynamics::default(), 0.0);
    let a = estimate(&sc, Estimator::Aukf, &l, &mut |_| {}).unwrap();
    let c = estimate(&sc, Estimator::Aukf, &body, &mut |_| {}).unwrap();
    for (x, y) in a.rows.iter().zip(&c.rows) {
        for i in 0..6 {
            assert!((x.smoothed[i] - y.smoothed[i]).abs() < 1e-9);
        }
    }
    // A written body-velocity log reads back with its input.
    let mut text = Vec::new();
    body.write(&mut text).unwrap();
    let back = RobotLog::parse(&text[..], "body.csv").unwrap();
    assert_eq!(back, body);
    assert!(
        String::from_utf8(text)
            .unwrap()
            .starts_with("t,v,omega,x,y,theta")
    );
}

#[test]
fn the_online_filter_applies_the_deadband_too() {
    let sc = scenario(SlipDynamics::default(), 0.5);
    let mut f = Online::new(&sc, Estimator::Ukf, &[Channel::Pose]).unwrap();
    let mut s = Sample {
        t: 0.0,
        wheels: Some([1.0, 1.0]),
        readings: [None; 4],
    };
    f.step(&s).unwrap();
    s.t = 0.02;
    // 0.125 m/s is below 0.5 m/s: the prediction's input is zero.
    assert_eq!(f.step(&s).unwrap().rts.u.as_slice(), &[0.0, 0.0]);
}
