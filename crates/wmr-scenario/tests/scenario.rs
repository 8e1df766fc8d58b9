//! Scenario files, determinism, metrics and output.

use approx::assert_relative_eq;
use wmr_scenario::output::{Overwrite, build_dir_atomically, log_csv};
use wmr_scenario::{
    Estimator, Metrics, PAPER_LINE, Problem, Scenario, ScenarioError, Summary, monte_carlo,
    simulate,
};

fn field_error(text: &str) -> (String, Problem) {
    match Scenario::from_toml(text) {
        Err(ScenarioError::Invalid { field, problem }) => (field, problem),
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

#[test]
fn bad_files_name_the_field_and_the_problem() {
    // Unknown key: the TOML parser's error, which names the key.
    let e =
        Scenario::from_toml(&PAPER_LINE.replace("[robot]\n", "[robot]\nwheels = 4\n")).unwrap_err();
    assert!(matches!(e, ScenarioError::Parse(_)), "{e:?}");
    let e = e.to_string();
    assert!(e.contains("unknown field `wheels`"), "{e}");
    // Wrong type.
    let e = Scenario::from_toml(&PAPER_LINE.replace("omega_max = 40.0", "omega_max = \"fast\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("omega_max") || e.contains("invalid type"), "{e}");
    // Missing obstacle radius.
    let e = Scenario::from_toml(&PAPER_LINE.replace("l = 2.0\nbig_l = 4.0", "big_l = 4.0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing field `l`"), "{e}");
    // l ≥ L.
    let (f, p) = field_error(&PAPER_LINE.replace("l = 2.0\nbig_l = 4.0", "l = 4.0\nbig_l = 4.0"));
    assert_eq!(f, "obstacles[0]");
    assert!(matches!(p, Problem::Potential(_)), "{p:?}");
    assert!(p.to_string().contains("L > l"), "{p}");
    // A slip of 1.
    let (f, p) = field_error(&PAPER_LINE.replace(
        "after = { kind = \"constant\", value = 0.15 }",
        "after = { kind = \"constant\", value = 1.0 }",
    ));
    assert_eq!(f, "slip");
    match p {
        Problem::SlipAt(t, _) => approx::assert_abs_diff_eq!(t, 8.0, epsilon = 1e-9),
        other => panic!("{other:?}"),
    }
    assert!(p.to_string().contains("i_l"), "{p}");
    // Ts ≤ 0.
    let (f, _) = field_error(&PAPER_LINE.replace("ts = 0.02", "ts = 0.0"));
    assert_eq!(f, "ts");
    // Gains, limits, windows.
    assert_eq!(
        field_error(&PAPER_LINE.replace("[controller]\n", "[controller]\nk2 = -1.0\n")).0,
        "controller"
    );
    assert_eq!(
        field_error(&PAPER_LINE.replace("omega_max = 40.0", "omega_max = 0.0")).0,
        "controller"
    );
    // feedback_limit: +inf is "no bound"; −inf and 0 are errors.
    for bad in ["-inf", "0.0"] {
        assert_eq!(
            field_error(&PAPER_LINE.replace(
                "[controller]\n",
                &format!("[controller]\nfeedback_limit = {bad}\n")
            ))
            .0,
            "controller",
            "{bad}"
        );
    }
    let unbounded = Scenario::from_toml(
        &PAPER_LINE.replace("[controller]\n", "[controller]\nfeedback_limit = inf\n"),
    )
    .unwrap();
    assert_eq!(unbounded.controller_config().feedback_limit, None);
    assert_eq!(
        field_error(
            &PAPER_LINE.replace("[robot]\n", "[actuator]\ntime_constant = -0.1\n\n[robot]\n")
        )
        .0,
        "actuator"
    );
    assert_eq!(
        field_error(&PAPER_LINE.replace("window = 100", "window = 0")).0,
        "estimator.adaptive.window"
    );
    assert!(matches!(
        Scenario::load("no-such-scenario"),
        Err(ScenarioError::Io { .. })
    ));
    assert!(matches!(
        Estimator::parse("kalman"),
        Err(ScenarioError::Invalid {
            problem: Problem::UnknownName(Estimator::NAMES),
            ..
        })
    ));
}

#[test]
fn builtins_round_trip_through_toml() {
    for (name, _) in wmr_scenario::BUILTINS {
        let sc = Scenario::builtin(name).unwrap();
        let text = toml::to_string(&sc).unwrap();
        assert_eq!(Scenario::from_toml(&text).unwrap(), sc, "{name}");
    }
}

#[test]
fn same_seed_same_config_gives_bit_identical_logs() {
    let sc = Scenario::builtin("paper-line").unwrap();
    for kind in [Estimator::Ukf, Estimator::Aukf, Estimator::SageHusa] {
        let a = simulate(&sc, kind, 7).unwrap();
        let b = simulate(&sc, kind, 7).unwrap();
        assert_eq!(log_csv(&a.rows).unwrap(), log_csv(&b.rows).unwrap());
        let c = simulate(&sc, kind, 8).unwrap();
        assert_ne!(a.rows, c.rows, "different seeds must differ");
    }
    // Parallel Monte Carlo equals the sequential one.
    let par = monte_carlo(&sc, Estimator::Aukf, 3, 4, 2, &|| {}).unwrap();
    let seq: Vec<Metrics> = (3..7)
        .map(|s| Metrics::of(&sc, &simulate(&sc, Estimator::Aukf, s).unwrap()))
        .collect();
    assert_eq!(par.runs, seq);
}

/// Value stability (rand's `value_stability.rs` pattern): a few logged
/// numbers of the fixed-seed paper run, to 1e-12. A change here means the
/// numerics changed; update only on purpose and regenerate docs/results.
#[test]
fn value_stability_of_the_paper_line_run() {
    let sc = Scenario::builtin("paper-line").unwrap();
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    let r = &log.rows[500]; // t = 10 s
    let got = [r.x, r.y, r.est_i_l, r.est_i_r, r.est_delta, r.omega_l];
    let golden = golden();
    for (g, w) in got.iter().zip(golden.iter()) {
        assert_relative_eq!(g, w, epsilon = 1e-12, max_relative = 1e-12);
    }
}

fn golden() -> [f64; 6] {
    include!("golden_paper_line_t10.txt")
}

#[test]
fn metrics_match_hand_computed_values() {
    let s = Summary::of(&[1.0, 2.0, 3.0, 4.0]);
    assert_relative_eq!(s.mean, 2.5);
    assert_relative_eq!(s.std, (5.0f64 / 3.0).sqrt(), epsilon = 1e-15);
    assert_relative_eq!(s.ci95, 3.182 * s.std / 2.0, epsilon = 1e-12);
    // The oracle's slip error is exactly the noise it does not see: zero
    // against the noisy truth.
    let sc = Scenario::builtin("paper-line").unwrap();
    let m = Metrics::of(&sc, &simulate(&sc, Estimator::Oracle, 0).unwrap());
    assert_eq!(m.i_l.vs_truth.max_abs, 0.0);
    assert!(
        m.i_l.vs_nominal.max_abs <= 0.1 + 1e-12,
        "the noise is clipped at 0.1"
    );
    // The slip-blind controller "estimates" zero: its error against the
    // nominal is the nominal itself, max 0.15 after t = 8 s.
    let b = Metrics::of(&sc, &simulate(&sc, Estimator::SlipBlind, 0).unwrap());
    assert_relative_eq!(b.i_l.vs_nominal.max_abs, 0.15, epsilon = 1e-12);
    assert!(!m.collided && !b.collided);
}

#[test]
fn failed_output_leaves_nothing_behind() {
    let dir = std::env::temp_dir().join(format!("wmr-atomic-{}", std::process::id()));
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("metrics.json"), "old").unwrap();
    // Not written by wmr (no manifest): replaced only with Force.
    assert!(matches!(
        build_dir_atomically(&out, Overwrite::OwnOnly, |_| Ok(())),
        Err(ScenarioError::WouldOverwrite { .. })
    ));
    let r = build_dir_atomically(&out, Overwrite::Force, |d| {
        std::fs::write(d.join("log.csv"), "half").unwrap();
        Err(ScenarioError::Simulation {
            step: 3,
            time: 0.06,
            cause: wmr_scenario::StepFailure::Plant(wmr_slip::SlipError::NonFinite("pose")),
        })
    });
    assert!(r.is_err());
    // The old result is intact, and no partial directory remains.
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.json")).unwrap(),
        "old"
    );
    assert!(!out.join("log.csv").exists());
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name() != "run")
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    build_dir_atomically(&out, Overwrite::Force, |d| {
        std::fs::write(d.join("metrics.json"), "new").map_err(|e| ScenarioError::io(d, e))
    })
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.json")).unwrap(),
        "new"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_run_reports_step_and_time() {
    // A filter that believes its sensors are perfect (R ~ 1e-300): the
    // posterior covariance loses definiteness to rounding and the next
    // Cholesky fails (the default policy is to fail, not to repair).
    let mut sc = Scenario::builtin("paper-line").unwrap();
    sc.estimator.r_scale = 1e-150;
    match simulate(&sc, Estimator::Ukf, 0) {
        Err(ScenarioError::Simulation { step, time, cause }) => {
            assert!(step < sc.steps());
            assert_relative_eq!(time, step as f64 * sc.ts);
            assert!(
                matches!(
                    cause,
                    wmr_scenario::StepFailure::Predict(ukf_core::UkfError::NotPositiveDefinite(_))
                        | wmr_scenario::StepFailure::Update(
                            ukf_core::UkfError::NotPositiveDefinite(_)
                        )
                ),
                "{cause}"
            );
        }
        other => panic!(
            "expected a simulation error, got {:?}",
            other.map(|l| l.rows.len())
        ),
    }
}

/// The default controller's wheel commands on the paper's straight line
/// (seed 0, AUKF) move by at most 1 rad/s per 20 ms step on average; the
/// printed law at the paper's gains moves by more than 10 (R23).
#[test]
fn the_default_law_does_not_chatter_on_paper_line() {
    let sc = Scenario::builtin("paper-line").unwrap();
    assert_eq!(sc.controller.law, unified_control::Law::FeedForward);
    let m = Metrics::of(&sc, &simulate(&sc, Estimator::Aukf, 0).unwrap());
    assert!(
        m.control.mean_abs_step <= 1.0,
        "mean |Δω| = {} rad/s per step",
        m.control.mean_abs_step
    );
    assert!(m.saturation_fraction <= 0.02 && !m.collided);
    assert!(
        m.tracking_error_last_2s < 0.01,
        "{}",
        m.tracking_error_last_2s
    );
    let mut printed = sc.clone();
    printed.controller.law = unified_control::Law::Printed;
    (printed.controller.k1, printed.controller.k2) = (50.0, 20.0);
    printed.controller.theta_rate = unified_control::ThetaRate::BackwardDifference;
    let p = Metrics::of(&printed, &simulate(&printed, Estimator::Aukf, 0).unwrap());
    assert!(
        p.control.mean_abs_step > 10.0,
        "{}",
        p.control.mean_abs_step
    );
    assert!(p.tracking_error_last_2s > 0.03, "the 4 cm lag of R16");
}

/// The columns users read stay in `log.csv`.
#[test]
fn log_keeps_its_columns() {
    let sc = Scenario::builtin("paper-line").unwrap();
    let csv = log_csv(&simulate(&sc, Estimator::Ukf, 0).unwrap().rows).unwrap();
    let header = String::from_utf8(csv).unwrap();
    let header: Vec<&str> = header.lines().next().unwrap().split(',').collect();
    for col in [
        "omega_l",
        "omega_r",
        "saturated",
        "e1",
        "e2",
        "d_ro",
        "cmd_omega_l",
        "cmd_omega_r",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
}

/// A controller section that names nothing gets the library's defaults.
#[test]
fn omitted_controller_fields_get_the_library_defaults() {
    let start = PAPER_LINE.find("[controller]").unwrap();
    let end = PAPER_LINE.find("[estimator]").unwrap();
    let minimal = format!(
        "{}[controller]\n\n{}",
        &PAPER_LINE[..start],
        &PAPER_LINE[end..]
    );
    let sc = Scenario::from_toml(&minimal).unwrap();
    let got = sc.controller_config();
    let want = unified_control::ControllerConfig::default();
    assert_eq!(
        (
            got.law,
            got.gains,
            got.feedback_limit,
            got.kanayama,
            got.limits,
            got.theta_rate
        ),
        (
            want.law,
            want.gains,
            want.feedback_limit,
            want.kanayama,
            want.limits,
            want.theta_rate
        )
    );
    assert_eq!(sc.actuator, wmr_slip::Actuator::IDEAL);
}

/// With an actuator, each logged wheel speed is the previous one moved
/// towards the logged command exactly as `Actuator::step` says, and the
/// controller keeps its commands within the acceleration limit.
#[test]
fn the_plant_follows_the_command_through_the_actuator() {
    let mut sc = Scenario::builtin("paper-line").unwrap();
    sc.actuator = wmr_slip::Actuator {
        time_constant: 0.05,
        accel_limit: Some(100.0),
    };
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    let mut prev = wmr_slip::WheelSpeeds::default();
    let mut prev_cmd: Option<(f64, f64)> = None;
    for r in &log.rows {
        let cmd = wmr_slip::WheelSpeeds {
            left: r.cmd_omega_l,
            right: r.cmd_omega_r,
        };
        let want = sc.actuator.step(&prev, &cmd, sc.ts).unwrap();
        assert_eq!(
            (r.omega_l, r.omega_r),
            (want.left, want.right),
            "t = {}",
            r.t
        );
        if let Some((l, rr)) = prev_cmd {
            assert!((r.cmd_omega_l - l).abs() <= 100.0 * sc.ts + 1e-9);
            assert!((r.cmd_omega_r - rr).abs() <= 100.0 * sc.ts + 1e-9);
        }
        prev = want;
        prev_cmd = Some((r.cmd_omega_l, r.cmd_omega_r));
    }
    // The lag is visible: the wheel lags its first command.
    assert!(log.rows[0].omega_l.abs() < log.rows[0].cmd_omega_l.abs());
}

/// Every default lives in the libraries: a scenario file that leaves out
/// every defaulted field parses to the built-in scenario that spells them
/// out, and the pieces agree with the libraries' own defaults.
#[test]
fn a_minimal_scenario_file_parses_to_the_builtin() {
    let minimal = Scenario::from_toml(include_str!("minimal-paper-line.toml")).unwrap();
    assert_eq!(minimal, Scenario::builtin("paper-line").unwrap());
    // The defaults come from the libraries, not from copies.
    let c = unified_control::ControllerConfig::default();
    let d = wmr_scenario::ControllerSpec::default();
    assert_eq!(d.barrier_gamma, wmr_scenario::BarrierSpec::Gamma(0.5));
    assert_eq!(
        (d.k1, d.k2, d.omega_max, d.law),
        (c.gains.k1, c.gains.k2, c.limits.left, c.law)
    );
    let o = ukf_adaptive::AdaptOptions::default();
    let a = wmr_scenario::AdaptiveSpec::default();
    assert_eq!(a.target, ukf_adaptive::AdaptTarget::R);
    assert_eq!(
        (a.target, a.r_ceiling, a.q_ceiling),
        (o.target, o.r_bounds.ceiling, o.q_bounds.ceiling)
    );
    let e = wmr_scenario::EstimatorSpec::default();
    assert_eq!(e.filter_options(), ukf_core::FilterOptions::default());
    assert_eq!(e.filter, wmr_scenario::FilterForm::Additive);
    // An explicit "none" turns the barrier off.
    let off = wmr_scenario::PAPER_LINE.replace("barrier_gamma = 0.5", "barrier_gamma = \"none\"");
    let s = Scenario::from_toml(&off).unwrap();
    assert_eq!(s.controller_config().barrier, None);
}

/// Every filter form runs the paper's line from a scenario file, and on
/// this well-conditioned problem they agree with the additive UKF.
#[test]
fn every_filter_form_runs_from_the_scenario_file() {
    let base = Metrics::of(
        &Scenario::builtin("paper-line").unwrap(),
        &simulate(
            &Scenario::builtin("paper-line").unwrap(),
            Estimator::Aukf,
            3,
        )
        .unwrap(),
    );
    for form in ["square_root", "augmented", "dynamic"] {
        let text = wmr_scenario::PAPER_LINE.replace(
            "[estimator]",
            &format!("[estimator]\nfilter = \"{form}\"\nsigma = {{ merwe_scaled = {{ alpha = 1.0, beta = 2.0, kappa = 0.0 }} }}\ncholesky = \"fail\""),
        );
        let sc = Scenario::from_toml(&text).unwrap();
        assert_eq!(sc.estimator.filter.name(), form);
        let m = Metrics::of(&sc, &simulate(&sc, Estimator::Aukf, 3).unwrap());
        assert!(!m.collided, "{form}");
        let (a, b) = (m.tracking_rmse_outside, base.tracking_rmse_outside);
        assert!(
            (a - b).abs() < 0.05 * b,
            "{form}: tracking RMSE {a} vs additive {b}"
        );
        let (a, b) = (m.i_l.vs_nominal.rmse, base.i_l.vs_nominal.rmse);
        assert!(
            (a - b).abs() < 0.1 * b,
            "{form}: i_L RMSE {a} vs additive {b}"
        );
    }
    // A bad sigma family names the field.
    let bad = wmr_scenario::PAPER_LINE.replace(
        "[estimator]",
        "[estimator]\nsigma = { merwe_scaled = { alpha = -1.0, beta = 2.0, kappa = 0.0 } }",
    );
    match Scenario::from_toml(&bad) {
        Err(ScenarioError::Invalid {
            field,
            problem: Problem::Ukf(_),
        }) => assert_eq!(field, "estimator.sigma"),
        other => panic!("{other:?}"),
    }
}

/// `estimator.factor` reaches the filter: `pipelined` (the default) gives
/// the default run's log bit for bit, `sequential` the same run in other
/// last bits (the filter factors in another order) that agree to far below
/// the run's own errors; an unknown order is refused.
#[test]
fn the_factor_order_of_the_scenario_file_reaches_the_filter() {
    let with = |order: &str| {
        let text = PAPER_LINE.replace("[estimator]", &format!("[estimator]\nfactor = \"{order}\""));
        let sc = Scenario::from_toml(&text).unwrap();
        (
            sc.estimator.factor,
            simulate(&sc, Estimator::Aukf, 3).unwrap(),
        )
    };
    let base = simulate(
        &Scenario::builtin("paper-line").unwrap(),
        Estimator::Aukf,
        3,
    )
    .unwrap();
    let (pip_order, pip) = with("pipelined");
    assert_eq!(pip_order, ukf_core::FactorOrder::Pipelined);
    assert_eq!(log_csv(&pip.rows).unwrap(), log_csv(&base.rows).unwrap());
    let (seq_order, seq) = with("sequential");
    assert_eq!(seq_order, ukf_core::FactorOrder::Sequential);
    assert_ne!(
        seq.rows, base.rows,
        "the sequential order must change last bits"
    );
    let (a, b) = (seq.rows.last().unwrap(), base.rows.last().unwrap());
    for (x, y) in [
        (a.est_x, b.est_x),
        (a.est_y, b.est_y),
        (a.est_i_l, b.est_i_l),
    ] {
        assert!((x - y).abs() < 1e-6, "sequential {x} against pipelined {y}");
    }
    let bad = PAPER_LINE.replace("[estimator]", "[estimator]\nfactor = \"fast\"");
    let e = Scenario::from_toml(&bad).unwrap_err().to_string();
    assert!(e.contains("factor") && e.contains("pipelined"), "{e}");
}

#[test]
fn obstacles_that_enclose_the_start_are_rejected_and_a_gap_is_not() {
    // Six avoidance discs (l = 2 m) on a ring of radius 3 m round the
    // robot's start overlap their neighbours (3 m apart): no way out.
    let ring = |skip: Option<usize>| -> String {
        // The reference starts with the robot, at the ring's centre.
        let mut text = PAPER_LINE
            .replace(
                "[[obstacles]]\nx = 8.0\ny = 10.0\nl = 2.0\nbig_l = 4.0\n",
                "",
            )
            .replace("x0 = 0.0\ny0 = 0.0", "x0 = -2.0\ny0 = -2.0");
        assert!(text.contains("x0 = -2.0"));
        for k in 0..6 {
            if Some(k) == skip {
                continue;
            }
            let a = k as f64 * std::f64::consts::TAU / 6.0;
            text.push_str(&format!(
                "\n[[obstacles]]\nx = {}\ny = {}\nl = 2.0\nbig_l = 2.5\n",
                -2.0 + 3.0 * a.cos(),
                -2.0 + 3.0 * a.sin()
            ));
        }
        text
    };
    let (f, p) = field_error(&ring(None));
    assert_eq!(f, "obstacles");
    assert!(matches!(p, Problem::StartEnclosed(_)), "{p:?}");
    // With one disc taken away its neighbours, 5.2 m apart, leave a 1.2 m
    // gap: the check lets it through.
    let open = Scenario::from_toml(&ring(Some(0)));
    assert!(open.is_ok(), "{open:?}");
}

#[test]
fn a_reference_that_starts_inside_an_avoidance_region_is_rejected() {
    // The obstacle at (1, 1): 1.41 m from the reference's start (0, 0),
    // inside l = 2; 4.24 m from the robot's (-2, -2), outside it.
    let (f, p) = field_error(&PAPER_LINE.replace("x = 8.0\ny = 10.0", "x = 1.0\ny = 1.0"));
    assert_eq!(f, "reference");
    assert!(
        matches!(p, Problem::StartsInAvoidance { obstacle: 0, .. }),
        "{p:?}"
    );
}
