//! The targets of `cargo xtask real` as typed verdicts, and the README
//! that formats them with the tables.

use std::fmt::Write as _;

use wmr_logs::evaluate::{Evaluation, NoiseSource, Score};
use wmr_scenario::Estimator;

use super::data::{Computed, Model, ModelResult, SIM_SEED, STILL_SECONDS, kinematics_label};
use crate::verdict::Verdict;

/// The targets checked on the UTIAS log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Claim {
    /// At `H` (s), the best slip-aware filter's held-out error (mean and
    /// window end, tuned noise) is at most `ratio` × the slip-blind one's.
    Pays {
        /// The hold-out length (s).
        holdout: u32,
        /// The largest ratio, in percent.
        percent: u32,
    },
    /// No slip-aware filter of the default model is worse than slip-blind
    /// at any `H` (mean and end), each with its own tuned noise.
    NeverWorse,
    /// The AUKF's error at the fused steps stays within 1.5 × the UKF's
    /// (default model, each noise).
    AukfFollows,
    /// Over every standstill of at least 10 s no slip estimate of the
    /// default model moves by more than 0.01.
    StillSlip,
    /// On the simulated skid-steer robot the ICR model's UKF (tuned) beats
    /// slip-blind and the slip-ratio model's UKF at every H (mean and end).
    IcrFitsSkidSteer,
}

impl Claim {
    /// The claim in words.
    pub fn text(self) -> String {
        match self {
            Claim::Pays { holdout, percent } => format!(
                "H = {holdout} s: the best slip-aware filter's held-out error (mean and window \
                 end) ≤ {:.1} × slip-blind's",
                f64::from(percent) / 100.0
            ),
            Claim::NeverWorse => {
                "no slip-aware filter (default model) is worse than slip-blind at any H, each \
                 with its own tuned noise"
                    .into()
            }
            Claim::AukfFollows => {
                "the AUKF's error at fused steps is within 1.5 × the UKF's (default model, both \
                 noises)"
                    .into()
            }
            Claim::IcrFitsSkidSteer => {
                "simulated skid-steer robot: the ICR model's UKF beats slip-blind and the \
                 slip-ratio model at every H (mean and window end, tuned noise)"
                    .into()
            }
            Claim::StillSlip => format!(
                "no slip estimate moves by more than 0.01 over a standstill of {STILL_SECONDS} s \
                 or more (default model)"
            ),
        }
    }
}

fn scores(e: &Evaluation, noise: NoiseSource, h: f64) -> impl Iterator<Item = &Score> {
    e.scores
        .iter()
        .filter(move |s| s.noise == noise && s.holdout == h)
}

fn blind(e: &Evaluation, noise: NoiseSource, h: f64) -> Option<&Score> {
    e.score(Estimator::SlipBlind, noise, h)
}

fn default_model(c: &Computed) -> Option<&ModelResult> {
    c.real.iter().find(|m| m.model == Model::GaussMarkov)
}

/// The best slip-aware score (by mean) at `h` with the tuned noise, over
/// every model, and the slip-blind one of the same model.
fn best(c: &Computed, h: f64) -> Option<(Model, Score, Score)> {
    let mut out: Option<(Model, Score, Score)> = None;
    for m in &c.real {
        let b = blind(&m.evaluation, NoiseSource::Tuned, h)?;
        for s in scores(&m.evaluation, NoiseSource::Tuned, h) {
            if s.filter != Estimator::SlipBlind && out.as_ref().is_none_or(|o| s.mean < o.1.mean) {
                out = Some((m.model, *s, *b));
            }
        }
    }
    out
}

fn pays(c: &Computed, holdout: u32, percent: u32) -> Verdict<Claim, String> {
    let claim = Claim::Pays { holdout, percent };
    let Some((m, s, b)) = best(c, f64::from(holdout)) else {
        return Verdict::new(claim, false, "no scores".into());
    };
    let (rm, re) = (s.mean / b.mean, s.end / b.end);
    let limit = f64::from(percent) / 100.0;
    let evidence = format!(
        "{} ({}): {:.3} / {:.3} m against slip-blind {:.3} / {:.3} m: {rm:.2} ×, {re:.2} ×",
        s.filter.name(),
        m.label(),
        s.mean,
        s.end,
        b.mean,
        b.end
    );
    Verdict::new(claim, rm <= limit && re <= limit, evidence)
}

fn never_worse(c: &Computed) -> Verdict<Claim, String> {
    let Some(m) = default_model(c) else {
        return Verdict::new(Claim::NeverWorse, false, "no default model".into());
    };
    let (mut worst, mut at) = (0.0_f64, String::new());
    for s in m
        .evaluation
        .scores
        .iter()
        .filter(|s| s.noise == NoiseSource::Tuned)
    {
        let Some(b) = blind(&m.evaluation, NoiseSource::Tuned, s.holdout) else {
            continue;
        };
        for r in [s.mean / b.mean, s.end / b.end] {
            if s.filter != Estimator::SlipBlind && r > worst {
                worst = r;
                at = format!("{} at H = {} s", s.filter.name(), s.holdout);
            }
        }
    }
    let evidence = format!("the worst ratio to slip-blind: {worst:.2} × ({at})");
    Verdict::new(Claim::NeverWorse, worst <= 1.0, evidence)
}

fn aukf_follows(c: &Computed) -> Verdict<Claim, String> {
    let Some(m) = default_model(c) else {
        return Verdict::new(Claim::AukfFollows, false, "no default model".into());
    };
    let mut worst = 0.0_f64;
    let mut parts = Vec::new();
    for noise in [NoiseSource::Scenario, NoiseSource::Tuned] {
        let h = 10.0;
        let (Some(a), Some(u)) = (
            m.evaluation.score(Estimator::Aukf, noise, h),
            m.evaluation.score(Estimator::Ukf, noise, h),
        ) else {
            continue;
        };
        worst = worst.max(a.fused / u.fused);
        parts.push(format!(
            "{} noise {:.2} / {:.2} mm ({:.2} ×)",
            noise.name(),
            a.fused * 1e3,
            u.fused * 1e3,
            a.fused / u.fused
        ));
    }
    Verdict::new(Claim::AukfFollows, worst <= 1.5, parts.join("; "))
}

fn still_slip(c: &Computed) -> Verdict<Claim, String> {
    let Some(m) = default_model(c) else {
        return Verdict::new(Claim::StillSlip, false, "no default model".into());
    };
    let (moved, n) = m.still_move;
    let evidence = format!("largest move {moved:.4} over {n} standstills");
    Verdict::new(Claim::StillSlip, n > 0 && moved <= 0.01, evidence)
}

fn icr_fits(c: &Computed) -> Verdict<Claim, String> {
    let by = |m: wmr_scenario::SlipModel| c.skid.iter().find(|(k, _)| *k == m).map(|(_, e)| e);
    let (Some(ratios), Some(icr)) = (
        by(wmr_scenario::SlipModel::SlipRatios),
        by(wmr_scenario::SlipModel::Icr),
    ) else {
        return Verdict::new(Claim::IcrFitsSkidSteer, false, "no scores".into());
    };
    let (mut holds, mut parts) = (true, Vec::new());
    for h in [1.0, 3.0, 10.0] {
        let get = |e: &Evaluation, f| e.score(f, NoiseSource::Tuned, h).copied();
        let (Some(i), Some(r), Some(b)) = (
            get(icr, Estimator::Ukf),
            get(ratios, Estimator::Ukf),
            get(ratios, Estimator::SlipBlind),
        ) else {
            holds = false;
            continue;
        };
        holds &= i.mean < r.mean.min(b.mean) && i.end < r.end.min(b.end);
        parts.push(format!(
            "H = {h} s: ICR {:.3} m, slip ratios {:.3} m, slip-blind {:.3} m",
            i.mean, r.mean, b.mean
        ));
    }
    Verdict::new(Claim::IcrFitsSkidSteer, holds, parts.join("; "))
}

/// The targets, decided on the computed scores.
pub fn verdicts(c: &Computed) -> Vec<Verdict<Claim, String>> {
    vec![
        pays(c, 3, 50),
        pays(c, 10, 80),
        never_worse(c),
        aukf_follows(c),
        still_slip(c),
        icr_fits(c),
    ]
}

fn cell(s: Option<&Score>) -> String {
    match s {
        Some(s) => format!(
            "{:.3} / {:.3} / {:.3} ({:.0} %)",
            s.mean,
            s.end,
            s.max,
            100.0 * s.consistent
        ),
        None => "—".into(),
    }
}

/// One table: a row per filter, a column per model.
fn table(s: &mut String, models: &[(&str, &Evaluation)], noise: NoiseSource, h: f64) {
    let _ = write!(s, "| filter |");
    for (m, _) in models {
        let _ = write!(s, " {m} |");
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "|---|{}", "---|".repeat(models.len()));
    let mut filters = vec![Estimator::SlipBlind];
    filters.extend(EVALUATED);
    for f in filters {
        let _ = write!(s, "| {} |", f.name());
        for (_, e) in models {
            let _ = write!(s, " {} |", cell(e.score(f, noise, h)));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
}

/// The slip-aware filters `evaluate` runs by default.
const EVALUATED: [Estimator; 6] = Estimator::FILTERS;

fn header(s: &mut String, v: &[Verdict<Claim, String>]) {
    s.push_str(include_str!("header.md"));
    let _ = writeln!(
        s,
        "\n## Targets ({} of {} hold)\n\n| target | verdict | evidence |\n|---|---|---|",
        crate::verdict::held(v),
        v.len()
    );
    for x in v {
        let verdict = if x.holds { "**holds**" } else { "**fails**" };
        let _ = writeln!(s, "| {} | {verdict} | {} |", x.claim.text(), x.evidence);
    }
}

fn fused(s: &mut String, c: &Computed) {
    s.push_str("\n## Error at the fused steps (mm), H = 10 s\n\n| model | noise | ukf | aukf | innovation | residual | forgetting | sage-husa |\n|---|---|---|---|---|---|---|---|\n");
    for m in &c.real {
        for noise in [NoiseSource::Scenario, NoiseSource::Tuned] {
            let _ = write!(s, "| {} | {} |", m.model.label(), noise.name());
            for f in EVALUATED {
                let v = m
                    .evaluation
                    .score(f, noise, 10.0)
                    .map_or(f64::NAN, |x| x.fused);
                let _ = write!(s, " {:.2} |", 1e3 * v);
            }
            let _ = writeln!(s);
        }
    }
    s.push_str("\n## Standstills\n\n| model | standstills ≥ 10 s | largest move of a slip estimate |\n|---|---|---|\n");
    for m in &c.real {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} |",
            m.model.label(),
            m.still_move.1,
            m.still_move.0
        );
    }
}

/// One line per filter: does it pay (default model, tuned noise)?
fn per_filter(s: &mut String, c: &Computed) {
    let Some(m) = default_model(c) else { return };
    let e = &m.evaluation;
    s.push_str(
        "\n## Verdict, one line per filter (default model, each filter's own tuned noise)\n\n",
    );
    for f in EVALUATED {
        let mut parts = Vec::new();
        let mut pays = true;
        for h in [1.0, 3.0, 10.0] {
            let (Some(x), Some(b)) = (
                e.score(f, NoiseSource::Tuned, h),
                blind(e, NoiseSource::Tuned, h),
            ) else {
                continue;
            };
            pays &= x.mean < b.mean && x.end < b.end;
            parts.push(format!(
                "H = {h} s {:.2} × / {:.2} ×, {:.0} % consistent",
                x.mean / b.mean,
                x.end / b.end,
                100.0 * x.consistent
            ));
        }
        let verdict = if pays { "pays" } else { "does not pay" };
        let _ = writeln!(
            s,
            "- **{}: {verdict}** (held-out error against slip-blind, mean / window end: {}).",
            f.name(),
            parts.join("; ")
        );
    }
}

/// The README of `docs/results/real/`.
pub fn markdown(c: &Computed, v: &[Verdict<Claim, String>]) -> String {
    let mut s = String::new();
    header(&mut s, v);
    per_filter(&mut s, c);
    let models: Vec<(&str, &Evaluation)> = c
        .real
        .iter()
        .map(|m| (m.model.label(), &m.evaluation))
        .collect();
    for (noise, what) in [
        (
            NoiseSource::Tuned,
            "each filter with the noise `wmr tune` fits (on the log with the 10 s windows held out)",
        ),
        (NoiseSource::Scenario, "the scenario's noise"),
    ] {
        for h in [1.0, 3.0, 10.0] {
            let _ = writeln!(
                s,
                "\n## Held out H = {h} s, {what}\n\nmean / window end / max position error (m), and the fraction of held-out rows whose pose NEES is inside the 95 % χ²₃ bound.\n"
            );
            table(&mut s, &models, noise, h);
        }
    }
    fused(&mut s, c);
    let _ = writeln!(
        s,
        "\n## Before this study\n\nThe paper's random walk, no standstill deadband, the adaptive schemes unguarded, the scenario's noise (the setting of issue 22's first table):\n"
    );
    let before = [(Model::RandomWalk.label(), &c.baseline)];
    table(&mut s, &before, NoiseSource::Scenario, 3.0);
    table(&mut s, &before, NoiseSource::Scenario, 10.0);
    let sim: Vec<(&str, &Evaluation)> = c.sim.iter().map(|(m, e)| (m.label(), e)).collect();
    for h in [1.0, 3.0] {
        let _ = writeln!(
            s,
            "\n## Simulated `paper-line` log (seed {}), H = {h} s, the simulation's noise\n",
            SIM_SEED
        );
        table(&mut s, &sim, NoiseSource::Scenario, h);
    }
    skid_section(&mut s, c);
    s.push_str(include_str!("footer.md"));
    s
}

/// The simulated skid-steer robot's tables.
fn skid_section(s: &mut String, c: &Computed) {
    let skid: Vec<(&str, &Evaluation)> = c
        .skid
        .iter()
        .map(|(m, e)| (kinematics_label(*m), e))
        .collect();
    let _ = writeln!(
        s,
        "\n## A simulated skid-steer robot\n\n{}\n",
        include_str!("skid.md").trim_end()
    );
    for (noise, what) in [
        (NoiseSource::Tuned, "tuned noise"),
        (NoiseSource::Scenario, "the scenario's noise"),
    ] {
        for h in [3.0, 10.0] {
            let _ = writeln!(s, "\n### H = {h} s, {what}\n");
            table(s, &skid, noise, h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wmr_logs::estimate::Estimation;
    use wmr_scenario::SlipModel;

    fn score(filter: Estimator, h: f64, mean: f64, end: f64, fused: f64) -> Score {
        Score {
            filter,
            noise: NoiseSource::Tuned,
            holdout: h,
            windows: 1,
            steps: 10,
            mean,
            end,
            max: end,
            consistent: 1.0,
            fused,
        }
    }

    /// A computation whose default model's UKF has `ratio` × slip-blind's
    /// error at every H, and whose AUKF's fused error is `aukf` × the UKF's.
    fn computed(ratio: f64, aukf: f64) -> Computed {
        let mut scores = Vec::new();
        for h in [1.0, 3.0, 10.0] {
            scores.push(score(Estimator::SlipBlind, h, 1.0, 2.0, 0.1));
            scores.push(score(Estimator::Ukf, h, ratio, 2.0 * ratio, 0.1));
            scores.push(score(Estimator::Aukf, h, ratio, 2.0 * ratio, 0.1 * aukf));
        }
        let evaluation = Evaluation {
            scores,
            tuned: None,
        };
        let skid = |m| (m, evaluation.clone());
        Computed {
            real: vec![ModelResult {
                model: Model::GaussMarkov,
                evaluation: evaluation.clone(),
                still_move: (0.001, 2),
            }],
            sim: Vec::new(),
            slip: Estimation {
                rows: Vec::new(),
                log_likelihood: 0.0,
                channels: Vec::new(),
            },
            baseline: evaluation.clone(),
            skid: vec![skid(SlipModel::SlipRatios), skid(SlipModel::Icr)],
        }
    }

    #[test]
    fn the_targets_follow_the_ratios() {
        let holds = |c: &Computed| verdicts(c).iter().map(|v| v.holds).collect::<Vec<_>>();
        // 0.45 ×: pays at 3 s (≤ 0.5) and 10 s (≤ 0.8); the AUKF at 1.2 ×.
        assert_eq!(
            holds(&computed(0.45, 1.2))[..5],
            [true, true, true, true, true]
        );
        // 0.6 ×: not enough at 3 s, enough at 10 s.
        assert_eq!(holds(&computed(0.6, 1.2))[..2], [false, true]);
        // Worse than slip-blind, and an AUKF that runs away.
        assert_eq!(
            holds(&computed(1.1, 2.0))[..4],
            [false, false, false, false]
        );
        // The same scores for both skid-steer models: the ICR does not win.
        assert!(!holds(&computed(0.45, 1.2))[5]);
    }
}
