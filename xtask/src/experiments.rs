//! The experiments of section 5.2 as simulated testbeds (`exp-line`,
//! `exp-circle`): Figs 8–9 and the settling and no-collision claims, for the
//! printed law and the repaired one, with the AUKF on the camera, with the
//! paper's odometry fused as a measurement, and with the true pose and slip
//! (oracle).
//!
//! The computation gives typed rows and typed verdicts; [`markdown`] and
//! [`csv()`] only format them.

use std::fmt::Write as _;
use std::path::Path;

use unified_control::Trajectory;
use wmr_scenario::{
    BandKind, ErrorSource, Estimator, Metrics, Region, RunLog, Scenario, SensorStream, StreamKind,
    Summary, monte_carlo, simulate,
};
use wmr_viz::plots::{HLine, LOG_FLOOR, Series, chart, log_chart, palette};

use crate::controllers::Arm;
use crate::paper::paper_settling;
use crate::settling::{self, ReadingClaim, ReadingRow};
use crate::verdict::{Verdict, held};

/// An experiment and its figure.
pub struct Experiment {
    /// The built-in scenario.
    pub builtin: &'static str,
    /// "Fig. 8".
    pub figure: &'static str,
    /// `docs/results/<fig_dir>/`.
    pub fig_dir: &'static str,
}

/// Both experiments.
pub const EXPERIMENTS: [Experiment; 2] = [
    Experiment {
        builtin: "exp-line",
        figure: "Fig. 8",
        fig_dir: "fig8",
    },
    Experiment {
        builtin: "exp-circle",
        figure: "Fig. 9",
        fig_dir: "fig9",
    },
];

/// What the controller is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sensing {
    /// The scenario's AUKF on the camera at 20 Hz (encoders as its input).
    Camera,
    /// The camera with a tenth of the noise (2 mm, 1 mrad): what the 0.5 %
    /// bands ask of the sensing.
    PreciseCamera,
    /// The same plus the pose dead-reckoned from the encoders fused as a
    /// measurement at every step, as the paper describes (it drifts under
    /// slip).
    OdometryFused,
    /// The true pose and slip (no estimation error): what the controller
    /// alone achieves.
    Oracle,
}

impl Sensing {
    /// The table label.
    pub fn label(self) -> &'static str {
        match self {
            Sensing::Camera => "AUKF, camera 20 Hz",
            Sensing::PreciseCamera => "AUKF, camera 20 Hz with a tenth of the noise",
            Sensing::OdometryFused => "AUKF, camera 20 Hz + odometry fused (as printed)",
            Sensing::Oracle => "true pose and slip (oracle)",
        }
    }

    fn filter(self) -> Estimator {
        match self {
            Sensing::Camera | Sensing::PreciseCamera | Sensing::OdometryFused => Estimator::Aukf,
            Sensing::Oracle => Estimator::Oracle,
        }
    }

    /// The scenario with this sensing.
    pub fn apply(self, sc: &Scenario) -> Scenario {
        let mut s = sc.clone();
        if self == Sensing::PreciseCamera {
            for st in &mut s.sensors.stream {
                for v in &mut st.std {
                    *v /= 10.0;
                }
            }
        }
        if self == Sensing::OdometryFused {
            // The encoder pose at every control step, with the noise of one
            // encoder reading (ours).
            s.sensors.stream.push(SensorStream {
                kind: StreamKind::Odometry,
                std: vec![0.01, 0.01, 0.005],
                rate: None,
                latency: 0.0,
            });
        }
        s
    }
}

/// The arms of the table, in order.
pub const ARMS: [(Arm, Sensing); 6] = [
    (Arm::FeedForward, Sensing::Camera),
    (Arm::Printed, Sensing::Camera),
    (Arm::FeedForward, Sensing::PreciseCamera),
    (Arm::FeedForward, Sensing::OdometryFused),
    (Arm::FeedForward, Sensing::Oracle),
    (Arm::Printed, Sensing::Oracle),
];

/// The Monte-Carlo results of one (experiment, arm, sensing).
#[derive(Clone, Debug)]
pub struct Row {
    /// The built-in experiment.
    pub study: &'static str,
    /// The controller.
    pub arm: Arm,
    /// The sensing.
    pub sensing: Sensing,
    /// Runs.
    pub runs: usize,
    /// Seed 0's settling time to the 0.5 % band (s).
    pub seed0_settling: Option<f64>,
    /// Seed 0's band (m).
    pub seed0_band: f64,
    /// Runs that settled into the 0.5 % band.
    pub settled: usize,
    /// Settling time to the 0.5 % band over the runs that settled (s).
    pub settling: Option<Summary>,
    /// Runs that settled to 0.1 m.
    pub settled_abs: usize,
    /// Settling time to 0.1 m over those runs (s).
    pub settling_abs: Option<Summary>,
    /// Runs with a collision.
    pub collisions: usize,
    /// The smallest clearance `d_ro − l` over all runs (m).
    pub min_clearance: f64,
    /// Position error at the end (m).
    pub final_error: Summary,
    /// Larger wheel's mean |Δω| of the commands (rad/s per step).
    pub mean_step: Summary,
    /// Fraction of steps with a saturated wheel.
    pub saturation: Summary,
    /// Claim (d) read every way ([`crate::settling`]).
    pub readings: Vec<ReadingRow>,
}

fn of_settled(xs: Vec<f64>) -> Option<Summary> {
    (!xs.is_empty()).then(|| Summary::of(&xs))
}

impl Row {
    fn of(study: &'static str, arm: Arm, sensing: Sensing, sc: &Scenario, ms: &[Metrics]) -> Self {
        let l = sc
            .obstacles
            .iter()
            .map(|o| o.l)
            .fold(f64::INFINITY, f64::min);
        let s = |f: fn(&Metrics) -> f64| Summary::of(&ms.iter().map(f).collect::<Vec<_>>());
        let frac: Vec<f64> = ms.iter().filter_map(|m| m.settling_time_fraction).collect();
        let abs: Vec<f64> = ms.iter().filter_map(|m| m.settling_time_abs).collect();
        Self {
            study,
            arm,
            sensing,
            runs: ms.len(),
            seed0_settling: ms.first().and_then(|m| m.settling_time_fraction),
            seed0_band: ms.first().map_or(0.0, |m| m.settle_band),
            settled: frac.len(),
            settling: of_settled(frac),
            settled_abs: abs.len(),
            settling_abs: of_settled(abs),
            collisions: ms.iter().filter(|m| m.collided).count(),
            min_clearance: ms
                .iter()
                .map(|m| m.min_distance)
                .fold(f64::INFINITY, f64::min)
                - l,
            final_error: s(|m| m.final_position_error),
            mean_step: s(|m| m.control.mean_abs_step),
            saturation: s(|m| m.saturation_fraction),
            readings: settling::summarise(ms),
        }
    }
}

/// Seed-0 logs of the figures: the default (repaired law, AUKF) and the
/// printed law.
pub struct Traces {
    /// The experiment's scenario.
    pub scenario: Scenario,
    /// Repaired law, AUKF on the camera.
    pub repaired: RunLog,
    /// Printed law, AUKF on the camera.
    pub printed: RunLog,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Run every arm of `study` over `seeds` seeds.
///
/// # Errors
///
/// The first failing run.
pub fn compute(study: &'static str, seeds: usize) -> Result<(Vec<Row>, Traces), String> {
    let base = Scenario::builtin(study).map_err(err)?;
    let mut rows = Vec::new();
    for (arm, sensing) in ARMS {
        let sc = sensing.apply(&arm.apply(&base));
        let mc = monte_carlo(&sc, sensing.filter(), 0, seeds, 0, &|| {}).map_err(err)?;
        rows.push(Row::of(study, arm, sensing, &sc, &mc.runs));
    }
    let run = |arm: Arm| simulate(&arm.apply(&base), Estimator::Aukf, 0).map_err(err);
    let traces = Traces {
        repaired: run(Arm::FeedForward)?,
        printed: run(Arm::Printed)?,
        scenario: base,
    };
    Ok((rows, traces))
}

/// What a claim of section 5.2 says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClaimKind {
    /// Settling to the 0.5 % band within the paper's time.
    Settling {
        /// The paper's time (s).
        paper: f64,
    },
    /// No collision (Figs 8 (a), 9 (a)).
    NoCollision,
}

/// A claim of section 5.2 on one experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Claim {
    /// The experiment.
    pub study: &'static str,
    /// What it claims.
    pub kind: ClaimKind,
}

/// The verdicts of both claims on every experiment's default row
/// (repaired law, AUKF on the camera): every run settles and the mean
/// settling time is at most the paper's; no run collides.
pub fn verdicts(rows: &[Row]) -> Vec<Verdict<Claim>> {
    let mut out = Vec::new();
    for r in rows
        .iter()
        .filter(|r| r.arm == Arm::FeedForward && r.sensing == Sensing::Camera)
    {
        let study = r.study;
        if let Some(paper) = paper_settling(study) {
            let kind = ClaimKind::Settling { paper };
            let holds = r.settled == r.runs && r.settling.is_some_and(|s| s.mean <= paper);
            out.push(Verdict::new(Claim { study, kind }, holds, ()));
        }
        let kind = ClaimKind::NoCollision;
        out.push(Verdict::new(Claim { study, kind }, r.collisions == 0, ()));
    }
    out
}

/// Claim (d)'s readings on the printed and the repaired law with the AUKF
/// on the camera, one list per experiment (the same readings in the same
/// order in each).
pub fn reading_verdicts(rows: &[Row]) -> Vec<Vec<Verdict<ReadingClaim, ReadingRow>>> {
    let mut out = Vec::new();
    for e in &EXPERIMENTS {
        let Some(paper) = paper_settling(e.builtin) else {
            continue;
        };
        let mut v = Vec::new();
        for arm in [Arm::FeedForward, Arm::Printed] {
            let of =
                |r: &&Row| r.study == e.builtin && r.arm == arm && r.sensing == Sensing::Camera;
            if let Some(r) = rows.iter().find(of) {
                v.extend(settling::verdicts(
                    r.study,
                    r.arm.label(),
                    paper,
                    &r.readings,
                ));
            }
        }
        if !v.is_empty() {
            out.push(v);
        }
    }
    out
}

fn time_text(t: Option<f64>) -> String {
    t.map_or("never".into(), |t| format!("{t:.2}"))
}

fn settled_text(s: &Option<Summary>, n: usize, runs: usize) -> String {
    match s {
        Some(s) if s.n >= 2 => format!("{:.2} ± {:.2} ({n} of {runs})", s.mean, s.ci95),
        Some(s) => format!("{:.2} ({n} of {runs})", s.mean),
        None => format!("never (0 of {runs})"),
    }
}

/// The experiments' section of `docs/results/README.md`.
pub fn markdown(rows: &[Row], verdicts: &[Verdict<Claim>], seeds: usize) -> String {
    let mut s = String::new();
    let dwell = Scenario::builtin(EXPERIMENTS[0].builtin).map_or(0.0, |sc| sc.metrics.settle_dwell);
    let _ = writeln!(
        s,
        "## Experiments of section 5.2 as simulated testbeds (Figs 8–9)\n\n\
         `exp-line` and `exp-circle` ([`scenarios/`](../../scenarios/)): sand patches with their own slip, \
         the encoders as the filter's input and a camera pose every 0.05 s, obstacles found by ultrasonic range sensing \
         (range L, 2 cm noise), motors limited to 3900 rpm through a 10:1 gear (40.84 rad/s at the wheel), the realistic \
         actuator of R24. The readings of the text's contradictions (the obstacle at (−1, 1.3) inside the robot's start, \
         the band of a run that starts on its reference, the encoder pose) are R25 in \
         [`docs/reproduction.md`](../reproduction.md). Figures: [`fig8/`](fig8/), [`fig9/`](fig9/); CSV: \
         [`experiments.csv`](experiments.csv).\n\n\
         Settling is the first time after which the true position error stays within 0.5 % of its peak before the robot \
         first enters a detection region (the start and the sand, not the obstacle; `settle_reference = \"before_obstacle\"`), \
         for at least {dwell} s before that (`settle_dwell`; a run inside the band only on its last samples has not settled). \
         Times are seed 0, and the mean ± 95 % CI over the {seeds} seeds of the runs that settle. The paper's times are \
         from its hardware experiments, shown for comparison only.\n"
    );
    let _ = writeln!(
        s,
        "| experiment | controller | sensing | 0.5 % band, seed 0 (m) | seed 0: settling (s) | settling to 0.5 % (s, runs) | paper's (s) | settling to 0.1 m (s, runs) | collisions | min clearance d − l (m) | final error (m) | mean \\|Δω\\| (rad/s/step) | saturated steps |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.4} | {} | {} | {} | {} | {} of {} | {:.3} | {:.4} | {:.3} | {:.1} % |",
            r.study,
            r.arm.label(),
            r.sensing.label(),
            r.seed0_band,
            time_text(r.seed0_settling),
            settled_text(&r.settling, r.settled, r.runs),
            paper_settling(r.study).map_or("—".into(), |t| format!("{t}")),
            settled_text(&r.settling_abs, r.settled_abs, r.runs),
            r.collisions,
            r.runs,
            r.min_clearance,
            r.final_error.mean,
            r.mean_step.mean,
            100.0 * r.saturation.mean,
        );
    }
    s + &claims_markdown(verdicts)
        + &settling_markdown(rows)
        + &settling::markdown(&reading_verdicts(rows), dwell)
}

/// The claims' table and count.
fn claims_markdown(verdicts: &[Verdict<Claim>]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nClaims, on the default (repaired law, AUKF on the camera):\n"
    );
    let _ = writeln!(s, "| experiment | claim | holds |");
    let _ = writeln!(s, "|---|---|---|");
    for v in verdicts {
        let claim = match v.claim.kind {
            ClaimKind::Settling { paper } => {
                format!("settles to the 0.5 % band within {paper} s (every run, on average)")
            }
            ClaimKind::NoCollision => "no collision (Figs 8 (a), 9 (a))".to_string(),
        };
        let _ = writeln!(
            s,
            "| {} | {claim} | {} |",
            v.claim.study,
            if v.holds { "yes" } else { "**no**" }
        );
    }
    let held = held(verdicts);
    let _ = writeln!(s, "\n{held} of {} claims hold.\n", verdicts.len());
    s
}

/// The default's and the oracle's settling times, in words.
fn settling_markdown(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Settling times to the 0.5 % band:\n");
    for r in rows {
        let default = r.arm == Arm::FeedForward && r.sensing == Sensing::Camera;
        let oracle = r.arm == Arm::FeedForward && r.sensing == Sensing::Oracle;
        if default || oracle {
            let _ = writeln!(
                s,
                "- {}, {}: seed 0 {}; mean over the seeds that settle (s): {} (the paper's: {} s).",
                r.study,
                if default {
                    "the default (repaired law, AUKF)"
                } else {
                    "the repaired law with the true pose and slip"
                },
                r.seed0_settling
                    .map_or("never settles".into(), |t| format!("{t:.2} s")),
                settled_text(&r.settling, r.settled, r.runs),
                paper_settling(r.study).map_or("—".into(), |t| format!("{t}")),
            );
        }
    }
    let _ = writeln!(s);
    s
}

/// `docs/results/experiments.csv`.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "experiment,controller,sensing,runs,seed0_band,seed0_settling,settled_runs,settling_mean,settling_ci95,settled_abs_runs,settling_abs_mean,collisions,min_clearance,final_error,mean_abs_step,saturation_fraction\n",
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.4}"));
    for r in rows {
        let _ = writeln!(
            s,
            "{},{:?},{:?},{},{:.6},{},{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6}",
            r.study,
            r.arm,
            r.sensing,
            r.runs,
            r.seed0_band,
            opt(r.seed0_settling),
            r.settled,
            opt(r.settling.map(|x| x.mean)),
            opt(r.settling.map(|x| x.ci95)),
            r.settled_abs,
            opt(r.settling_abs.map(|x| x.mean)),
            r.collisions,
            r.min_clearance,
            r.final_error.mean,
            r.mean_step.mean,
            r.saturation.mean,
        );
    }
    s
}

/// Panels (a) trajectory and (b) tracking errors of seed 0, as SVG and PNG.
///
/// # Errors
///
/// A drawing error.
pub fn draw(dir: &Path, figure: &str, t: &Traces) -> Result<(), String> {
    let sc = &t.scenario;
    let mut traj = vec![Series {
        label: "reference".into(),
        points: t
            .repaired
            .rows
            .iter()
            .map(|r| {
                let p = sc.timed_reference().sample(r.t);
                (p.x, p.y)
            })
            .collect(),
        color: palette::TRUTH,
        dashed: true,
    }];
    for (label, log, color) in [
        ("robot, repaired law", &t.repaired, palette::AUKF),
        ("robot, printed law", &t.printed, palette::FAIL),
    ] {
        traj.push(Series {
            label: label.into(),
            points: log.rows.iter().map(|r| (r.x, r.y)).collect(),
            color,
            dashed: false,
        });
    }
    for p in &sc.terrain {
        traj.push(Series {
            label: format!("{} (slip patch)", p.name),
            points: p.shape.outline(),
            color: palette::FAIL2,
            dashed: true,
        });
    }
    chart(
        &dir.join("a_trajectory"),
        &format!("{figure} (a) trajectory, obstacle and sand (seed 0, AUKF)"),
        "x (m)",
        "y (m)",
        &traj,
        &[],
        &sc.obstacles,
        true,
    )
    .map_err(err)?;
    errors_panels(dir, figure, t)
}

/// A vertical dashed line at `x` over `ys`, as a series (for a time mark).
fn vline(label: String, x: f64, ys: (f64, f64), color: plotters::style::RGBColor) -> Series {
    Series {
        label,
        points: vec![(x, ys.0), (x, ys.1)],
        color,
        dashed: true,
    }
}

/// Panels (b) position errors, with the 0.5 % band and the settling time,
/// and (c) the heading error, each unit on its own axis.
fn errors_panels(dir: &Path, figure: &str, t: &Traces) -> Result<(), String> {
    let log = &t.repaired;
    let m = Metrics::of(&t.scenario, log);
    let series = |label: &str, f: fn(&wmr_scenario::LogRow) -> f64, color| Series {
        label: label.into(),
        points: log.rows.iter().map(|r| (r.t, f(r))).collect(),
        color,
        dashed: false,
    };
    let mut position = vec![
        series("e1 = x - x_r", |r| r.e1, palette::UKF),
        series("e2 = y - y_r", |r| r.e2, palette::AUKF),
        series("|e| = |(e1, e2)|", |r| r.e1.hypot(r.e2), palette::TRUTH),
    ];
    let span = position
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold((0.0f64, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    let band = m.settle_band;
    let settled = match m.settling_time_fraction {
        Some(ts) => {
            position.push(vline(
                format!("settled: {ts:.2} s"),
                ts,
                span,
                palette::FAIL2,
            ));
            format!("settles in {ts:.2} s")
        }
        None => "never settles".into(),
    };
    chart(
        &dir.join("b_tracking_errors"),
        &format!("{figure} (b) position errors, repaired law (seed 0, AUKF; {settled})"),
        "t (s)",
        "error (m)",
        &position,
        &[HLine {
            label: format!("0.5 % band: {band:.4} m"),
            y: band,
            color: palette::FAIL,
        }],
        &[],
        false,
    )
    .map_err(err)?;
    chart(
        &dir.join("c_heading_error"),
        &format!("{figure} (c) heading error, repaired law (seed 0, AUKF)"),
        "t (s)",
        "e3 = theta - theta_r (rad)",
        &[series("e3", |r| r.e3, palette::AUKF)],
        &[HLine {
            label: "0".into(),
            y: 0.0,
            color: palette::TRUTH,
        }],
        &[],
        false,
    )
    .map_err(err)?;
    log_panel(dir, figure, log, &m)
}

/// A band's colour in panel (d).
fn band_color(b: BandKind) -> plotters::style::RGBColor {
    match b {
        BandKind::InitialError => palette::FAIL,
        BandKind::Disturbance => palette::FAIL2,
        BandKind::Absolute => palette::DETECT,
        BandKind::AbsoluteFine => palette::CYCLE[6],
    }
}

/// Panel (d): ‖e‖ on a log axis, on the true pose, the estimate and the
/// camera, over the whole run, with every settling band of claim (d), the
/// estimate's settling time into each (R25; settling is read before the
/// obstacle) and the time the robot enters the detection region.
fn log_panel(dir: &Path, figure: &str, log: &RunLog, m: &Metrics) -> Result<(), String> {
    let mut series: Vec<Series> = [
        (ErrorSource::Measurement, palette::CYCLE[4]),
        (ErrorSource::Estimate, palette::AUKF),
        (ErrorSource::Truth, palette::TRUTH),
    ]
    .into_iter()
    .map(|(source, color)| Series {
        label: format!("|e| on the {}", settling::source_text(source)),
        points: log
            .rows
            .iter()
            .filter_map(|r| Some((r.t, source.error(r)?)))
            .collect(),
        color,
        dashed: false,
    })
    .collect();
    let ys = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|&y| y > 0.0)
        .fold((f64::INFINITY, LOG_FLOOR), |(a, b), y| (a.min(y), b.max(y)));
    let mut hlines = Vec::new();
    for r in m
        .settling
        .iter()
        .filter(|r| r.source == ErrorSource::Estimate)
    {
        let Some(band) = r.band else { continue };
        let color = band_color(r.band_kind);
        let name = settling::band_text(r.band_kind);
        let when = match r.time {
            Some(ts) => {
                series.push(vline(String::new(), ts, ys, color));
                format!("settles {ts:.2} s")
            }
            None => "never".into(),
        };
        hlines.push(HLine {
            label: format!("{name} ({:.2} mm): {when}", 1e3 * band),
            y: band,
            color,
        });
    }
    if let Some(at) = log.rows.iter().find(|r| r.region != Region::Outside) {
        let label = format!("detection region entered: {:.2} s", at.t);
        series.push(vline(label, at.t, ys, palette::AVOID));
    }
    log_chart(
        &dir.join("d_error_log"),
        &format!(
            "{figure} (d) |e| and claim (d)'s bands, with when the estimate settles (seed 0, AUKF)"
        ),
        ("t (s)", "|e| (m)"),
        &series,
        &hlines,
    )
    .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(mean: f64) -> Summary {
        Summary::of(&[mean, mean])
    }

    fn row(study: &'static str, arm: Arm, sensing: Sensing, settled: usize, mean: f64) -> Row {
        Row {
            study,
            arm,
            sensing,
            runs: 10,
            seed0_settling: Some(mean),
            seed0_band: 0.01,
            settled,
            settling: (settled > 0).then(|| s(mean)),
            settled_abs: 10,
            settling_abs: Some(s(1.0)),
            collisions: usize::from(sensing == Sensing::Oracle),
            min_clearance: 1.0,
            final_error: s(0.01),
            mean_step: s(0.5),
            saturation: s(0.0),
            readings: Vec::new(),
        }
    }

    #[test]
    fn verdicts_judge_the_default_row_only_against_the_papers_times() {
        let rows = [
            row("exp-line", Arm::FeedForward, Sensing::Camera, 10, 3.4),
            row("exp-line", Arm::Printed, Sensing::Camera, 0, 0.0),
            row("exp-line", Arm::FeedForward, Sensing::Oracle, 10, 1.0),
            row("exp-circle", Arm::FeedForward, Sensing::Camera, 10, 4.3),
        ];
        let v = verdicts(&rows);
        assert_eq!(v.len(), 4);
        // 3.4 s ≤ 3.5 s on the line; 4.3 s > 4.2 s on the circle.
        let settling = ClaimKind::Settling { paper: 3.5 };
        let line = |kind| Claim {
            study: "exp-line",
            kind,
        };
        assert_eq!(v[0], Verdict::new(line(settling), true, ()));
        assert!(v[1].holds && v[1].claim == line(ClaimKind::NoCollision));
        assert!(!v[2].holds);
        // The oracle row's collision is not the default's.
        assert!(v[3].holds);
        // A run that never settles fails the claim whatever the mean.
        let mut r = row("exp-line", Arm::FeedForward, Sensing::Camera, 9, 1.0);
        r.runs = 10;
        assert!(!verdicts(&[r])[0].holds);
    }

    #[test]
    fn odometry_fusion_adds_one_stream_and_nothing_else() {
        let sc = Scenario::builtin("exp-line").unwrap();
        let with = Sensing::OdometryFused.apply(&sc);
        assert_eq!(with.sensors.stream.len(), sc.sensors.stream.len() + 1);
        assert_eq!(
            with.sensors.stream.last().map(|s| s.kind),
            Some(StreamKind::Odometry)
        );
        assert_eq!(Sensing::Camera.apply(&sc), sc);
        assert!(with.validate().is_ok());
        let precise = Sensing::PreciseCamera.apply(&sc);
        assert_eq!(precise.sensors.stream[0].std, vec![0.002, 0.002, 0.001]);
        assert_eq!(precise.sensors.stream.len(), sc.sensors.stream.len());
    }
}
