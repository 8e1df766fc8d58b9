//! `cargo xtask safety [--seeds N] [--check]` (and part of `cargo xtask
//! reproduce`, which checks it too): every law with and without
//! the safety filter (R29), on four drives from ideal to weak, on both
//! paper studies and both experiments, over the same seeds, with the AUKF.
//! It writes `docs/results/safety/`: `safety.csv` (one row per study, law,
//! drive and filter setting) and `README.md` (the table and the typed
//! verdicts of the safety issue's targets). `--check` recomputes and fails
//! on any difference.
//!
//! The computation gives typed rows and verdicts; [`markdown`] and [`csv()`]
//! only format them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use wmr_scenario::output::write_atomic;
use wmr_scenario::{Estimator, Metrics, Scenario, monte_carlo};
use wmr_slip::Actuator;

use crate::controllers::Arm;
use crate::paths::project_root;
use crate::verdict::{Verdict, held};

/// `cargo xtask safety` flags.
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct Args {
    /// Seeds per row (default 100).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: Option<u64>,
    /// Recompute and fail if the committed docs/results/safety differ.
    #[arg(long)]
    pub check: bool,
}

/// The studies: both paper studies and both experiments.
pub const STUDIES: [&str; 4] = ["paper-line", "paper-circle", "exp-line", "exp-circle"];

/// The drive of a row (ours; the paper gives none).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drive {
    /// The wheels follow the command at once.
    Ideal,
    /// 50 ms lag, 100 rad/s² (12.5 m/s² at the rim).
    Realistic,
    /// 50 ms lag, 40 rad/s² (5 m/s²).
    Sluggish,
    /// 100 ms lag, 20 rad/s² (2.5 m/s²).
    Weak,
}

impl Drive {
    /// Every drive, in table order.
    pub const ALL: [Drive; 4] = [Drive::Ideal, Drive::Realistic, Drive::Sluggish, Drive::Weak];

    /// The actuator.
    pub fn actuator(self) -> Actuator {
        let (time_constant, accel_limit) = match self {
            Drive::Ideal => return Actuator::IDEAL,
            Drive::Realistic => (0.05, 100.0),
            Drive::Sluggish => (0.05, 40.0),
            Drive::Weak => (0.1, 20.0),
        };
        Actuator {
            time_constant,
            accel_limit: Some(accel_limit),
        }
    }

    /// The table label.
    pub fn label(self) -> &'static str {
        match self {
            Drive::Ideal => "ideal",
            Drive::Realistic => "50 ms, 100 rad/s²",
            Drive::Sluggish => "50 ms, 40 rad/s²",
            Drive::Weak => "100 ms, 20 rad/s²",
        }
    }
}

/// The Monte-Carlo results of one (study, law, drive, filter).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The built-in study.
    pub study: &'static str,
    /// The law.
    pub arm: Arm,
    /// The drive.
    pub drive: Drive,
    /// Whether the safety filter ran.
    pub filter: bool,
    /// Runs.
    pub runs: usize,
    /// Runs with a collision (`d < l` on the true pose).
    pub collisions: usize,
    /// The least `d − l` of the true pose over every step of every run (m).
    pub min_clearance: f64,
    /// Mean final position error (m).
    pub final_error: f64,
    /// The largest final position error (m).
    pub worst_final: f64,
    /// Mean position error over the last 2 s (m).
    pub last_2s: f64,
    /// Mean fraction of steps with a saturated wheel.
    pub saturation: f64,
    /// Mean of the larger wheel's mean |Δω| (rad/s per step).
    pub mean_step: f64,
    /// Runs that reached the reference: within 0.1 m (`settle_abs`) for
    /// the rest of the run outside the detection regions.
    pub reached: usize,
}

impl Row {
    fn of(key: (&'static str, Arm, Drive, bool), sc: &Scenario, ms: &[Metrics]) -> Self {
        let l = sc
            .obstacles
            .iter()
            .map(|o| o.l)
            .fold(f64::INFINITY, f64::min);
        let n = ms.len().max(1) as f64;
        let mean = |f: fn(&Metrics) -> f64| ms.iter().map(f).sum::<f64>() / n;
        let (study, arm, drive, filter) = key;
        Self {
            study,
            arm,
            drive,
            filter,
            runs: ms.len(),
            collisions: ms.iter().filter(|m| m.collided).count(),
            min_clearance: ms
                .iter()
                .map(|m| m.min_distance)
                .fold(f64::INFINITY, f64::min)
                - l,
            final_error: mean(|m| m.final_position_error),
            worst_final: ms
                .iter()
                .map(|m| m.final_position_error)
                .fold(0.0, f64::max),
            last_2s: mean(|m| m.tracking_error_last_2s),
            saturation: mean(|m| m.saturation_fraction),
            mean_step: mean(|m| m.control.mean_abs_step),
            reached: ms.iter().filter(|m| m.settling_time_abs.is_some()).count(),
        }
    }
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Every row of `study` over `seeds` seeds.
///
/// # Errors
///
/// The first failing run.
pub fn compute(study: &'static str, seeds: usize) -> Result<Vec<Row>, String> {
    let base = Scenario::builtin(study).map_err(err)?;
    let mut rows = Vec::new();
    for arm in Arm::ALL {
        for drive in Drive::ALL {
            for filter in [true, false] {
                let mut sc = arm.apply(&base);
                sc.actuator = drive.actuator();
                sc.controller.safety.enabled = filter;
                let mc = monte_carlo(&sc, Estimator::Aukf, 0, seeds, 0, &|| {}).map_err(err)?;
                rows.push(Row::of((study, arm, drive, filter), &sc, &mc.runs));
            }
        }
    }
    Ok(rows)
}

/// A target of the safety issue.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// With the filter: no collision, and `d − l ≥ 0` in every step.
    Safe,
    /// The default on the sluggish drive: final error ≤ 2 cm.
    SluggishFinal,
    /// The default on the sluggish drive: saturated in ≤ 5 % of steps.
    SluggishSaturation,
    /// The default on the sluggish drive: mean |Δω| ≤ 1 rad/s per step.
    SluggishSmooth,
    /// The default on the weak drive: no collision, and every run reaches
    /// the reference within 0.1 m (and stays there outside the detection
    /// regions).
    WeakReached,
    /// The default, ideal and realistic drive, paper studies: last 2 s ≤ 1 cm.
    Last2s,
}

impl Target {
    /// Every target, in README order.
    pub const ALL: [Target; 6] = [
        Target::Safe,
        Target::SluggishFinal,
        Target::SluggishSaturation,
        Target::SluggishSmooth,
        Target::WeakReached,
        Target::Last2s,
    ];

    /// The wording in the README.
    pub fn label(self) -> &'static str {
        match self {
            Target::Safe => "with the filter: no collision, d − l ≥ 0 in every step",
            Target::SluggishFinal => "default, 50 ms / 40 rad/s²: final error ≤ 2 cm",
            Target::SluggishSaturation => "default, 50 ms / 40 rad/s²: saturated in ≤ 5 % of steps",
            Target::SluggishSmooth => "default, 50 ms / 40 rad/s²: mean |Δω| ≤ 1 rad/s per step",
            Target::WeakReached => {
                "default, 100 ms / 20 rad/s²: no collision, every run reaches the reference within 0.1 m"
            }
            Target::Last2s => "default: mean error over the last 2 s ≤ 1 cm",
        }
    }

    /// The value of `r` this target reads and whether it holds, or `None`
    /// when the target does not apply to `r`.
    pub fn check(self, r: &Row) -> Option<(f64, bool)> {
        let default = r.arm == Arm::FeedForward && r.filter;
        let paper = r.study.starts_with("paper");
        Some(match self {
            Target::Safe if r.filter => {
                (r.min_clearance, r.collisions == 0 && r.min_clearance >= 0.0)
            }
            Target::SluggishFinal if default && r.drive == Drive::Sluggish => {
                (r.final_error, r.final_error <= 0.02)
            }
            Target::SluggishSaturation if default && r.drive == Drive::Sluggish => {
                (r.saturation, r.saturation <= 0.05)
            }
            Target::SluggishSmooth if default && r.drive == Drive::Sluggish => {
                (r.mean_step, r.mean_step <= 1.0)
            }
            Target::WeakReached if default && r.drive == Drive::Weak => {
                let all = r.reached == r.runs;
                (r.reached as f64, r.collisions == 0 && all)
            }
            Target::Last2s
                if default && paper && matches!(r.drive, Drive::Ideal | Drive::Realistic) =>
            {
                (r.last_2s, r.last_2s <= 0.01)
            }
            _ => return None,
        })
    }
}

/// What a verdict is about: the row's key and the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checked {
    /// The study.
    pub study: &'static str,
    /// The law.
    pub arm: Arm,
    /// The drive.
    pub drive: Drive,
    /// The target.
    pub target: Target,
}

/// One target on one row; the evidence is the value read.
pub type Check = Verdict<Checked, f64>;

/// Every target on every row it applies to.
pub fn verdicts(rows: &[Row]) -> Vec<Check> {
    let mut out = Vec::new();
    for r in rows {
        for target in Target::ALL {
            if let Some((value, holds)) = target.check(r) {
                let key = Checked {
                    study: r.study,
                    arm: r.arm,
                    drive: r.drive,
                    target,
                };
                out.push(Check::new(key, holds, value));
            }
        }
    }
    out
}

/// `docs/results/safety/README.md`.
pub fn markdown(rows: &[Row], checks: &[Check], seeds: usize) -> String {
    let mut s = String::from(include_str!("safety_header.md"));
    let _ = writeln!(
        s,
        "\n{seeds} seeds per row, AUKF. CSV: [`safety.csv`](safety.csv).\n"
    );
    let _ = writeln!(
        s,
        "| study | law | drive | filter | collisions | min d − l (m) | final error (m) | worst final (m) | last 2 s (m) | reached 0.1 m | saturated | mean \\|Δω\\| (rad/s/step) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} of {} | {:.3} | {:.4} | {:.3} | {:.4} | {} of {} | {:.1} % | {:.3} |",
            r.study,
            r.arm.label(),
            r.drive.label(),
            if r.filter { "on" } else { "off" },
            r.collisions,
            r.runs,
            r.min_clearance,
            r.final_error,
            r.worst_final,
            r.last_2s,
            r.reached,
            r.runs,
            100.0 * r.saturation,
            r.mean_step
        );
    }
    s + &targets_markdown(checks)
}

/// The verdicts: the failing ones listed, every target counted.
fn targets_markdown(checks: &[Check]) -> String {
    let mut s = String::from(
        "\n## Targets\n\n| target | rows | hold | failing rows (value) |\n|---|---|---|---|\n",
    );
    for t in Target::ALL {
        let of: Vec<&Check> = checks.iter().filter(|c| c.claim.target == t).collect();
        if of.is_empty() {
            continue;
        }
        let failing: Vec<String> = of
            .iter()
            .filter(|c| !c.holds)
            .map(|c| {
                format!(
                    "{} / {} / {} ({:.4})",
                    c.claim.study,
                    c.claim.arm.label(),
                    c.claim.drive.label(),
                    c.evidence
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            t.label().replace('|', "\\|"),
            of.len(),
            of.iter().filter(|c| c.holds).count(),
            if failing.is_empty() {
                "—".to_string()
            } else {
                failing.join("; ")
            }
        );
    }
    let _ = writeln!(
        s,
        "\n{} of {} target checks hold.",
        held(checks),
        checks.len()
    );
    s
}

/// `docs/results/safety/safety.csv`.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "study,law,drive,filter,runs,collisions,min_clearance,final_error,worst_final,error_last_2s,reached,saturation_fraction,mean_abs_step\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{:?},{:?},{},{},{},{:.6},{:.6},{:.6},{:.6},{},{:.6},{:.6}",
            r.study,
            r.arm,
            r.drive,
            r.filter,
            r.runs,
            r.collisions,
            r.min_clearance,
            r.final_error,
            r.worst_final,
            r.last_2s,
            r.reached,
            r.saturation,
            r.mean_step
        );
    }
    s
}

/// Every row of every study over `seeds` seeds.
///
/// # Errors
///
/// The first failing run.
pub fn compute_all(seeds: usize) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for study in STUDIES {
        rows.extend(compute(study, seeds)?);
    }
    Ok(rows)
}

/// The files under `dir` (`<results>/safety`).
pub fn files(dir: &Path, rows: &[Row], seeds: usize) -> Vec<(PathBuf, String)> {
    let checks = verdicts(rows);
    vec![
        (dir.join("README.md"), markdown(rows, &checks, seeds)),
        (dir.join("safety.csv"), csv(rows)),
    ]
}

pub fn run(args: &Args) -> Result<(), String> {
    let seeds = args.seeds.unwrap_or(100) as usize;
    let start = std::time::Instant::now();
    let rows = compute_all(seeds)?;
    let checks = verdicts(&rows);
    let dir = project_root().join("docs/results/safety");
    let files = files(&dir, &rows, seeds);
    let took = start.elapsed().as_secs_f64();
    if args.check {
        let stale = crate::paths::stale(&files);
        if !stale.is_empty() {
            return Err(format!(
                "stale (run `cargo xtask safety` and commit): {}",
                stale.join(", ")
            ));
        }
        println!("docs/results/safety is up to date ({seeds} seeds, {took:.1} s)");
        return Ok(());
    }
    for (path, text) in &files {
        write_atomic(path, text.as_bytes()).map_err(err)?;
    }
    println!(
        "wrote {} ({} rows, {seeds} seeds, {took:.1} s): {} of {} target checks hold",
        dir.display(),
        rows.len(),
        held(&checks),
        checks.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(arm: Arm, drive: Drive, filter: bool) -> Row {
        Row {
            study: "paper-line",
            arm,
            drive,
            filter,
            runs: 10,
            collisions: 0,
            min_clearance: 0.5,
            final_error: 0.01,
            worst_final: 0.05,
            last_2s: 0.008,
            saturation: 0.01,
            mean_step: 0.5,
            reached: 10,
        }
    }

    #[test]
    fn the_verdicts_read_the_rows_they_apply_to() {
        let mut collided = row(Arm::Kanayama, Drive::Weak, true);
        collided.collisions = 1;
        let unfiltered = row(Arm::Printed, Drive::Weak, false);
        let mut sluggish = row(Arm::FeedForward, Drive::Sluggish, true);
        sluggish.saturation = 0.06;
        let v = verdicts(&[collided, unfiltered, sluggish]);
        // The unfiltered row is judged by nothing; the collided one fails Safe.
        assert_eq!(v.iter().filter(|c| c.claim.arm == Arm::Printed).count(), 0);
        let safe: Vec<_> = v
            .iter()
            .filter(|c| c.claim.target == Target::Safe)
            .collect();
        assert_eq!(
            (
                safe.len(),
                held(
                    &v.iter()
                        .filter(|c| c.claim.target == Target::Safe)
                        .cloned()
                        .collect::<Vec<_>>()
                )
            ),
            (2, 1)
        );
        let sat = v
            .iter()
            .find(|c| c.claim.target == Target::SluggishSaturation)
            .unwrap();
        assert!(!sat.holds && sat.evidence == 0.06);
        assert!(
            v.iter()
                .filter(|c| c.claim.target == Target::SluggishFinal)
                .all(|c| c.holds)
        );
        // A negative clearance fails Safe even without a counted collision.
        let mut grazing = row(Arm::FeedForward, Drive::Ideal, true);
        grazing.min_clearance = -1e-6;
        assert!(!verdicts(&[grazing])[0].holds);
    }

    #[test]
    fn the_table_has_one_line_per_row_and_the_csv_a_header() {
        let rows = [
            row(Arm::FeedForward, Drive::Ideal, true),
            row(Arm::FeedForward, Drive::Ideal, false),
        ];
        let md = markdown(&rows, &verdicts(&rows), 10);
        assert_eq!(
            md.lines().filter(|l| l.starts_with("| paper-line")).count(),
            2
        );
        let csv = csv(&rows);
        assert_eq!(csv.lines().count(), 3);
        let columns = |l: &str| l.split(',').count();
        assert!(csv.lines().all(|l| columns(l) == 13), "{csv}");
    }
}
