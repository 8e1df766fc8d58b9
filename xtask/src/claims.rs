//! The three claims of section 5.1, decided from typed data: no
//! collision, tracking errors that converge (as a bounded error), and the
//! AUKF beating the UKF on every entry of Tables 1–2. `reproduce` formats
//! them into `docs/results/README.md`.

use wmr_scenario::Summary;

use crate::verdict::Verdict;

/// The filters the claims are judged on (the other arms are shown, not
/// judged).
pub const JUDGED: [&str; 2] = ["UKF", "AUKF"];

/// The bound the tracking error must end within (m).
pub const FINAL_ERROR_BOUND: f64 = 0.1;

/// A claim of section 5.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Claim {
    /// Claim 1: no collision, in every run.
    NoCollision,
    /// Claim 2: the tracking errors converge outside the detection region
    /// (judged as a bounded error).
    BoundedTracking,
    /// Claim 3: the AUKF beats the UKF on every max and mean entry.
    AukfBeatsUkf,
}

/// One Monte-Carlo arm's outcome, as the claims read it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmOutcome<'a> {
    /// The arm's filter label.
    pub label: &'a str,
    /// Its runs.
    pub runs: usize,
    /// Runs with a collision.
    pub collisions: usize,
    /// The Monte-Carlo mean of the final position error (m).
    pub final_error: f64,
    /// Runs that settled to the 0.1 m band.
    pub settled: usize,
}

fn judged(a: &ArmOutcome<'_>) -> bool {
    JUDGED.contains(&a.label)
}

/// Claim 1: no judged arm has a collision.
pub fn no_collision(arms: &[ArmOutcome<'_>]) -> Verdict<Claim> {
    let holds = arms.iter().filter(|a| judged(a)).all(|a| a.collisions == 0);
    Verdict::new(Claim::NoCollision, holds, ())
}

/// Claim 2: every judged arm ends within [`FINAL_ERROR_BOUND`] on average
/// and every one of its runs settles to the 0.1 m band.
pub fn bounded_tracking(arms: &[ArmOutcome<'_>]) -> Verdict<Claim> {
    let holds = arms
        .iter()
        .filter(|a| judged(a))
        .all(|a| a.final_error < FINAL_ERROR_BOUND && a.settled == a.runs);
    Verdict::new(Claim::BoundedTracking, holds, ())
}

/// One entry of Tables 1–2 (a parameter's max or mean) over the Monte
/// Carlo, for both filters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    /// The UKF's.
    pub ukf: Summary,
    /// The AUKF's.
    pub aukf: Summary,
}

impl Entry {
    /// Whether the AUKF's mean is smaller.
    pub fn aukf_smaller(&self) -> bool {
        self.aukf.mean < self.ukf.mean
    }

    /// Whether the two 95 % confidence intervals do not overlap.
    pub fn separate(&self) -> bool {
        (self.aukf.mean - self.ukf.mean).abs() > self.aukf.ci95 + self.ukf.ci95
    }
}

/// How many entries the AUKF wins, of how many.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wins {
    /// Entries where the AUKF is smaller.
    pub wins: usize,
    /// Entries compared.
    pub total: usize,
}

/// Claim 3: the AUKF is smaller on every entry.
pub fn aukf_beats_ukf(entries: &[Entry]) -> Verdict<Claim, Wins> {
    let wins = entries.iter().filter(|e| e.aukf_smaller()).count();
    let total = entries.len();
    Verdict::new(Claim::AukfBeatsUkf, wins == total, Wins { wins, total })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm(label: &str, collisions: usize, final_error: f64, settled: usize) -> ArmOutcome<'_> {
        ArmOutcome {
            label,
            runs: 10,
            collisions,
            final_error,
            settled,
        }
    }

    #[test]
    fn only_the_judged_filters_decide_the_collision_claim() {
        let ok = [arm("UKF", 0, 0.01, 10), arm("AUKF", 0, 0.01, 10)];
        assert!(no_collision(&ok).holds);
        // The printed AUKF's collisions are shown, not judged.
        let shown = [ok[0], ok[1], arm("AUKF as printed", 3, 2.0, 0)];
        assert!(no_collision(&shown).holds);
        assert!(bounded_tracking(&shown).holds);
        let hit = [arm("UKF", 0, 0.01, 10), arm("AUKF", 1, 0.01, 10)];
        assert!(!no_collision(&hit).holds);
    }

    #[test]
    fn tracking_needs_the_bound_and_every_run_settled() {
        assert!(!bounded_tracking(&[arm("AUKF", 0, FINAL_ERROR_BOUND, 10)]).holds);
        assert!(bounded_tracking(&[arm("AUKF", 0, 0.099, 10)]).holds);
        assert!(!bounded_tracking(&[arm("UKF", 0, 0.01, 9)]).holds);
    }

    fn s(mean: f64, ci95: f64) -> Summary {
        Summary {
            n: 10,
            mean,
            std: 0.0,
            ci95,
            min: mean,
            max: mean,
        }
    }

    #[test]
    fn the_aukf_must_win_every_entry() {
        let win = Entry {
            ukf: s(0.2, 0.01),
            aukf: s(0.1, 0.01),
        };
        let close = Entry {
            ukf: s(0.2, 0.06),
            aukf: s(0.1, 0.05),
        };
        let loss = Entry {
            ukf: s(0.1, 0.01),
            aukf: s(0.2, 0.01),
        };
        assert!(win.aukf_smaller() && win.separate());
        assert!(close.aukf_smaller() && !close.separate());
        let v = aukf_beats_ukf(&[win, close]);
        assert!(v.holds);
        assert_eq!(v.evidence, Wins { wins: 2, total: 2 });
        let v = aukf_beats_ukf(&[win, loss]);
        assert!(!v.holds);
        assert_eq!(v.evidence, Wins { wins: 1, total: 2 });
    }
}
