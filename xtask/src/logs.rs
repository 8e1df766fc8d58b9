//! Robot logs (`wmr estimate`, `wmr tune`) checked on simulated logs of
//! `paper-line`: the smoothed slip against the filtered one, the fitted
//! sensor variances against the simulated ones, and the likelihood of the
//! fitted noise against the hand-set noise.
//!
//! The computation gives typed rows and typed verdicts; [`markdown`] and
//! [`csv()`] only format them.

use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;
use wmr_logs::estimate::{Estimation, TuneOptions, Tuned, estimate, log_likelihood, tune};
use wmr_logs::robotlog::{Channel, TruthRow};
use wmr_logs::simulate_with_log;
use wmr_scenario::{Estimator, RunLog, Scenario};
use wmr_slip::{Pose, SlipParams, WheelSpeeds, body_velocity, pose_rate};

use crate::verdict::Verdict;

/// The study: `paper-line` as built in, and with its slip noise off.
pub const SETTINGS: [Setting; 2] = [Setting::PaperLine, Setting::NoSlipNoise];

/// Which simulated logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Setting {
    /// The built-in `paper-line` (white slip noise, std 1/30).
    PaperLine,
    /// `paper-line` with the slip noise off.
    NoSlipNoise,
}

impl Setting {
    /// The label in the tables.
    pub fn label(self) -> &'static str {
        match self {
            Setting::PaperLine => "paper-line",
            Setting::NoSlipNoise => "paper-line, slip noise off",
        }
    }

    /// The label in the CSV (no commas).
    pub fn slug(self) -> &'static str {
        match self {
            Setting::PaperLine => "paper-line",
            Setting::NoSlipNoise => "paper-line-no-slip-noise",
        }
    }

    fn scenario(self) -> Result<Scenario, String> {
        let text = match self {
            Setting::PaperLine => wmr_scenario::PAPER_LINE.to_string(),
            Setting::NoSlipNoise => wmr_scenario::PAPER_LINE.replace(
                "noise = { std = 0.03333333333333333, clip = 0.1 }",
                "noise = { std = 0.0, clip = 0.1 }",
            ),
        };
        Scenario::from_toml(&text).map_err(|e| e.to_string())
    }
}

/// One seed's round trip.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Which logs.
    pub setting: Setting,
    /// The seed.
    pub seed: u64,
    /// Slip RMSE (i_L, i_R, δ pooled, against the nominal slip) of the
    /// filtered and the smoothed estimate, with the scenario's noise.
    pub rmse_hand: (f64, f64),
    /// The same with the fitted noise.
    pub rmse_tuned: (f64, f64),
    /// The fit.
    pub tuned: Tuned,
    /// The log-likelihood of the fitted noise, re-run from the scenario
    /// `Tuned::apply` gives (must equal `tuned.after`).
    pub rerun: f64,
    /// The simulated sensor variances: pose, then velocity.
    pub simulated: [f64; 6],
    /// What the filter's model sees as velocity noise: the sensor's
    /// variance plus the variance the slip's white noise adds to the true
    /// velocity (from the run's truth).
    pub effective_velocity: [f64; 3],
}

impl Row {
    /// The fitted variance of the pose (0..3) or velocity (3..6) component.
    pub fn fitted(&self, i: usize) -> f64 {
        let (c, j) = if i < 3 {
            (Channel::Pose, i)
        } else {
            (Channel::Velocity, i - 3)
        };
        self.tuned
            .variances()
            .iter()
            .find(|(ch, _)| *ch == c)
            .map_or(f64::NAN, |(_, v)| v[j])
    }

    /// Fitted over simulated variance.
    pub fn ratio(&self, i: usize) -> f64 {
        self.fitted(i) / self.simulated[i]
    }
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The slip RMSE (i_L, i_R, δ pooled) of a pass against the nominal slip.
fn slip_rmse(run: &RunLog, e: &Estimation, smoothed: bool) -> f64 {
    let mut s = 0.0;
    for (r, x) in run.rows.iter().zip(&e.rows) {
        let m = if smoothed { x.smoothed } else { x.filtered };
        s += (m[4] - r.nominal_i_l).powi(2)
            + (m[3] - r.nominal_i_r).powi(2)
            + (m[5] - r.nominal_delta).powi(2);
    }
    (s / (3 * run.rows.len()) as f64).sqrt()
}

/// The velocity noise the filter's model sees: the sensor's variance plus
/// the sample variance of `rate(noisy slip) − rate(nominal slip)` at the
/// true pose and wheel speeds (the velocity of step k is over step k − 1).
fn effective_velocity(sc: &Scenario, run: &RunLog) -> [f64; 3] {
    let mut d: Vec<[f64; 3]> = Vec::with_capacity(run.rows.len());
    for w in run.rows.windows(2) {
        let (prev, now) = (&w[0], &w[1]);
        let pose = Pose {
            x: now.x,
            y: now.y,
            theta: now.theta,
        };
        let wheels = WheelSpeeds {
            left: prev.omega_l,
            right: prev.omega_r,
        };
        let rate = |slip: SlipParams| {
            let r = pose_rate(&pose, &slip, &body_velocity(&sc.robot, &slip, &wheels));
            [r.x, r.y, r.theta]
        };
        let noisy = rate(SlipParams {
            i_l: prev.i_l,
            i_r: prev.i_r,
            delta: prev.delta,
        });
        let nominal = rate(SlipParams {
            i_l: prev.nominal_i_l,
            i_r: prev.nominal_i_r,
            delta: prev.nominal_delta,
        });
        d.push(core::array::from_fn(|i| noisy[i] - nominal[i]));
    }
    let n = d.len().max(2) as f64;
    core::array::from_fn(|i| {
        let mean = d.iter().map(|v| v[i]).sum::<f64>() / n;
        let var = d.iter().map(|v| (v[i] - mean).powi(2)).sum::<f64>() / (n - 1.0);
        sc.sensors.velocity_std[i].powi(2) + var
    })
}

fn one(setting: Setting, seed: u64) -> Result<(Row, Option<Trace>), String> {
    let sc = setting.scenario()?;
    let (run, log) = simulate_with_log(&sc, Estimator::Ukf, seed).map_err(err)?;
    let hand = estimate(&sc, Estimator::Ukf, &log, &mut |_| {}).map_err(err)?;
    let tuned = tune(&sc, &log, TuneOptions::default(), &mut |_| {}).map_err(err)?;
    let tsc = tuned.apply(&sc);
    let fitted = estimate(&tsc, Estimator::Ukf, &log, &mut |_| {}).map_err(err)?;
    let rerun = log_likelihood(&tsc, Estimator::Ukf, &log).map_err(err)?;
    let s = &sc.sensors;
    let simulated = [
        s.pose_std[0].powi(2),
        s.pose_std[1].powi(2),
        s.pose_std[2].powi(2),
        s.velocity_std[0].powi(2),
        s.velocity_std[1].powi(2),
        s.velocity_std[2].powi(2),
    ];
    let row = Row {
        setting,
        seed,
        rmse_hand: (slip_rmse(&run, &hand, false), slip_rmse(&run, &hand, true)),
        rmse_tuned: (
            slip_rmse(&run, &fitted, false),
            slip_rmse(&run, &fitted, true),
        ),
        tuned,
        rerun,
        simulated,
        effective_velocity: effective_velocity(&sc, &run),
    };
    let trace = (setting == Setting::PaperLine && seed == 0).then(|| Trace {
        estimation: fitted,
        truth: run.rows.iter().map(TruthRow::of).collect(),
    });
    Ok((row, trace))
}

/// What the figure draws: seed 0 of `paper-line` with the fitted noise.
pub struct Trace {
    estimation: Estimation,
    truth: Vec<TruthRow>,
}

/// Every setting × `seeds` seeds, in parallel.
///
/// # Errors
///
/// The first run that fails.
pub fn compute(seeds: u64) -> Result<(Vec<Row>, Option<Trace>), String> {
    let jobs: Vec<(Setting, u64)> = SETTINGS
        .iter()
        .flat_map(|&s| (0..seeds).map(move |k| (s, k)))
        .collect();
    let done: Vec<(Row, Option<Trace>)> = jobs
        .par_iter()
        .map(|&(s, k)| one(s, k))
        .collect::<Result<_, _>>()?;
    let mut trace = None;
    let mut rows = Vec::with_capacity(done.len());
    for (r, t) in done {
        if t.is_some() {
            trace = t;
        }
        rows.push(r);
    }
    Ok((rows, trace))
}

/// The tolerance on fitted variances (the 25 %).
pub const TOLERANCE: f64 = 0.25;

/// A claim (its wording) and whether every seed of its setting meets it,
/// with the evidence in numbers.
pub type LogVerdict = Verdict<String, String>;

fn within(x: f64) -> bool {
    (x - 1.0).abs() <= TOLERANCE
}

/// The checks of the robot-logs issue, per setting.
pub fn verdicts(rows: &[Row]) -> Vec<LogVerdict> {
    let mut out = Vec::new();
    for setting in SETTINGS {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.setting == setting).collect();
        if rs.is_empty() {
            continue;
        }
        let l = setting.label();
        let factors: Vec<f64> = rs.iter().map(|r| r.rmse_hand.0 / r.rmse_hand.1).collect();
        let (lo, hi) = range(&factors);
        out.push(LogVerdict {
            claim: format!(
                "{l}: the smoothed slip RMSE is below the filtered one (scenario noise)"
            ),
            holds: factors.iter().all(|&f| f > 1.0),
            evidence: format!(
                "filtered / smoothed RMSE {lo:.3}–{hi:.3} over {} seeds",
                rs.len()
            ),
        });
        let factors: Vec<f64> = rs.iter().map(|r| r.rmse_tuned.0 / r.rmse_tuned.1).collect();
        let (lo, hi) = range(&factors);
        out.push(LogVerdict {
            claim: format!("{l}: the smoothed slip RMSE is below the filtered one (fitted noise)"),
            holds: factors.iter().all(|&f| f > 1.0),
            evidence: format!("filtered / smoothed RMSE {lo:.3}–{hi:.3}"),
        });
        for (group, idx) in [("pose", 0..3), ("velocity", 3..6)] {
            let ratios: Vec<f64> = rs
                .iter()
                .flat_map(|r| idx.clone().map(move |i| r.ratio(i)))
                .collect();
            let (lo, hi) = range(&ratios);
            out.push(LogVerdict {
                claim: format!("{l}: tune recovers the simulated {group} variances within 25 %"),
                holds: ratios.iter().copied().all(within),
                evidence: format!("fitted / simulated {lo:.3}–{hi:.3}"),
            });
        }
        if setting == Setting::PaperLine {
            let ratios: Vec<f64> = rs
                .iter()
                .flat_map(|r| (0..3).map(move |i| r.fitted(3 + i) / r.effective_velocity[i]))
                .collect();
            let (lo, hi) = range(&ratios);
            out.push(LogVerdict {
                claim: format!(
                    "{l}: tune recovers the velocity variance the model sees (sensor + slip noise) within 25 %"
                ),
                holds: ratios.iter().copied().all(within),
                evidence: format!("fitted / effective {lo:.3}–{hi:.3}"),
            });
        }
        let gains: Vec<f64> = rs.iter().map(|r| r.tuned.after - r.tuned.before).collect();
        let (lo, hi) = range(&gains);
        let exact = rs.iter().all(|r| r.rerun == r.tuned.after);
        out.push(LogVerdict {
            claim: format!(
                "{l}: the likelihood with the fitted noise is at least the hand-set one's, and re-runs exactly from the TOML's values"
            ),
            holds: gains.iter().all(|&g| g >= 0.0) && exact,
            evidence: format!("gain {lo:.1}–{hi:.1}; re-run equal: {exact}"),
        });
    }
    out
}

fn range(xs: &[f64]) -> (f64, f64) {
    xs.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

fn yes(b: bool) -> &'static str {
    if b { "**holds**" } else { "**fails**" }
}

/// `docs/results/robot-logs.md`.
pub fn markdown(rows: &[Row], verdicts: &[LogVerdict], seeds: u64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Robot logs: the smoother and the noise fit on simulated logs\n\n\
         Generated by `cargo xtask reproduce` ({seeds} seeds per setting); `cargo xtask reproduce --check` \
         fails when this file is stale. Each seed: `wmr run paper-line --filter ukf --export-log` \
         (in-process: `simulate_with_log`), then `wmr estimate` with the scenario's noise, `wmr tune`, \
         and `wmr estimate` again with the fitted noise. RMSE: i_L, i_R and δ pooled, against the nominal \
         slip, over the whole run. Variances: fitted over simulated (1 is exact).\n"
    );
    let _ = writeln!(
        s,
        "## Checks\n\n| claim | verdict | evidence |\n|---|---|---|"
    );
    for v in verdicts {
        let _ = writeln!(s, "| {} | {} | {} |", v.claim, yes(v.holds), v.evidence);
    }
    for setting in SETTINGS {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.setting == setting).collect();
        let _ = writeln!(
            s,
            "\n## {}\n\n| seed | RMSE filtered | RMSE smoothed | factor | RMSE filtered (fitted) | RMSE smoothed (fitted) | factor | log-lik. hand-set | log-lik. fitted | passes | x | y | θ | ẋ | ẏ | θ̇ |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
            setting.label()
        );
        for r in &rs {
            let _ = write!(
                s,
                "| {} | {:.5} | {:.5} | {:.3} | {:.5} | {:.5} | {:.3} | {:.1} | {:.1} | {} |",
                r.seed,
                r.rmse_hand.0,
                r.rmse_hand.1,
                r.rmse_hand.0 / r.rmse_hand.1,
                r.rmse_tuned.0,
                r.rmse_tuned.1,
                r.rmse_tuned.0 / r.rmse_tuned.1,
                r.tuned.before,
                r.tuned.after,
                r.tuned.evaluations
            );
            for i in 0..6 {
                let _ = write!(s, " {:.3} |", r.ratio(i));
            }
            s.push('\n');
        }
        if setting == Setting::PaperLine {
            let _ = writeln!(
                s,
                "\nThe velocity the filter is given is the true one over the last step plus the sensor's \
                 noise; the true one moves with the slip's white noise, which the filter's slip model (a random \
                 walk, eq 11) cannot follow step by step. The fit therefore finds the velocity noise *the model \
                 sees*: the sensor's variance plus that of `rate(noisy slip) − rate(nominal slip)` along the \
                 run's truth. Fitted over that effective variance, per seed (ẋ, ẏ, θ̇):\n\n| seed | ẋ | ẏ | θ̇ | effective ẋ | effective ẏ | effective θ̇ |\n|---|---|---|---|---|---|---|"
            );
            for r in &rs {
                let _ = writeln!(
                    s,
                    "| {} | {:.3} | {:.3} | {:.3} | {:.3e} | {:.3e} | {:.3e} |",
                    r.seed,
                    r.fitted(3) / r.effective_velocity[0],
                    r.fitted(4) / r.effective_velocity[1],
                    r.fitted(5) / r.effective_velocity[2],
                    r.effective_velocity[0],
                    r.effective_velocity[1],
                    r.effective_velocity[2]
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "\nFigures: `logs/slip_i_l`, `logs/slip_i_r`, `logs/slip_delta` (.svg, .png): seed 0 of paper-line \
         with the fitted noise, filtered and smoothed with ±3σ bands, and the nominal slip."
    );
    s
}

/// `docs/results/robot-logs.csv`.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "setting,seed,rmse_filtered,rmse_smoothed,rmse_filtered_fitted,rmse_smoothed_fitted,loglik_hand,loglik_fitted,passes,var_x,var_y,var_theta,var_vx,var_vy,var_vtheta,q_x,q_y,q_theta,q_i_r,q_i_l,q_delta\n",
    );
    for r in rows {
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            r.setting.slug(),
            r.seed,
            r.rmse_hand.0,
            r.rmse_hand.1,
            r.rmse_tuned.0,
            r.rmse_tuned.1,
            r.tuned.before,
            r.tuned.after,
            r.tuned.evaluations
        );
        for i in 0..6 {
            let _ = write!(s, ",{}", r.fitted(i));
        }
        for q in r.tuned.q {
            let _ = write!(s, ",{q}");
        }
        s.push('\n');
    }
    s
}

/// Draw the figure of [`Trace`] into `dir`.
///
/// # Errors
///
/// A drawing error.
pub fn draw(dir: &Path, t: &Trace) -> Result<(), String> {
    wmr_viz::figures::draw_slip_estimates(
        dir,
        "paper-line, seed 0, fitted noise",
        &t.estimation,
        Some(&t.truth),
    )
    .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(setting: Setting, hand: (f64, f64), pose: f64, vel: f64, gain: f64) -> Row {
        let r = [
            (Channel::Pose, vec![pose * 4e-4, pose * 4e-4, pose * 1e-4]),
            (
                Channel::Velocity,
                vec![vel * 2.5e-3, vel * 2.5e-3, vel * 4e-4],
            ),
        ];
        let tuned = Tuned {
            q: [1e-6; 6],
            r_std: r
                .iter()
                .map(|(c, v)| (*c, v.iter().map(|x| x.sqrt()).collect()))
                .collect(),
            before: 10.0,
            after: 10.0 + gain,
            evaluations: 100,
        };
        Row {
            setting,
            seed: 0,
            rmse_hand: hand,
            rmse_tuned: hand,
            rerun: tuned.after,
            tuned,
            simulated: [4e-4, 4e-4, 1e-4, 2.5e-3, 2.5e-3, 4e-4],
            effective_velocity: [vel * 2.5e-3, vel * 2.5e-3, vel * 4e-4],
        }
    }

    fn holds(v: &[LogVerdict], needle: &str) -> bool {
        v.iter()
            .find(|x| x.claim.contains(needle))
            .expect(needle)
            .holds
    }

    #[test]
    fn verdicts_follow_the_numbers() {
        let good = [row(Setting::NoSlipNoise, (2.0, 1.0), 1.1, 0.9, 5.0)];
        let v = verdicts(&good);
        assert!(holds(
            &v,
            "smoothed slip RMSE is below the filtered one (scenario"
        ));
        assert!(holds(&v, "pose variances within 25 %"));
        assert!(holds(&v, "velocity variances within 25 %"));
        assert!(holds(&v, "at least the hand-set"));
        // A smoother that does worse, a variance off by 30 %, a fit that
        // loses likelihood: each fails its claim.
        let bad = [row(Setting::NoSlipNoise, (1.0, 1.2), 1.3, 0.7, -1.0)];
        let v = verdicts(&bad);
        assert!(!holds(
            &v,
            "smoothed slip RMSE is below the filtered one (scenario"
        ));
        assert!(!holds(&v, "pose variances within 25 %"));
        assert!(!holds(&v, "velocity variances within 25 %"));
        assert!(!holds(&v, "at least the hand-set"));
        // The effective-variance check exists for paper-line only.
        let v = verdicts(&[row(Setting::PaperLine, (2.0, 1.0), 1.0, 2.0, 1.0)]);
        assert!(holds(&v, "the model sees"));
        assert!(!holds(&v, "velocity variances within 25 %"));
    }

    #[test]
    fn the_markdown_shows_every_seed_and_verdict() {
        let rows = [
            row(Setting::PaperLine, (2.0, 1.0), 1.0, 2.0, 1.0),
            row(Setting::NoSlipNoise, (2.0, 1.0), 1.0, 1.0, 1.0),
        ];
        let v = verdicts(&rows);
        let md = markdown(&rows, &v, 1);
        assert_eq!(
            md.matches("**holds**").count() + md.matches("**fails**").count(),
            v.len()
        );
        assert!(md.contains("## paper-line, slip noise off"));
        let text = csv(&rows);
        assert_eq!(text.lines().count(), 3);
        // Every line has the header's number of fields.
        let n = text.lines().next().unwrap().split(',').count();
        assert!(text.lines().all(|l| l.split(',').count() == n), "{text}");
    }
}
