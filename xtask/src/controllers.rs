//! The controller comparison of `cargo xtask reproduce`: the printed law
//! (eq 33 at the paper's gains), the repaired feed-forward law (the
//! default, R23), the feed-forward law at the paper's gains (to show that
//! the gains, not the structure, make the printed law chatter) and the
//! Kanayama et al. (1990) baseline, on both studies, with the ideal and
//! with a realistic actuator, over the same seeds, with the AUKF.
//!
//! The computation gives typed rows and typed verdicts (the targets of the
//! controller issue); [`markdown`] and [`csv()`] only format them.

use std::fmt::Write as _;
use std::path::Path;

use unified_control::{Gains, Law, ThetaRate, Trajectory};
use wmr_scenario::{Estimator, Metrics, RunLog, Scenario, Summary, monte_carlo, simulate};
use wmr_slip::Actuator;
use wmr_viz::plots::{HLine, Series, chart, log_chart, palette};

use crate::verdict::{Verdict, held};

/// The realistic actuator (ours; the paper gives none): a 50 ms lag and
/// 100 rad/s² (12.5 m/s² at the wheel's 12.5 cm radius, 0 to ω_max =
/// 40 rad/s in 0.4 s).
pub const REALISTIC: Actuator = Actuator {
    time_constant: 0.05,
    accel_limit: Some(100.0),
};

/// A sluggish actuator (ours): the same lag, 40 rad/s² (5 m/s², 0 to ω_max
/// in 1 s). The repaired law's gains are scheduled to it (R29).
pub const SLUGGISH: Actuator = Actuator {
    time_constant: 0.05,
    accel_limit: Some(40.0),
};

/// A controller under comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arm {
    /// Eq 33 as printed (stable sign convention) at k₁ = 50, k₂ = 20, with
    /// the backward-difference θ̇_r of the first reproduction.
    Printed,
    /// The repaired default (R23): feed-forward, k₁ = 10, k₂ = 5, v̄ = 1.5 m/s.
    FeedForward,
    /// The repaired law at the paper's gains and without the feedback bound.
    FeedForwardPaperGains,
    /// Kanayama et al. (1990) with the same potential and slip compensation.
    Kanayama,
}

impl Arm {
    /// Every arm, in table order.
    pub const ALL: [Arm; 4] = [
        Arm::Printed,
        Arm::FeedForward,
        Arm::FeedForwardPaperGains,
        Arm::Kanayama,
    ];

    /// The table label.
    pub fn label(self) -> &'static str {
        match self {
            Arm::Printed => "printed law (eq 33), k₁ = 50, k₂ = 20",
            Arm::FeedForward => "repaired law (R23, default), k₁ = 10, k₂ = 5",
            Arm::FeedForwardPaperGains => "repaired law at k₁ = 50, k₂ = 20, no bound",
            Arm::Kanayama => "Kanayama (1990) baseline",
        }
    }

    /// The scenario with this arm's controller.
    pub fn apply(self, sc: &Scenario) -> Scenario {
        let mut s = sc.clone();
        let c = &mut s.controller;
        match self {
            Arm::Printed => {
                c.law = Law::Printed;
                (c.k1, c.k2) = (Gains::PAPER.k1, Gains::PAPER.k2);
                c.theta_rate = ThetaRate::BackwardDifference;
            }
            Arm::FeedForward => c.law = Law::FeedForward,
            Arm::FeedForwardPaperGains => {
                c.law = Law::FeedForward;
                (c.k1, c.k2) = (Gains::PAPER.k1, Gains::PAPER.k2);
                c.feedback_limit = f64::INFINITY;
            }
            Arm::Kanayama => c.law = Law::Kanayama,
        }
        s
    }
}

/// The actuator of a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drive {
    /// The wheels follow the command at once.
    Ideal,
    /// [`REALISTIC`].
    Realistic,
    /// [`SLUGGISH`].
    Sluggish,
}

impl Drive {
    /// Every actuator, in table order.
    pub const ALL: [Drive; 3] = [Drive::Ideal, Drive::Realistic, Drive::Sluggish];

    /// The table label.
    pub fn label(self) -> &'static str {
        match self {
            Drive::Ideal => "ideal",
            Drive::Realistic => "50 ms lag, 100 rad/s²",
            Drive::Sluggish => "50 ms lag, 40 rad/s²",
        }
    }

    fn apply(self, sc: &mut Scenario) {
        sc.actuator = match self {
            Drive::Ideal => Actuator::IDEAL,
            Drive::Realistic => REALISTIC,
            Drive::Sluggish => SLUGGISH,
        };
    }
}

/// The Monte-Carlo results of one (study, arm, actuator).
#[derive(Clone, Debug)]
pub struct Row {
    /// The built-in study.
    pub study: &'static str,
    /// The controller.
    pub arm: Arm,
    /// The actuator.
    pub drive: Drive,
    /// Runs.
    pub runs: usize,
    /// Larger wheel's mean |Δω| of the commands (rad/s per step).
    pub mean_step: Summary,
    /// Larger wheel's max |Δω| (rad/s per step).
    pub max_step: Summary,
    /// Total variation of both wheels' commands (rad/s).
    pub total_variation: Summary,
    /// Fraction of steps with a saturated wheel.
    pub saturation: Summary,
    /// Control effort (rad²/s).
    pub effort: Summary,
    /// RMSE of the position error outside the detection region (m).
    pub rmse_outside: Summary,
    /// Position error at the end (m).
    pub final_error: Summary,
    /// Mean position error over the last 2 s (m).
    pub last_2s: Summary,
    /// Runs that settled into the 0.5 % band.
    pub settled: usize,
    /// Settling time to the 0.5 % band over the runs that settled (s).
    pub settling: Option<Summary>,
    /// Runs with a collision.
    pub collisions: usize,
    /// The smallest clearance `d_ro − l` over all runs (m).
    pub min_clearance: f64,
    /// Mean slip errors `(i_L, i_R, δ)` against the nominal slip.
    pub slip_mean_abs: [f64; 3],
}

fn summary(ms: &[Metrics], f: fn(&Metrics) -> f64) -> Summary {
    Summary::of(&ms.iter().map(f).collect::<Vec<_>>())
}

impl Row {
    fn of(study: &'static str, arm: Arm, drive: Drive, sc: &Scenario, ms: &[Metrics]) -> Self {
        let l = sc
            .obstacles
            .iter()
            .map(|o| o.l)
            .fold(f64::INFINITY, f64::min);
        let settled: Vec<f64> = ms.iter().filter_map(|m| m.settling_time_fraction).collect();
        let mean = |f: fn(&Metrics) -> f64| summary(ms, f).mean;
        Self {
            study,
            arm,
            drive,
            runs: ms.len(),
            mean_step: summary(ms, |m| m.control.mean_abs_step),
            max_step: summary(ms, |m| m.control.max_abs_step),
            total_variation: summary(ms, |m| {
                m.control.command_left.total_variation + m.control.command_right.total_variation
            }),
            saturation: summary(ms, |m| m.saturation_fraction),
            effort: summary(ms, |m| m.control_effort),
            rmse_outside: summary(ms, |m| m.tracking_rmse_outside),
            final_error: summary(ms, |m| m.final_position_error),
            last_2s: summary(ms, |m| m.tracking_error_last_2s),
            settled: settled.len(),
            settling: (!settled.is_empty()).then(|| Summary::of(&settled)),
            collisions: ms.iter().filter(|m| m.collided).count(),
            min_clearance: ms
                .iter()
                .map(|m| m.min_distance)
                .fold(f64::INFINITY, f64::min)
                - l,
            slip_mean_abs: [
                mean(|m| m.i_l.vs_nominal.mean_abs),
                mean(|m| m.i_r.vs_nominal.mean_abs),
                mean(|m| m.delta.vs_nominal.mean_abs),
            ],
        }
    }
}

/// Seed-0 logs of every arm (ideal actuator), for the figures.
pub struct Traces {
    /// The study's scenario.
    pub scenario: Scenario,
    /// One log per arm, in [`Arm::ALL`] order.
    pub logs: Vec<(Arm, RunLog)>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Run every (arm, actuator) of `study` over `seeds` seeds with the AUKF.
///
/// # Errors
///
/// The first failing run.
pub fn compute(study: &'static str, seeds: usize) -> Result<(Vec<Row>, Traces), String> {
    let base = Scenario::builtin(study).map_err(err)?;
    let mut rows = Vec::new();
    for arm in Arm::ALL {
        for drive in Drive::ALL {
            let mut sc = arm.apply(&base);
            drive.apply(&mut sc);
            let mc = monte_carlo(&sc, Estimator::Aukf, 0, seeds, 0, &|| {}).map_err(err)?;
            rows.push(Row::of(study, arm, drive, &sc, &mc.runs));
        }
    }
    let logs = Arm::ALL
        .into_iter()
        .map(|arm| {
            Ok((
                arm,
                simulate(&arm.apply(&base), Estimator::Aukf, 0).map_err(err)?,
            ))
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok((
        rows,
        Traces {
            scenario: base,
            logs,
        },
    ))
}

/// What one target of the controller issue is checked on: a study's
/// row with a drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checked {
    /// The study.
    pub study: &'static str,
    /// The actuator.
    pub drive: Drive,
    /// What is checked.
    pub target: Target,
}

/// One target checked on one row; the evidence is the measured value.
pub type Check = Verdict<Checked, f64>;

/// The targets for the repaired default.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// MC mean of the larger wheel's mean |Δω| ≤ 1 rad/s per step.
    MeanStep,
    /// MC mean of the saturated fraction ≤ 2 %.
    Saturation,
    /// No collision in any run.
    NoCollision,
    /// MC mean of the last-2-s position error ≤ 1 cm.
    Last2s,
}

impl Target {
    /// Every target.
    pub const ALL: [Target; 4] = [
        Target::MeanStep,
        Target::Saturation,
        Target::NoCollision,
        Target::Last2s,
    ];

    /// The wording in the README.
    pub fn label(self) -> &'static str {
        match self {
            Target::MeanStep => "mean |Δω| ≤ 1 rad/s per step",
            Target::Saturation => "saturated in ≤ 2 % of steps",
            Target::NoCollision => "no collision in any run",
            Target::Last2s => "mean position error over the last 2 s ≤ 1 cm",
        }
    }

    /// The value of a row this target looks at, and whether it holds.
    pub fn check(self, r: &Row) -> (f64, bool) {
        match self {
            Target::MeanStep => (r.mean_step.mean, r.mean_step.mean <= 1.0),
            Target::Saturation => (r.saturation.mean, r.saturation.mean <= 0.02),
            Target::NoCollision => (r.collisions as f64, r.collisions == 0),
            Target::Last2s => (r.last_2s.mean, r.last_2s.mean <= 0.01),
        }
    }
}

/// The verdicts: every target on every row of the repaired default.
pub fn verdicts(rows: &[Row]) -> Vec<Check> {
    rows.iter()
        .filter(|r| r.arm == Arm::FeedForward)
        .flat_map(|r| {
            Target::ALL.into_iter().map(move |target| {
                let (value, holds) = target.check(r);
                let (study, drive) = (r.study, r.drive);
                Check::new(
                    Checked {
                        study,
                        drive,
                        target,
                    },
                    holds,
                    value,
                )
            })
        })
        .collect()
}

fn settling_text(r: &Row) -> String {
    match &r.settling {
        Some(s) => format!("{:.2} ({} of {})", s.mean, r.settled, r.runs),
        None => format!("never (0 of {})", r.runs),
    }
}

/// The controller section of `docs/results/README.md`.
pub fn markdown(rows: &[Row], checks: &[Check], seeds: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Control quality: printed law, repaired law, Kanayama\n"
    );
    let _ = writeln!(
        s,
        "The same {seeds} seeds with the AUKF, each controller with the ideal actuator, with a realistic one ({}) and with a \
         sluggish one ({}); both ours, the paper gives none. The controller knows the actuator's acceleration limit (it \
         limits its own commands to it, as it does to ω_max) and its lag: the safety filter (on, the default) predicts \
         with both, and the repaired law's gains and the reference's clock are scheduled to them (R29; every law with \
         and without the filter on four drives: [`safety/README.md`](safety/README.md)). Smoothness is of the wheel *commands*: the larger wheel's mean and max |ω(k+1) − ω(k)| per \
         20 ms step and the total variation of both; the errors are of the true position (estimation error included). \
         Settling is to the 0.5 % band of the initial error (`settle_fraction`), counted outside the detection region; \
         the paper's figures are from its experiments (section 5.2) and are shown for comparison only. All values are \
         MC means; the derivation of the repaired law is R23 in [`docs/reproduction.md`](../reproduction.md). \
         CSV: [`controllers.csv`](controllers.csv); paths, wheel commands and errors of seed 0: [`controllers/`](controllers/).\n",
        Drive::Realistic.label(),
        Drive::Sluggish.label()
    );
    let _ = writeln!(
        s,
        "| study | controller | actuator | mean \\|Δω\\| (rad/s/step) | max \\|Δω\\| | total variation (rad/s) | saturated steps | effort (rad²/s) | RMSE outside detection (m) | final error (m) | last 2 s (m) | settling to 0.5 % (s, runs) | paper's settling (s) | collisions | min clearance d − l (m) | slip mean \\|err\\| i_L / i_R / δ |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in rows {
        let paper =
            crate::paper::paper_settling(r.study).map_or("—".to_string(), |t| format!("{t}"));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3} | {:.2} | {:.0} | {:.1} % | {:.0} | {:.4} | {:.4} | {:.4} | {} | {paper} | {} of {} | {:.3} | {:.4} / {:.4} / {:.4} |",
            r.study,
            r.arm.label(),
            r.drive.label(),
            r.mean_step.mean,
            r.max_step.mean,
            r.total_variation.mean,
            100.0 * r.saturation.mean,
            r.effort.mean,
            r.rmse_outside.mean,
            r.final_error.mean,
            r.last_2s.mean,
            settling_text(r),
            r.collisions,
            r.runs,
            r.min_clearance,
            r.slip_mean_abs[0],
            r.slip_mean_abs[1],
            r.slip_mean_abs[2],
        );
    }
    s + &targets_markdown(checks)
}

/// The targets' table and count.
fn targets_markdown(checks: &[Check]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nTargets for the repaired default (every actuator; its gains are scheduled to the sluggish one, R29):\n"
    );
    let _ = writeln!(s, "| study | actuator | target | value | holds |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in checks {
        let (k, v) = (&c.claim, c.evidence);
        let value = match k.target {
            Target::MeanStep => format!("{v:.3} rad/s"),
            Target::Saturation => format!("{:.2} %", 100.0 * v),
            Target::NoCollision => format!("{v} collisions"),
            Target::Last2s => format!("{:.2} cm", 100.0 * v),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {value} | {} |",
            k.study,
            k.drive.label(),
            k.target.label().replace('|', "\\|"),
            if c.holds { "yes" } else { "**no**" }
        );
    }
    let held = held(checks);
    let _ = writeln!(s, "\n{held} of {} target checks hold.\n", checks.len());
    s
}

/// `docs/results/controllers.csv`.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "study,controller,actuator,runs,mean_abs_step,max_abs_step,total_variation,saturation_fraction,control_effort,rmse_outside,final_error,error_last_2s,settled_runs,settling_time_mean,collisions,min_clearance,i_l_mean_abs,i_r_mean_abs,delta_mean_abs\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{:?},{:?},{},{:.6},{:.6},{:.3},{:.6},{:.3},{:.6},{:.6},{:.6},{},{},{},{:.6},{:.6},{:.6},{:.6}",
            r.study,
            r.arm,
            r.drive,
            r.runs,
            r.mean_step.mean,
            r.max_step.mean,
            r.total_variation.mean,
            r.saturation.mean,
            r.effort.mean,
            r.rmse_outside.mean,
            r.final_error.mean,
            r.last_2s.mean,
            r.settled,
            r.settling
                .map_or(String::new(), |x| format!("{:.4}", x.mean)),
            r.collisions,
            r.min_clearance,
            r.slip_mean_abs[0],
            r.slip_mean_abs[1],
            r.slip_mean_abs[2],
        );
    }
    s
}

/// An arm's colour in the figures.
fn arm_color(arm: Arm) -> plotters::style::RGBColor {
    match arm {
        Arm::Printed => palette::FAIL,
        Arm::FeedForward => palette::AUKF,
        Arm::FeedForwardPaperGains => palette::FAIL2,
        Arm::Kanayama => palette::UKF,
    }
}

/// Paths: the default solid and first, the others dashed over it, so that
/// where they coincide both show; then the reference. `logs` has the
/// default last.
fn paths(logs: &[&(Arm, RunLog)], sc: &Scenario) -> Vec<Series> {
    let mut paths: Vec<Series> = logs
        .iter()
        .rev()
        .map(|(arm, log)| Series {
            label: arm.label().into(),
            points: log.rows.iter().map(|r| (r.x, r.y)).collect(),
            color: arm_color(*arm),
            dashed: *arm != Arm::FeedForward,
        })
        .collect();
    if let Some((_, log)) = logs.first() {
        let reference = sc.timed_reference();
        paths.push(Series {
            label: "reference".into(),
            points: log
                .rows
                .iter()
                .map(|r| {
                    let p = reference.sample(r.t);
                    (p.x, p.y)
                })
                .collect(),
            color: palette::TRUTH,
            dashed: true,
        });
    }
    paths
}

/// Seed-0 paths, wheel commands and tracking errors of every arm.
pub fn draw(dir: &Path, figure: &str, fig_dir: &str, t: &Traces) -> Result<(), String> {
    // The default is drawn last, on top.
    let mut logs: Vec<&(Arm, RunLog)> = t.logs.iter().collect();
    logs.sort_by_key(|(arm, _)| *arm == Arm::FeedForward);
    let series = |f: fn(&wmr_scenario::LogRow) -> f64| -> Vec<Series> {
        logs.iter()
            .map(|(arm, log)| (arm, log, arm_color(*arm)))
            .map(|(arm, log, color)| Series {
                label: arm.label().into(),
                points: log.rows.iter().map(|r| (r.t, f(r))).collect(),
                color,
                dashed: false,
            })
            .collect()
    };
    let paths = paths(&logs, &t.scenario);
    chart(
        &dir.join(format!("{fig_dir}_trajectories")),
        &format!("{figure}: paths by controller (seed 0, AUKF)"),
        "x (m)",
        "y (m)",
        &paths,
        &[],
        &t.scenario.obstacles,
        true,
    )
    .map_err(err)?;
    chart(
        &dir.join(format!("{fig_dir}_omega_l")),
        &format!("{figure}: left wheel command by controller (seed 0, AUKF)"),
        "t (s)",
        "omega_L command (rad/s)",
        &series(|r| r.cmd_omega_l),
        &[],
        &[],
        false,
    )
    .map_err(err)?;
    // A log axis: the laws differ by millimetres once they track, beside a
    // metres-high detour.
    log_chart(
        &dir.join(format!("{fig_dir}_tracking_error")),
        &format!("{figure}: position error by controller (seed 0, AUKF; log axis)"),
        ("t (s)", "|(e1, e2)| (m)"),
        &series(|r| r.e1.hypot(r.e2)),
        &[HLine {
            label: "1 cm".into(),
            y: 0.01,
            color: palette::TRUTH,
        }],
    )
    .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(mean: f64) -> Summary {
        Summary::of(&[mean, mean])
    }

    fn row(arm: Arm, step: f64, sat: f64, collisions: usize, last: f64) -> Row {
        Row {
            study: "paper-line",
            arm,
            drive: Drive::Ideal,
            runs: 2,
            mean_step: s(step),
            max_step: s(step),
            total_variation: s(0.0),
            saturation: s(sat),
            effort: s(0.0),
            rmse_outside: s(0.0),
            final_error: s(0.0),
            last_2s: s(last),
            settled: 0,
            settling: None,
            collisions,
            min_clearance: 1.0,
            slip_mean_abs: [0.0; 3],
        }
    }

    #[test]
    fn verdicts_apply_each_target_to_the_default_only() {
        let rows = [
            row(Arm::Printed, 18.0, 0.5, 0, 0.045),
            row(Arm::FeedForward, 0.7, 0.0, 0, 0.012),
        ];
        let v = verdicts(&rows);
        assert_eq!(v.len(), Target::ALL.len());
        let holds = |t: Target| v.iter().find(|c| c.claim.target == t).unwrap().holds;
        assert!(holds(Target::MeanStep) && holds(Target::Saturation) && holds(Target::NoCollision));
        assert!(!holds(Target::Last2s), "1.2 cm > 1 cm");
        let bad = verdicts(&[row(Arm::FeedForward, 1.01, 0.021, 1, 0.01)]);
        assert!(bad.iter().filter(|c| !c.holds).count() == 3, "{bad:?}");
        assert!(
            bad.iter()
                .find(|c| c.claim.target == Target::Last2s)
                .unwrap()
                .holds,
            "the limits are inclusive"
        );
    }

    #[test]
    fn the_arms_set_what_they_say() {
        let sc = Scenario::builtin("paper-line").unwrap();
        let p = Arm::Printed.apply(&sc).controller_config();
        assert_eq!((p.law, p.gains), (Law::Printed, Gains::PAPER));
        let d = Arm::FeedForward.apply(&sc).controller_config();
        assert_eq!(
            d,
            sc.controller_config(),
            "the default arm is the scenario as shipped"
        );
        assert_eq!(d.law, Law::FeedForward);
        let f = Arm::FeedForwardPaperGains.apply(&sc).controller_config();
        assert_eq!((f.gains, f.feedback_limit), (Gains::PAPER, None));
        assert_eq!(
            Arm::Kanayama.apply(&sc).controller_config().law,
            Law::Kanayama
        );
    }
}
