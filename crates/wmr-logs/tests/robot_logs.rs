//! Robot logs: the exported format, the log-driven filter against the
//! closed loop's, the smoother and the tuner on simulated logs.

use wmr_logs::estimate::{Online, TuneOptions, estimate, log_likelihood, tune};
use wmr_logs::robotlog::{Channel, RobotLog};
use wmr_logs::{LogError, Unfit, simulate_with_log};
use wmr_scenario::{Estimator, RunLog, Scenario};

fn pose_only() -> Scenario {
    let text = wmr_scenario::PAPER_LINE.replace("kind = \"pose_velocity\"", "kind = \"pose\"");
    Scenario::from_toml(&text).unwrap()
}

/// The slip RMSE (i_L, i_R, δ pooled) of estimates against the run's
/// nominal slip, from `from` on.
fn slip_rmse(run: &RunLog, est: impl Fn(usize) -> [f64; 3], from: usize) -> f64 {
    let mut s = 0.0;
    let mut n = 0;
    for (k, r) in run.rows.iter().enumerate().skip(from) {
        let e = est(k);
        for (a, b) in e
            .iter()
            .zip([r.nominal_i_l, r.nominal_i_r, r.nominal_delta])
        {
            s += (a - b).powi(2);
            n += 1;
        }
    }
    (s / n as f64).sqrt()
}

/// `exp-line` with a heading sensor at 50 Hz and velocities at 25 Hz
/// besides its 20 Hz camera: most rows have no camera reading.
fn three_streams() -> Scenario {
    let text = wmr_scenario::EXP_LINE.to_string()
        + "\n[[sensors.stream]]\nkind = \"camera_heading\"\nstd = [0.01]\n\n\
           [[sensors.stream]]\nkind = \"velocity\"\nstd = [0.05, 0.05, 0.02]\nrate = 25.0\n";
    Scenario::from_toml(&text).unwrap()
}

/// `paper-line` with the slip as a Gauss–Markov process in the distance
/// rolled: each prediction scales the slip block of `Q`.
fn travel_driven() -> Scenario {
    let mut sc = Scenario::builtin("paper-line").unwrap();
    sc.estimator.slip.dynamics = wmr_slip::SlipDynamics::GaussMarkov { length: 2.0 };
    sc
}

#[test]
fn scoring_a_row_leaves_the_filter_as_stepping_it_does() {
    // `Online::score` (the likelihood's pass) against `Online::step` (the
    // estimate's) on the same rows: the same scores bit for bit, and a
    // filter that scored every other row steps the rest to the same bits.
    // The paper's two sensors with the UKF and the AUKF (the adaptation
    // runs in both), three streams at their own rates, and the
    // travel-driven slip noise (the prediction's scaled `Q`).
    let cases = [
        (Scenario::builtin("paper-line").unwrap(), Estimator::Ukf),
        (Scenario::builtin("paper-line").unwrap(), Estimator::Aukf),
        (three_streams(), Estimator::Ukf),
        (travel_driven(), Estimator::Ukf),
    ];
    for (sc, kind) in cases {
        let (_, log) = simulate_with_log(&sc, kind, 4).unwrap();
        let mut stepped = Online::new(&sc, kind, &log.channels).unwrap();
        let mut scored = Online::new(&sc, kind, &log.channels).unwrap();
        let mut total = 0.0;
        for (j, s) in log.samples.iter().enumerate() {
            let a = stepped.step(s).unwrap();
            total += a.log_likelihood;
            let scores = (a.log_likelihood, a.nis, a.nis_dim, a.fused, a.gated);
            if j % 2 == 0 {
                let b = scored.score(s).unwrap();
                assert_eq!(
                    scores,
                    (b.log_likelihood, b.nis, b.nis_dim, b.fused, b.gated)
                );
            } else {
                assert_eq!(scored.step(s).unwrap(), a, "row {j}");
            }
        }
        let ll = log_likelihood(&sc, kind, &log).unwrap();
        assert_eq!(ll.to_bits(), total.to_bits());
        let e = estimate(&sc, kind, &log, &mut |_| {}).unwrap();
        assert_eq!(e.log_likelihood.to_bits(), ll.to_bits());
    }
}

#[test]
fn a_travel_driven_row_carries_the_scaled_q_it_predicted_with() {
    // The `Q` of each row's prediction is `S Q S` with `S = diag(1, 1, 1,
    // √f, √f, √f)` and `f` the dynamics' noise factor of the row's wheel
    // travel; the first row (no prediction) carries the filter's own `Q`.
    let sc = travel_driven();
    let (_, log) = simulate_with_log(&sc, Estimator::Ukf, 4).unwrap();
    let mut f = Online::new(&sc, Estimator::Ukf, &log.channels).unwrap();
    let q0 = f.step(&log.samples[0]).unwrap().rts.q;
    let mut scaled = 0;
    for s in &log.samples[1..] {
        let r = f.step(s).unwrap().rts;
        let travel = wmr_slip::wheel_travel(&sc.robot, [r.u[0], r.u[1]], r.dt);
        let g = sc.estimator.slip.dynamics.noise_factor(travel).sqrt();
        let scale = [1.0, 1.0, 1.0, g, g, g];
        let want = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|i, j| q0[(i, j)] * scale[i] * scale[j]);
        assert_eq!(r.q, want);
        scaled += usize::from(r.q != q0);
    }
    assert!(scaled > log.samples.len() / 2, "{scaled} rows scaled");
}

#[test]
fn the_log_pass_is_the_closed_loops_filter() {
    // The log's pass fuses the same readings with the same inputs, so its
    // filtered estimate is the one the controller used: a pose-only
    // scenario with the UKF and the AUKF, and three streams at their own
    // rates (rows without a camera reading) with the UKF.
    let cases = [
        (pose_only(), Estimator::Ukf),
        (pose_only(), Estimator::Aukf),
        (three_streams(), Estimator::Ukf),
    ];
    for (sc, kind) in cases {
        let (run, log) = simulate_with_log(&sc, kind, 3).unwrap();
        let e = estimate(&sc, kind, &log, &mut |_| {}).unwrap();
        let worst = run
            .rows
            .iter()
            .zip(&e.rows)
            .map(|(r, f)| {
                let a = [
                    r.est_x,
                    r.est_y,
                    r.est_theta,
                    r.est_i_r,
                    r.est_i_l,
                    r.est_delta,
                ];
                a.iter()
                    .zip(&f.filtered)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "{kind:?}: {worst}");
    }
}

#[test]
fn an_exported_log_reads_back_equal() {
    let sc = Scenario::builtin("paper-line").unwrap();
    let (_, log) = simulate_with_log(&sc, Estimator::Ukf, 1).unwrap();
    let mut bytes = Vec::new();
    log.write(&mut bytes).unwrap();
    let back = RobotLog::parse(bytes.as_slice(), "log.csv").unwrap();
    assert_eq!(back, log);
    assert_eq!(back.channels, vec![Channel::Pose, Channel::Velocity]);
}

/// Merge TOML table `b` into `a` (b's keys win).
fn merge(a: &mut toml::Table, b: toml::Table) {
    for (k, v) in b {
        match (a.get_mut(&k), v) {
            (Some(toml::Value::Table(x)), toml::Value::Table(y)) => merge(x, y),
            (_, v) => {
                a.insert(k, v);
            }
        }
    }
}

#[test]
fn the_toml_fragment_reproduces_the_fitted_likelihood_exactly() {
    let sc = Scenario::builtin("paper-line").unwrap();
    let (_, mut log) = simulate_with_log(&sc, Estimator::Ukf, 2).unwrap();
    log.samples.truncate(150);
    let opts = TuneOptions {
        max_iterations: 40,
        ..TuneOptions::default()
    };
    let t = tune(&sc, &log, opts, &mut |_| {}).unwrap();
    assert!(t.after > t.before, "{} -> {}", t.before, t.after);
    // "Before" is the scenario's own likelihood, bit for bit.
    assert_eq!(t.before, log_likelihood(&sc, Estimator::Ukf, &log).unwrap());
    let fragment = t.toml_fragment(&sc);
    let mut doc: toml::Table = toml::from_str(&toml::to_string(&sc).unwrap()).unwrap();
    merge(&mut doc, toml::from_str(&fragment).unwrap());
    let edited = Scenario::from_toml(&toml::to_string(&doc).unwrap()).unwrap();
    assert_eq!(edited, t.apply(&sc));
    let ll = log_likelihood(&edited, Estimator::Ukf, &log).unwrap();
    assert_eq!(ll, t.after, "{fragment}");
}

/// The checks on 10 exported paper-line logs.
#[test]
#[ignore = "statistical: 10 seeds of tune (about a minute in release); CI runs it optimised (--profile optimized)"]
fn round_trip_on_ten_paper_line_logs() {
    let sc = Scenario::builtin("paper-line").unwrap();
    let pose_var = sc.sensors.pose_std.map(|s| s * s);
    for seed in 0..10 {
        let (run, log) = simulate_with_log(&sc, Estimator::Ukf, seed).unwrap();
        let e = estimate(&sc, Estimator::Ukf, &log, &mut |_| {}).unwrap();
        let slip = |m: &[f64; 6]| [m[4], m[3], m[5]];
        let f = slip_rmse(&run, |k| slip(&e.rows[k].filtered), 0);
        let s = slip_rmse(&run, |k| slip(&e.rows[k].smoothed), 0);
        assert!(s < f, "seed {seed}: smoothed {s} vs filtered {f}");
        let t = tune(&sc, &log, TuneOptions::default(), &mut |_| {}).unwrap();
        assert!(t.after >= t.before, "seed {seed}");
        let r = t.variances();
        let (c, fitted) = &r[0];
        assert_eq!(*c, Channel::Pose);
        for (a, b) in fitted.iter().zip(pose_var) {
            assert!(
                (a / b - 1.0).abs() <= 0.25,
                "seed {seed}: pose variance {a} vs {b}"
            );
        }
    }
}

#[test]
fn what_a_log_cannot_be_estimated_with_is_named() {
    let sc = Scenario::builtin("paper-line").unwrap();
    let parse = |t: &str| RobotLog::parse(t.as_bytes(), "log.csv").unwrap();
    let err =
        |sc: &Scenario, kind, log: &RobotLog| estimate(sc, kind, log, &mut |_| {}).unwrap_err();
    // Odometry columns, but the scenario gives no noise for them.
    let odom = parse("t,omega_l,omega_r,odom_x,odom_y,odom_theta\n0,0,0,0,0,0\n");
    let e = err(&sc, Estimator::Ukf, &odom);
    assert_eq!(e, LogError::Unfit(Unfit::NoNoiseFor(Channel::Odometry)));
    let text = e.to_string();
    assert!(
        text.contains("odom_x, odom_y, odom_theta") && text.contains("kind \"odometry\""),
        "{text}"
    );
    // A heading alone: no three-quantity sensor for the filter.
    let heading = parse("t,omega_l,omega_r,heading\n0,0,0,0.1\n");
    let e = err(&sc, Estimator::Ukf, &heading);
    assert_eq!(e, LogError::Unfit(Unfit::NoThreeQuantityChannel));
    // The oracle and slip-blind are not estimators of a log.
    let pose = parse("t,omega_l,omega_r,x,y,theta\n0,0,0,0,0,0\n");
    for kind in [Estimator::Oracle, Estimator::SlipBlind] {
        let e = err(&sc, kind, &pose);
        assert_eq!(e, LogError::Unfit(Unfit::NotALogEstimator(kind)));
    }
    // A multi-rate scenario with two streams of one kind cannot be exported.
    let text = wmr_scenario::EXP_LINE.to_string()
        + "\n[[sensors.stream]]\nkind = \"camera_pose\"\nstd = [0.1, 0.1, 0.1]\n";
    let two = Scenario::from_toml(&text).unwrap();
    let e = simulate_with_log(&two, Estimator::Ukf, 0).unwrap_err();
    let p = wmr_scenario::Problem::TwoStreamsOfOneKind;
    let want = wmr_scenario::ScenarioError::invalid("sensors.stream", p);
    assert_eq!(e, LogError::Scenario(want));
}

#[test]
fn a_filter_that_fails_on_a_log_names_the_row() {
    // As the closed loop's failing-run test: R ~ 1e-300 breaks the next
    // Cholesky; the estimate names the log row and its time.
    let sc = Scenario::builtin("paper-line").unwrap();
    let (_, log) = simulate_with_log(&sc, Estimator::Ukf, 0).unwrap();
    let mut bad = sc.clone();
    bad.estimator.r_scale = 1e-150;
    match estimate(&bad, Estimator::Ukf, &log, &mut |_| {}) {
        Err(LogError::Estimation { row, time, cause }) => {
            assert!(row < log.samples.len());
            assert_eq!(time, log.samples[row].t);
            let text = cause.to_string();
            assert!(text.contains("not positive definite"), "{text}");
        }
        other => panic!("expected an estimation failure, got {other:?}"),
    }
}
