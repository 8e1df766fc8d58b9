//! The MuJoCo studies' tables and verdicts (typed, tested on their own;
//! the formatting is separate).

use crate::physics::data::{ARMS, Run, STUDIES};
use crate::verdict::Verdict;

/// One cell of the table: a study and an arm over its seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub study: &'static str,
    pub arm: &'static str,
    pub runs: usize,
    pub collisions: usize,
    pub min_clearance: f64,
    /// Mean, standard deviation and maximum of the final position error.
    pub final_error: (f64, f64, f64),
    /// Seeds whose final error is within 2 cm.
    pub within_2cm: usize,
    pub last_error: f64,
    pub pose_rmse: f64,
    /// Slip RMSE against the physics truth: i_L, i_R, δ.
    pub slip_rmse: [f64; 3],
    /// The physics' slip itself, RMS (i_L, i_R, δ pooled).
    pub slip_rms: f64,
    pub nees_in: f64,
    pub nis_in: f64,
    pub torque_saturated: f64,
    pub smoothness: f64,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn sd(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0).max(1.0)).sqrt()
}

/// The cell of `study` and `arm` (none without runs).
pub fn cell(runs: &[Run], study: &'static str, arm: &'static str) -> Option<Cell> {
    let rs: Vec<&Run> = runs
        .iter()
        .filter(|r| r.study == study && r.arm == arm)
        .collect();
    if rs.is_empty() {
        return None;
    }
    let col = |k: &str| -> Vec<f64> { rs.iter().map(|r| r.get(k)).collect() };
    let fin = col("final_error");
    Some(Cell {
        study,
        arm,
        runs: rs.len(),
        collisions: col("collided").iter().filter(|c| **c > 0.5).count(),
        min_clearance: col("min_clearance")
            .into_iter()
            .fold(f64::INFINITY, f64::min),
        final_error: (
            mean(&fin),
            sd(&fin),
            fin.iter().copied().fold(0.0, f64::max),
        ),
        within_2cm: fin.iter().filter(|e| **e <= 0.02).count(),
        last_error: mean(&col("last_error")),
        pose_rmse: mean(&col("pose_rmse")),
        slip_rmse: [
            mean(&col("i_l_rmse")),
            mean(&col("i_r_rmse")),
            mean(&col("delta_rmse")),
        ],
        slip_rms: mean(&col("slip_rms")),
        nees_in: mean(&col("nees_in")),
        nis_in: mean(&col("nis_in")),
        torque_saturated: mean(&col("torque_saturated")),
        smoothness: mean(&col("smoothness")),
    })
}

/// Every cell, study by study.
pub fn cells(runs: &[Run]) -> Vec<Cell> {
    let pairs = STUDIES
        .iter()
        .flat_map(|s| ARMS.iter().map(move |a| (*s, *a)));
    pairs.filter_map(|(s, a)| cell(runs, s, a)).collect()
}

/// What the issue asks the MuJoCo studies to show.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Claim {
    /// No collision (d < l) in any run of the default controller.
    NoCollision,
    /// The default's final position error ≤ 2 cm in every seed of
    /// `paper-line` and `paper-circle`.
    FinalError2cm,
    /// Where the physics' slip is present (its RMS under the slip-blind UKF
    /// above [`SLIP_PRESENT`]), the AUKF's mean pose RMSE is below the
    /// slip-blind UKF's.
    SlipAwarePays,
    /// With the drive known to the controller, motors and ice (the safety
    /// filter's model, R29), no run of any study collides.
    SafeOnKnownDrive,
}

impl Claim {
    /// The claim in words.
    pub fn text(self) -> &'static str {
        match self {
            Claim::NoCollision => {
                "no collision in any run of the default controller (repaired law, each filter)"
            }
            Claim::FinalError2cm => {
                "the default's (AUKF) final position error ≤ 2 cm in every seed of paper-line and paper-circle"
            }
            Claim::SlipAwarePays => {
                "where the plant slips under the slip-blind loop (its physics slip RMS above 0.05), the AUKF's mean pose RMSE is below the slip-blind UKF's"
            }
            Claim::SafeOnKnownDrive => {
                "with the drive known to the safety filter (the motors and μ = 0.2's grip), no collision in any run"
            }
        }
    }
}

/// The physics' slip RMS above which slip counts as present in a study.
pub const SLIP_PRESENT: f64 = 0.05;

/// Whether slip is present in `study` (the slip-blind UKF's runs), and
/// whether the AUKF's mean pose RMSE is below the slip-blind UKF's there.
pub fn pays(runs: &[Run], study: &'static str) -> (bool, bool) {
    let (Some(a), Some(b)) = (
        cell(runs, study, "aukf"),
        cell(runs, study, "slip-blind ukf"),
    ) else {
        return (false, false);
    };
    (b.slip_rms > SLIP_PRESENT, a.pose_rmse < b.pose_rmse)
}

/// Seeds of `study` where the AUKF's pose RMSE is below the slip-blind
/// UKF's, and the seeds compared.
pub fn wins(runs: &[Run], study: &str) -> (usize, usize) {
    let of = |arm: &str| -> Vec<(u64, f64)> {
        let rs = runs.iter().filter(|r| r.study == study && r.arm == arm);
        rs.map(|r| (r.seed, r.get("pose_rmse"))).collect()
    };
    let blind = of("slip-blind ukf");
    let pairs: Vec<(f64, f64)> = of("aukf")
        .into_iter()
        .filter_map(|(s, a)| blind.iter().find(|(t, _)| *t == s).map(|(_, b)| (a, *b)))
        .collect();
    (pairs.iter().filter(|(a, b)| a < b).count(), pairs.len())
}

/// The verdicts.
pub fn verdicts(runs: &[Run]) -> Vec<Verdict<Claim>> {
    let default = ["aukf", "ukf", "slip-blind ukf"];
    let collided = runs
        .iter()
        .any(|r| default.contains(&r.arm.as_str()) && r.get("collided") > 0.5);
    let paper = runs
        .iter()
        .filter(|r| r.arm == "aukf" && (r.study == "paper-line" || r.study == "paper-circle"));
    let mut paper = paper.peekable();
    let within = paper.peek().is_some() && paper.all(|r| r.get("final_error") <= 0.02);
    let pays = STUDIES.iter().all(|s| {
        let (present, better) = pays(runs, s);
        !present || better
    });
    let on_ice = runs
        .iter()
        .filter(|r| r.arm == "aukf, drive known: motors on ice");
    let mut on_ice = on_ice.peekable();
    let safe = on_ice.peek().is_some() && on_ice.all(|r| r.get("collided") < 0.5);
    vec![
        Verdict::new(Claim::NoCollision, !collided, ()),
        Verdict::new(Claim::FinalError2cm, within, ()),
        Verdict::new(Claim::SlipAwarePays, pays, ()),
        Verdict::new(Claim::SafeOnKnownDrive, safe, ()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn run(study: &str, arm: &str, seed: u64, vals: &[(&str, f64)]) -> Run {
        let values: BTreeMap<String, f64> = vals.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        Run {
            study: study.into(),
            arm: arm.into(),
            seed,
            values,
            wall: 0.1,
        }
    }

    #[test]
    fn the_verdicts_follow_the_numbers() {
        let ok = |s, a, seed, e, p| {
            let v = [
                ("collided", 0.0),
                ("final_error", e),
                ("pose_rmse", p),
                ("slip_rms", 0.1),
            ];
            run(s, a, seed, &v)
        };
        let mut runs = vec![
            ok("paper-line", "aukf", 0, 0.01, 0.01),
            ok("paper-line", "slip-blind ukf", 0, 0.01, 0.02),
            ok("paper-circle", "aukf", 0, 0.015, 0.01),
            ok("paper-circle", "slip-blind ukf", 0, 0.01, 0.02),
            ok("slip-rich", "aukf, drive known: motors on ice", 0, 1.0, 0.1),
        ];
        assert!(verdicts(&runs).iter().all(|v| v.holds));
        // One seed 3 cm off; the blind filter better on the circle; a
        // collision of the printed law does not count, one of the UKF does.
        runs[2].values.insert("final_error".into(), 0.03);
        runs[3].values.insert("pose_rmse".into(), 0.005);
        runs.push(run(
            "paper-line",
            "aukf, printed law",
            0,
            &[("collided", 1.0)],
        ));
        let v = verdicts(&runs);
        assert_eq!(
            v.iter().map(|v| v.holds).collect::<Vec<_>>(),
            [true, false, false, true]
        );
        // A collision with the drive known fails the filter's claim, and
        // without such runs it is not claimed.
        let mut ice = runs.clone();
        ice[4].values.insert("collided".into(), 1.0);
        assert!(!verdicts(&ice)[3].holds);
        let none: Vec<Run> = runs
            .iter()
            .filter(|r| !r.arm.contains("ice"))
            .cloned()
            .collect();
        assert!(!verdicts(&none)[3].holds);
        runs.push(run("slip-rich", "ukf", 0, &[("collided", 1.0)]));
        assert!(!verdicts(&runs)[0].holds);
        assert_eq!(wins(&runs, "paper-line"), (1, 1));
        assert_eq!(pays(&runs, "paper-circle"), (true, false));
        // Without slip to estimate, the blind filter winning does not count.
        runs[3].values.insert("slip_rms".into(), 0.01);
        assert!(verdicts(&runs)[2].holds);
        let c = cell(&runs, "paper-circle", "aukf").unwrap();
        assert_eq!(runs[4].arm, "aukf, drive known: motors on ice");
        assert_eq!((c.runs, c.within_2cm, c.final_error.2), (1, 0, 0.03));
    }
}
