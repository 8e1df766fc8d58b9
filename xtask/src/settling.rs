//! Claim (d) of section 5.2 read every defensible way (R25): settling
//! "to 0.5 % error bound" within 3.5 s (line) and 4.2 s (circle), with the
//! error measured on the true pose, the filter's estimate or the camera's
//! reading, against a band of the initial error, of the disturbance's
//! peak, or the absolute 0.1 m and 5 cm, each held for the scenario's
//! dwell (`metrics.settle_dwell`).
//!
//! The readings are typed data ([`ReadingRow`], [`verdicts`]); [`markdown`]
//! only formats them.

use std::fmt::Write as _;

use wmr_scenario::{BandKind, ErrorSource, Metrics, Summary};

use crate::verdict::{Verdict, held};

/// One reading over a Monte Carlo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadingRow {
    /// What the error is measured on.
    pub source: ErrorSource,
    /// What the band is.
    pub band_kind: BandKind,
    /// The band over the runs that have one (m).
    pub band: Option<Summary>,
    /// Runs.
    pub runs: usize,
    /// Runs that settled into the band and stayed for the dwell.
    pub settled: usize,
    /// Their settling times (s).
    pub time: Option<Summary>,
}

/// Every reading of `ms` (each run's [`Metrics::settling`], in its order).
pub fn summarise(ms: &[Metrics]) -> Vec<ReadingRow> {
    let Some(first) = ms.first() else {
        return Vec::new();
    };
    let of = |xs: Vec<f64>| (!xs.is_empty()).then(|| Summary::of(&xs));
    (0..first.settling.len())
        .map(|j| {
            let at = |m: &Metrics| m.settling[j];
            let times: Vec<f64> = ms.iter().filter_map(|m| at(m).time).collect();
            ReadingRow {
                source: at(first).source,
                band_kind: at(first).band_kind,
                band: of(ms.iter().filter_map(|m| at(m).band).collect()),
                runs: ms.len(),
                settled: times.len(),
                time: of(times),
            }
        })
        .collect()
}

/// A reading of claim (d) on one experiment and law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadingClaim {
    /// The experiment.
    pub study: &'static str,
    /// The law's label.
    pub law: &'static str,
    /// What the error is measured on.
    pub source: ErrorSource,
    /// What the band is.
    pub band_kind: BandKind,
    /// The paper's time (s).
    pub paper: f64,
}

/// The verdicts of every reading: it holds when the band exists, every run
/// settles into it for the dwell, and the mean time is at most the paper's.
/// The evidence is the reading itself.
pub fn verdicts(
    study: &'static str,
    law: &'static str,
    paper: f64,
    readings: &[ReadingRow],
) -> Vec<Verdict<ReadingClaim, ReadingRow>> {
    readings
        .iter()
        .map(|r| {
            let claim = ReadingClaim {
                study,
                law,
                source: r.source,
                band_kind: r.band_kind,
                paper,
            };
            let holds =
                r.band.is_some() && r.settled == r.runs && r.time.is_some_and(|t| t.mean <= paper);
            Verdict::new(claim, holds, *r)
        })
        .collect()
}

/// The source's words.
pub fn source_text(s: ErrorSource) -> &'static str {
    match s {
        ErrorSource::Truth => "true pose",
        ErrorSource::Estimate => "filter's estimate",
        ErrorSource::Measurement => "camera's reading",
    }
}

/// The band's words.
pub fn band_text(b: BandKind) -> &'static str {
    match b {
        BandKind::InitialError => "0.5 % of the initial error",
        BandKind::Disturbance => "0.5 % of the sand's peak",
        BandKind::Absolute => "0.1 m",
        BandKind::AbsoluteFine => "5 cm",
    }
}

fn cell(v: &Verdict<ReadingClaim, ReadingRow>) -> String {
    let r = &v.evidence;
    let Some(band) = r.band else {
        return "no such band | — | —".into();
    };
    let time = match r.time {
        Some(t) if t.n >= 2 => format!(
            "{:.2} ± {:.2} ({} of {})",
            t.mean, t.ci95, r.settled, r.runs
        ),
        Some(t) => format!("{:.2} ({} of {})", t.mean, r.settled, r.runs),
        None => format!("never (0 of {})", r.runs),
    };
    let mark = if v.holds { "**yes**" } else { "no" };
    format!("{:.4} | {time} | {mark}", band.mean)
}

/// The readings' table: one row per law, source and band, the experiments
/// side by side (`verdicts` holds each experiment's verdicts, in the same
/// order of readings for each; the first experiment's order is the rows').
pub fn markdown(per_study: &[Vec<Verdict<ReadingClaim, ReadingRow>>], dwell: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Claim (d) read every way\n\n\
         The paper's hardware could only see the camera's pose or the filter's estimate, so the settling claim is read on \
         each of them and on the true pose, against each band (R25). Settling is the first time after which the error stays \
         inside the band before the robot first enters a detection region, for at least {dwell} s (`metrics.settle_dwell`); \
         on the camera's reading only the steps with a reading count. A reading holds when every run settles and the mean \
         time is within the paper's. Band: the mean over the runs (m); times: mean ± 95 % CI over the runs that settle.\n"
    );
    let mut head = "| law | error on | band |".to_string();
    let mut rule = "|---|---|---|".to_string();
    for v in per_study {
        if let Some(c) = v.first().map(|v| v.claim) {
            let _ = write!(
                head,
                " {0}: band (m) | {0}: settling (s, runs) | within {1} s |",
                c.study, c.paper
            );
            rule += "---|---|---|";
        }
    }
    let _ = writeln!(s, "{head}\n{rule}");
    let rows = per_study.first().map_or(0, Vec::len);
    for j in 0..rows {
        let c = per_study[0][j].claim;
        let _ = write!(
            s,
            "| {} | {} | {} |",
            c.law,
            source_text(c.source),
            band_text(c.band_kind)
        );
        for v in per_study {
            let _ = write!(s, " {} |", cell(&v[j]));
        }
        let _ = writeln!(s);
    }
    let all: Vec<_> = per_study.iter().flatten().cloned().collect();
    let _ = writeln!(s, "\n{} of {} readings hold.\n", held(&all), all.len());
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(band: Option<f64>, times: &[f64], runs: usize) -> ReadingRow {
        ReadingRow {
            source: ErrorSource::Estimate,
            band_kind: BandKind::Absolute,
            band: band.map(|b| Summary::of(&[b, b])),
            runs,
            settled: times.len(),
            time: (!times.is_empty()).then(|| Summary::of(times)),
        }
    }

    #[test]
    fn a_reading_holds_only_when_every_run_settles_within_the_papers_time() {
        let rs = [
            reading(Some(0.1), &[3.0, 3.4], 2),
            reading(Some(0.1), &[3.0, 4.4], 2),
            reading(Some(0.1), &[1.0], 2),
            reading(None, &[], 2),
        ];
        let v = verdicts("exp-line", "law", 3.5, &rs);
        let holds: Vec<bool> = v.iter().map(|v| v.holds).collect();
        // Mean 3.2 ≤ 3.5; mean 3.7 > 3.5; one run never settles; no band.
        assert_eq!(holds, [true, false, false, false]);
        assert_eq!(v[0].claim.paper, 3.5);
        let md = markdown(&[v], 1.0);
        assert!(md.contains("1 of 4 readings hold"), "{md}");
        assert!(md.contains("no such band"), "{md}");
    }
}
