//! The testbeds of section 5.2: terrain patches, sensors at their own
//! rates, ultrasonic obstacle sensing, the gear-motor limit, and the errors
//! of their configuration sections.

use wmr_scenario::{EXP_LINE, Estimator, Problem, Region, Scenario, ScenarioError, simulate};
use wmr_slip::{Gearmotor, SlipParams};

fn field_error(text: &str) -> (String, Problem) {
    match Scenario::from_toml(text) {
        Err(ScenarioError::Invalid { field, problem }) => (field, problem),
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

const STREAM: &str =
    "[[sensors.stream]]\nkind = \"camera_pose\"\nstd = [0.02, 0.02, 0.01]\nrate = 20.0\n";

#[test]
fn both_experiments_are_built_in_and_run() {
    for name in ["exp-line", "exp-circle"] {
        let sc = Scenario::builtin(name).unwrap();
        let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
        assert_eq!(log.rows.len(), sc.steps());
        assert!(
            log.rows.iter().all(|r| r.region != Region::Avoidance),
            "{name} collided"
        );
    }
}

#[test]
fn a_robot_crossing_the_sand_sees_exactly_the_patch_slip_while_inside() {
    let sc = Scenario::builtin("exp-line").unwrap();
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    let sand = SlipParams {
        i_l: 0.15,
        i_r: -0.15,
        delta: 0.1,
    };
    let inside: Vec<_> = log.rows.iter().filter(|r| r.on_patch).collect();
    // The disc of radius 1 m at (2.5, 2.5) on the line y = x at 2 m/s:
    // about 1 s of 0.02 s steps.
    assert!((45..=55).contains(&inside.len()), "{}", inside.len());
    for r in &log.rows {
        let dx = r.x - 2.5;
        let dy = r.y - 2.5;
        assert_eq!(r.on_patch, dx * dx + dy * dy <= 1.0, "t = {}", r.t);
        let nominal = SlipParams {
            i_l: r.nominal_i_l,
            i_r: r.nominal_i_r,
            delta: r.nominal_delta,
        };
        let noisy = [
            r.i_l - r.nominal_i_l,
            r.i_r - r.nominal_i_r,
            r.delta - r.nominal_delta,
        ];
        if r.on_patch {
            assert_eq!(nominal, sand, "t = {}", r.t);
            // The patch's own noise, clipped to 0.1.
            assert!(noisy.iter().all(|n| n.abs() <= 0.1));
            assert!(noisy.iter().any(|n| *n != 0.0));
        } else {
            // Outside: the base profile, which has no noise.
            assert_eq!(nominal, SlipParams::NONE, "t = {}", r.t);
            assert_eq!(noisy, [0.0; 3], "t = {}", r.t);
        }
    }
}

#[test]
fn the_camera_at_20_hz_is_fused_20_times_per_second() {
    let sc = Scenario::builtin("exp-line").unwrap();
    let log = simulate(&sc, Estimator::Ukf, 0).unwrap();
    let fused: usize = log.rows.iter().map(|r| r.fused).sum();
    // 30 s at 20 Hz from t = 0: readings at the first step at or after
    // each multiple of 0.05 s.
    assert_eq!(fused, 600);
    for w in log.rows.chunks(50) {
        assert_eq!(w.iter().map(|r| r.fused).sum::<usize>(), 20);
    }
    // Never more than one reading per step, never two steps in a row
    // without one ... at 0.02 s steps the gaps are 2 or 3 steps.
    let at: Vec<usize> = (0..log.rows.len())
        .filter(|&k| log.rows[k].fused == 1)
        .collect();
    assert!(at.windows(2).all(|w| (2..=3).contains(&(w[1] - w[0]))));
}

#[test]
fn the_controller_knows_an_obstacle_only_once_it_is_within_range() {
    let sc = Scenario::builtin("exp-line").unwrap();
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    let o = sc.obstacles[0];
    let mut seen = false;
    for r in &log.rows {
        let rho = (o.x - r.x).hypot(o.y - r.y);
        if rho <= o.big_l {
            seen = true;
        }
        // Known from the first reading within range L on (and kept).
        assert_eq!(r.known_obstacles, usize::from(seen), "t = {}", r.t);
    }
    assert!(seen);
    // Without [ultrasonic] the controller knows it from the start.
    let mut all = sc.clone();
    all.ultrasonic = None;
    let log = simulate(&all, Estimator::Aukf, 0).unwrap();
    assert!(log.rows.iter().all(|r| r.known_obstacles == 1));
}

#[test]
fn the_wheels_never_exceed_the_gearmotor_limit() {
    let mut sc = Scenario::builtin("exp-circle").unwrap();
    // A slower gear: 3900 rpm through 20:1 is 20.42 rad/s at the wheel,
    // below what the catch-up from 3 m behind asks for.
    let drive = Gearmotor {
        max_motor_rpm: 3900.0,
        gear_ratio: 20.0,
    };
    sc.drive = Some(drive);
    sc.controller.omega_max = 20.0;
    sc.validate().unwrap();
    let limit = drive.wheel_speed_limit().unwrap();
    // 20.42 rad/s at the wheel, 2.55 m/s at its rim (docs/reproduction.md).
    approx::assert_abs_diff_eq!(limit, 20.42, epsilon = 0.005);
    approx::assert_abs_diff_eq!(limit * sc.robot.r, 2.55, epsilon = 0.005);
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    assert!(
        log.rows
            .iter()
            .all(|r| r.omega_l.abs() <= limit && r.omega_r.abs() <= limit)
    );
    assert!(log.rows.iter().any(|r| r.saturated));
}

#[test]
fn bad_experiment_sections_name_the_field() {
    // An unknown sensor kind: the parser names the line and the key.
    let e = Scenario::from_toml(&EXP_LINE.replace("kind = \"camera_pose\"", "kind = \"lidar\""))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("kind = \"lidar\"") && e.contains("unknown variant `lidar`"),
        "{e}"
    );
    // A rate ≤ 0.
    for rate in ["0.0", "-20.0", "nan"] {
        let (f, p) = field_error(&EXP_LINE.replace("rate = 20.0", &format!("rate = {rate}")));
        assert_eq!(f, "sensors.stream[0].rate", "{rate}");
        assert!(matches!(p, Problem::NotPositive(_)), "{p:?}");
    }
    // A rate above one reading per step.
    let (f, p) = field_error(&EXP_LINE.replace("rate = 20.0", "rate = 100.0"));
    assert_eq!(f, "sensors.stream[0].rate");
    assert_eq!(p, Problem::RateAboveControl(50.0));
    // The wrong number of standard deviations, and a zero one.
    let (f, _) = field_error(&EXP_LINE.replace("std = [0.02, 0.02, 0.01]", "std = [0.02]"));
    assert_eq!(f, "sensors.stream[0].std");
    let (f, _) =
        field_error(&EXP_LINE.replace("std = [0.02, 0.02, 0.01]", "std = [0.02, 0.0, 0.01]"));
    assert_eq!(f, "sensors.stream[0].std");
    // A negative or too long latency.
    let (f, _) = field_error(&EXP_LINE.replace("rate = 20.0", "rate = 20.0\nlatency = -0.1"));
    assert_eq!(f, "sensors.stream[0].latency");
    let (f, p) = field_error(&EXP_LINE.replace("rate = 20.0", "rate = 20.0\nlatency = 3.0"));
    assert_eq!(f, "sensors.stream[0].latency");
    assert!(
        matches!(p, Problem::LatencyAboveBuffer { steps: 100, .. }),
        "{p:?}"
    );
    // Streams without kind = "multi_rate", and multi_rate without streams.
    let (f, _) = field_error(&EXP_LINE.replace("kind = \"multi_rate\"", "kind = \"pose\""));
    assert_eq!(f, "sensors.stream");
    let (f, _) = field_error(&EXP_LINE.replace(STREAM, ""));
    assert_eq!(f, "sensors.stream");
    // Only a heading: no three-quantity stream for the filter's own sensor.
    let (f, p) = field_error(&EXP_LINE.replace(
        "kind = \"camera_pose\"\nstd = [0.02, 0.02, 0.01]",
        "kind = \"camera_heading\"\nstd = [0.01]",
    ));
    assert_eq!(f, "sensors.stream");
    assert_eq!(p, Problem::NoThreeQuantityStream);
    // A patch with no area: a zero radius, and a degenerate polygon.
    let (f, p) = field_error(&EXP_LINE.replace("radius = 1.0", "radius = 0.0"));
    assert_eq!(f, "terrain[0].shape");
    assert!(matches!(p, Problem::Slip(_)), "{p:?}");
    assert!(p.to_string().contains("area"), "{p}");
    let (f, p) = field_error(&EXP_LINE.replace(
        "shape = { kind = \"circle\", x = 2.5, y = 2.5, radius = 1.0 }",
        "shape = { kind = \"polygon\", points = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]] }",
    ));
    assert_eq!(f, "terrain[0].shape");
    assert!(matches!(p, Problem::Slip(_)), "{p:?}");
    assert!(p.to_string().contains("no area"), "{p}");
    // A patch slip that breaks Assumption 1.
    let (f, _) = field_error(&EXP_LINE.replace(
        "i_l = { kind = \"constant\", value = 0.15 }",
        "i_l = { kind = \"constant\", value = 1.0 }",
    ));
    assert_eq!(f, "terrain[0].slip");
    // A range ≤ 0, a negative range noise.
    for range in ["0.0", "-4.0", "inf"] {
        let (f, p) = field_error(&EXP_LINE.replace(
            "range_std = 0.02",
            &format!("range = {range}\nrange_std = 0.02"),
        ));
        assert_eq!(f, "ultrasonic.range", "{range}");
        assert!(matches!(p, Problem::NotPositive(_)), "{p:?}");
    }
    let (f, _) = field_error(&EXP_LINE.replace("range_std = 0.02", "range_std = -0.02"));
    assert_eq!(f, "ultrasonic.range_std");
    // A wheel limit above what the gear-motor gives, and a bad gear.
    let (f, p) = field_error(&EXP_LINE.replace("omega_max = 40.0", "omega_max = 41.0"));
    assert_eq!(f, "controller.omega_max");
    match p {
        Problem::AboveDriveLimit(limit) => {
            approx::assert_abs_diff_eq!(limit, 40.8407, epsilon = 1e-4);
        }
        other => panic!("{other:?}"),
    }
    let (f, p) = field_error(&EXP_LINE.replace("gear_ratio = 10.0", "gear_ratio = 0.0"));
    assert_eq!(f, "drive");
    assert!(matches!(p, Problem::Slip(_)), "{p:?}");
    assert!(p.to_string().contains("gear_ratio"), "{p}");
}

fn variant(file: &str) -> Scenario {
    Scenario::load(&format!("{}/tests/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn the_printed_circle_obstacle_contains_the_robots_start() {
    // R25: (-1, 1.3) is 1.3 m from the start (-1, 0), inside l = 1.5 m; the
    // scenario check rejects it, naming the robot's start.
    let path = format!(
        "{}/tests/exp-circle-printed-obstacle.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    match Scenario::load(&path) {
        Err(ScenarioError::Invalid { field, problem }) => {
            assert_eq!(field, "initial");
            match problem {
                Problem::StartsInAvoidance {
                    obstacle,
                    distance,
                    l,
                    ..
                } => {
                    assert_eq!((obstacle, l), (0, 1.5));
                    approx::assert_abs_diff_eq!(distance, 1.3, epsilon = 1e-12);
                }
                other => panic!("{other:?}"),
            }
            assert!(
                problem.to_string().contains("distance 1.300 m < l = 1.5 m"),
                "{problem}"
            );
        }
        other => panic!("expected the start to be rejected, got {other:?}"),
    }
    // The chosen reading starts outside the detection region.
    let ours = simulate(
        &Scenario::builtin("exp-circle").unwrap(),
        Estimator::Aukf,
        0,
    )
    .unwrap();
    assert_eq!(ours.rows[0].region, Region::Outside);
}

#[test]
fn reading_the_line_obstacle_as_3_4_3_7_keeps_the_robot_off_the_sand() {
    // R25: the obstacle 1.5 m (= l) from the sand's centre, 0.21 m from the
    // path: the robot swerves before the sand and never crosses it, and
    // takes more than twice the paper's 3.5 s to come back within 0.1 m.
    let sc = variant("exp-line-obstacle-3.4-3.7.toml");
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    assert!(log.rows.iter().all(|r| !r.on_patch));
    let detected = log
        .rows
        .iter()
        .find(|r| r.region != Region::Outside)
        .unwrap()
        .t;
    assert!(detected < 1.0, "{detected}");
    let m = wmr_scenario::Metrics::of(&sc, &log);
    assert!(!m.collided);
    let back = log
        .rows
        .iter()
        .rposition(|r| r.e1.hypot(r.e2) > 0.1)
        .map(|k| log.rows[k + 1].t)
        .unwrap();
    assert!(back > 7.0, "{back}");
    // The numbers R25 quotes: the peak error and the time back within 0.1 m.
    let peak = log
        .rows
        .iter()
        .map(|r| r.e1.hypot(r.e2))
        .fold(0.0, f64::max);
    assert!((peak - 5.04).abs() < 0.005, "{peak}");
    assert!((back - 7.64).abs() < 0.005, "{back}");
    // The printed reading crosses the sand.
    let ours = simulate(&Scenario::builtin("exp-line").unwrap(), Estimator::Aukf, 0).unwrap();
    assert!(ours.rows.iter().any(|r| r.on_patch));
}

#[test]
fn the_reference_paths_pass_the_obstacles_inside_l_and_outside_l() {
    use unified_control::Trajectory;
    // R25 (and R19 for the circle study): the closest approach of each
    // reference to its obstacle, and when the line's robot first comes
    // within L.
    for (name, expect) in [
        ("exp-line", 2.12),
        ("exp-circle", 2.81),
        ("paper-circle", 2.98),
    ] {
        let sc = Scenario::builtin(name).unwrap();
        let o = sc.obstacles[0];
        let closest = (0..=sc.steps())
            .map(|k| {
                let p = sc.reference.sample(k as f64 * sc.ts);
                (p.x - o.x).hypot(p.y - o.y)
            })
            .fold(f64::INFINITY, f64::min);
        assert!((closest - expect).abs() < 0.005, "{name}: {closest}");
        assert!(o.l < closest && closest < o.big_l);
    }
    let sc = Scenario::builtin("exp-line").unwrap();
    let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
    let t = log
        .rows
        .iter()
        .find(|r| r.region != Region::Outside)
        .unwrap()
        .t;
    assert!((23.0..24.0).contains(&t), "{t}");
}

#[test]
fn every_filter_form_fuses_streams_of_every_kind_at_their_own_rates() {
    // A camera pose at 10 Hz (the filter's own sensor), a heading at 50 Hz,
    // velocities at 25 Hz arriving 0.04 s late.
    let streams = "[[sensors.stream]]\nkind = \"camera_pose\"\nstd = [0.02, 0.02, 0.01]\nrate = 10.0\n\n\
                   [[sensors.stream]]\nkind = \"camera_heading\"\nstd = [0.005]\n\n\
                   [[sensors.stream]]\nkind = \"velocity\"\nstd = [0.05, 0.05, 0.02]\nrate = 25.0\nlatency = 0.04\n";
    let text = EXP_LINE.replace(STREAM, streams);
    for form in wmr_scenario::FilterForm::ALL {
        let mut sc = Scenario::from_toml(&text).unwrap();
        sc.estimator.filter = form;
        sc.duration = 10.0;
        let log = simulate(&sc, Estimator::Aukf, 0).unwrap();
        let fused: usize = log.rows.iter().map(|r| r.fused).sum();
        // 10 s: 100 poses + 500 headings + 250 velocities, less the 2 steps
        // of velocities still in flight at the end (one reading).
        assert_eq!(fused, 100 + 500 + 250 - 1, "{form:?}");
        let last = log.rows.last().unwrap();
        let err = (last.est_x - last.x).hypot(last.est_y - last.y);
        assert!(err < 0.05, "{form:?}: estimate {err} m off");
        assert!((last.est_theta - last.theta).abs() < 0.02, "{form:?}");
    }
}
