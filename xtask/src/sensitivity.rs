//! Tables 1–2 explained by a sweep: the settings the paper leaves open (the
//! slip states' Q, the sensor noise, the slip noise) crossed with every
//! reading of its "maximum absolute error" and "absolute mean error", to
//! see which reproduce its magnitudes and its ordering of UKF against AUKF.
//!
//! The runs go through `wmr_batch::sweep` (what `wmr sweep` runs). The
//! computation gives typed rows; [`markdown`] only formats them.

use std::fmt::Write as _;
use std::path::Path;

use wmr_batch::shard::Shard;
use wmr_batch::sweep::{Sweep, SweepRun, SweepSpec};
use wmr_scenario::{Estimator, Metrics};
use wmr_viz::plots::{Series, chart, palette};

use crate::paper::PaperTable;

/// The slip states' process noise swept (the diagonal of Q for i_R, i_L, δ;
/// ours is 1e-4).
pub const Q_SLIP: [f64; 4] = [1e-6, 1e-5, 1e-4, 1e-3];
/// The sensor noise, as a factor on both sensors' std (ours: 1).
pub const NOISE: [f64; 3] = [0.25, 1.0, 4.0];
/// The slip's white noise std (ours: 1/30, R20).
pub const SLIP_NOISE: [f64; 2] = [0.0, 1.0 / 30.0];

/// A reading of an error statistic over a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// mean |e| against the nominal slip (ours).
    MeanAbsNominal,
    /// |mean e| against the nominal slip.
    AbsMeanNominal,
    /// RMSE against the nominal slip.
    RmseNominal,
    /// mean |e| against the noisy slip.
    MeanAbsTruth,
    /// |mean e| against the noisy slip.
    AbsMeanTruth,
    /// RMSE against the noisy slip.
    RmseTruth,
    /// max |e| against the nominal slip (ours, for "max").
    MaxNominal,
    /// max |e| against the noisy slip.
    MaxTruth,
    /// max (ê − s) against the nominal slip: the largest overestimate.
    OverNominal,
    /// max (s − ê) against the nominal slip: the largest underestimate.
    UnderNominal,
    /// max (ê − s) against the noisy slip.
    OverTruth,
    /// max (s − ê) against the noisy slip.
    UnderTruth,
}

impl Reading {
    /// The readings of the paper's "absolute mean error".
    pub const MEANS: [Reading; 6] = [
        Reading::MeanAbsNominal,
        Reading::AbsMeanNominal,
        Reading::RmseNominal,
        Reading::MeanAbsTruth,
        Reading::AbsMeanTruth,
        Reading::RmseTruth,
    ];
    /// The readings of its "maximum absolute error".
    /// The signed ones are there for the paper's i_R max, below the 0.15
    /// step of i_R at the abrupt change.
    pub const MAXES: [Reading; 6] = [
        Reading::MaxNominal,
        Reading::MaxTruth,
        Reading::OverNominal,
        Reading::UnderNominal,
        Reading::OverTruth,
        Reading::UnderTruth,
    ];

    /// The label in a Markdown table (pipes escaped).
    pub fn cell(self) -> String {
        self.label().replace('|', "\\|")
    }

    /// The label.
    pub fn label(self) -> &'static str {
        match self {
            Reading::MeanAbsNominal => "mean |e|, nominal",
            Reading::AbsMeanNominal => "|mean e|, nominal",
            Reading::RmseNominal => "RMSE, nominal",
            Reading::MeanAbsTruth => "mean |e|, noisy",
            Reading::AbsMeanTruth => "|mean e|, noisy",
            Reading::RmseTruth => "RMSE, noisy",
            Reading::MaxNominal => "max |e|, nominal",
            Reading::MaxTruth => "max |e|, noisy",
            Reading::OverNominal => "max (ê − s), nominal",
            Reading::UnderNominal => "max (s − ê), nominal",
            Reading::OverTruth => "max (ê − s), noisy",
            Reading::UnderTruth => "max (s − ê), noisy",
        }
    }

    /// Its value for parameter `p` (`i_L`, `i_R`, `delta`) of a run.
    pub fn of(self, m: &Metrics, p: &str) -> f64 {
        let e = match p {
            "i_L" => &m.i_l,
            "i_R" => &m.i_r,
            _ => &m.delta,
        };
        match self {
            Reading::MeanAbsNominal => e.vs_nominal.mean_abs,
            Reading::AbsMeanNominal => e.vs_nominal.signed_mean.abs(),
            Reading::RmseNominal => e.vs_nominal.rmse,
            Reading::MeanAbsTruth => e.vs_truth.mean_abs,
            Reading::AbsMeanTruth => e.vs_truth.signed_mean.abs(),
            Reading::RmseTruth => e.vs_truth.rmse,
            Reading::MaxNominal => e.vs_nominal.max_abs,
            Reading::MaxTruth => e.vs_truth.max_abs,
            Reading::OverNominal => e.vs_nominal.max_over,
            Reading::UnderNominal => e.vs_nominal.max_under,
            Reading::OverTruth => e.vs_truth.max_over,
            Reading::UnderTruth => e.vs_truth.max_under,
        }
    }
}

/// One setting of the open parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// Q of the slip states.
    pub q_slip: f64,
    /// Factor on the sensor noise.
    pub noise: f64,
    /// The slip's white-noise std.
    pub slip_noise: f64,
}

/// A setting × reading, against one table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The study (`paper-line`, `paper-circle`).
    pub study: &'static str,
    /// The setting.
    pub setting: Setting,
    /// The reading.
    pub reading: Reading,
    /// Ours over the paper's, per table entry (UKF i_L, i_R, δ; AUKF …),
    /// each ours the mean over the seeds.
    pub ratios: [f64; 6],
    /// For how many of i_L, i_R, δ our AUKF's value is below our UKF's, as
    /// the paper's is for all three.
    pub ordering: usize,
}

impl Row {
    /// The geometric mean of the ratios: 1 is the paper's magnitude.
    pub fn geomean(&self) -> f64 {
        (self.ratios.iter().map(|r| r.ln()).sum::<f64>() / 6.0).exp()
    }
    /// The largest factor between ours and the paper's, either way.
    pub fn worst(&self) -> f64 {
        self.ratios
            .iter()
            .map(|r| r.ln().abs().exp())
            .fold(1.0, f64::max)
    }
}

fn floats(v: &[f64]) -> toml::Value {
    toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect())
}

fn points() -> Vec<(Setting, toml::Table)> {
    let mut out = Vec::new();
    for &q in &Q_SLIP {
        for &n in &NOISE {
            for &s in &SLIP_NOISE {
                let mut t = toml::Table::new();
                let qv = [2e-6, 2e-6, 2e-6, q, q, q];
                t.insert("estimator.q".into(), floats(&qv));
                let pose = [0.02 * n, 0.02 * n, 0.01 * n];
                let vel = [0.05 * n, 0.05 * n, 0.02 * n];
                t.insert("sensors.pose_std".into(), floats(&pose));
                t.insert("sensors.velocity_std".into(), floats(&vel));
                t.insert("slip.noise.std".into(), toml::Value::Float(s));
                out.push((
                    Setting {
                        q_slip: q,
                        noise: n,
                        slip_noise: s,
                    },
                    t,
                ));
            }
        }
    }
    out
}

/// Sweep one study and read its runs against the paper's table.
///
/// # Errors
///
/// A run's error.
pub fn compute(study: &'static str, paper: &PaperTable, seeds: usize) -> Result<Vec<Row>, String> {
    let pts = points();
    let spec = SweepSpec {
        scenario: study.to_string(),
        filters: vec!["ukf".into(), "aukf".into()],
        seeds,
        first_seed: 0,
        grid: Vec::new(),
        points: pts.iter().map(|(_, t)| t.clone()).collect(),
    };
    let sweep = Sweep::new(spec, Path::new(".")).map_err(|e| e.to_string())?;
    let runs = sweep.run(Shard::WHOLE, &|| {}).map_err(|e| e.to_string())?;
    let mean = |point: usize, filter: Estimator, reading: Reading, p: &str| {
        let v: Vec<f64> = runs
            .iter()
            .filter(|r: &&SweepRun| r.point == point && r.filter == filter)
            .map(|r| reading.of(&r.metrics, p))
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let mut rows = Vec::new();
    for (i, (setting, _)) in pts.iter().enumerate() {
        for reading in Reading::MEANS.iter().chain(&Reading::MAXES) {
            let is_max = Reading::MAXES.contains(reading);
            let mut ratios = [0.0; 6];
            for (k, (f, p, max, mean_)) in paper.iter().enumerate() {
                let kind = if *f == "UKF" {
                    Estimator::Ukf
                } else {
                    Estimator::Aukf
                };
                let ours = mean(i, kind, *reading, p);
                ratios[k] = ours / if is_max { *max } else { *mean_ };
            }
            let ordering = ["i_L", "i_R", "delta"]
                .iter()
                .filter(|p| {
                    mean(i, Estimator::Aukf, *reading, p) < mean(i, Estimator::Ukf, *reading, p)
                })
                .count();
            rows.push(Row {
                study,
                setting: *setting,
                reading: *reading,
                ratios,
                ordering,
            });
        }
    }
    Ok(rows)
}

fn setting_text(s: &Setting) -> String {
    format!(
        "Q_slip {:.0e}, sensor noise ×{}, slip noise {:.3}",
        s.q_slip, s.noise, s.slip_noise
    )
}

fn is_default(s: &Setting) -> bool {
    s.q_slip == 1e-4 && s.noise == 1.0 && s.slip_noise > 0.0
}

/// `docs/results/sensitivity.md`.
pub fn markdown(rows: &[Row], seeds: usize) -> String {
    let mut s = format!(
        "# Tables 1–2 explained by a sweep\n\n\
         Generated by `cargo xtask reproduce` ({seeds} seeds per setting and filter; `--check` fails when \
         it is stale). The paper gives neither its Q, R and sensor noise (R21) nor what its \"maximum \
         absolute error\" and \"absolute mean error\" are (R22). This sweeps what it leaves open — the \
         slip states' Q ({}), the sensor noise (a factor {} on both sensors' std), the slip's white noise \
         ({}) — with the UKF and the AUKF, and reads every run {} ways. Each cell compares our mean over \
         the seeds with the paper's table entry: **ratio** is ours over the paper's (geometric mean over \
         the six entries of a column: UKF and AUKF × i_L, i_R, δ), **worst** the largest factor either \
         way, **order** for how many of i_L, i_R, δ our AUKF is below our UKF, as the paper's is for all \
         three. Our default is Q_slip 1e-4, noise ×1, slip noise 0.033.\n",
        Q_SLIP
            .iter()
            .map(|q| format!("{q:.0e}"))
            .collect::<Vec<_>>()
            .join(", "),
        NOISE
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        SLIP_NOISE
            .iter()
            .map(|n| format!("{n:.3}"))
            .collect::<Vec<_>>()
            .join(", "),
        Reading::MEANS.len() + Reading::MAXES.len()
    );
    for study in ["paper-line", "paper-circle"] {
        let table = if study == "paper-line" {
            "Table 1"
        } else {
            "Table 2"
        };
        let rs: Vec<&Row> = rows.iter().filter(|r| r.study == study).collect();
        if rs.is_empty() {
            continue;
        }
        for (what, readings) in [
            ("absolute mean error", &Reading::MEANS[..]),
            ("maximum absolute error", &Reading::MAXES[..]),
        ] {
            let _ = writeln!(s, "\n## {study} against the paper's {table}: \"{what}\"\n");
            let cells: Vec<&Row> = rs
                .iter()
                .copied()
                .filter(|r| readings.contains(&r.reading))
                .collect();
            s += &cells_markdown(&cells);
        }
    }
    s
}

/// How close a set of setting × reading cells comes to a table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Closeness {
    /// The cells.
    pub cells: usize,
    /// Cells within a factor 2 of every entry.
    pub within2: usize,
    /// Cells with the paper's ordering (AUKF below UKF for all three).
    pub ordered: usize,
    /// Cells with both.
    pub both: usize,
}

/// The closeness of `cells` (decided here, formatted in
/// [`cells_markdown`]).
pub fn closeness(cells: &[&Row]) -> Closeness {
    let near = |r: &&&Row| r.worst() <= 2.0;
    let ordered = |r: &&&Row| r.ordering == 3;
    Closeness {
        cells: cells.len(),
        within2: cells.iter().filter(near).count(),
        ordered: cells.iter().filter(ordered).count(),
        both: cells.iter().filter(|r| near(r) && ordered(r)).count(),
    }
}

/// One study × kind of reading: the closest five cells, the default's, and
/// the closeness counts.
fn cells_markdown(cells: &[&Row]) -> String {
    let mut s = String::new();
    let mut best: Vec<&Row> = cells.to_vec();
    best.sort_by(|a, b| a.worst().total_cmp(&b.worst()));
    let _ = writeln!(
        s,
        "Closest five (by worst factor), and our default setting under each reading:\n\n| setting | reading | ratio | worst | order |\n|---|---|---|---|---|"
    );
    let row = |s: &mut String, prefix: &str, r: &Row| {
        let _ = writeln!(
            s,
            "| {prefix}{} | {} | {:.2} | {:.2} | {}/3 |",
            setting_text(&r.setting),
            r.reading.cell(),
            r.geomean(),
            r.worst(),
            r.ordering
        );
    };
    for r in best.iter().take(5) {
        row(&mut s, "", r);
    }
    for r in cells.iter().filter(|r| is_default(&r.setting)) {
        row(&mut s, "**default** ", r);
    }
    let Closeness {
        cells,
        within2,
        ordered,
        both,
    } = closeness(&best);
    let _ = writeln!(
        s,
        "\nOf {cells} setting × reading cells, {within2} are within a factor 2 of every entry, {ordered} have the paper's ordering (AUKF below UKF for all three), and {both} have both."
    );
    s
}

/// The figure: for each study, the geometric-mean ratio of the "mean"
/// readings against Q_slip, at our sensor noise with the slip noise on.
///
/// # Errors
///
/// A drawing error.
pub fn draw(dir: &Path, rows: &[Row]) -> Result<(), String> {
    // Three colours for mean |e|, |mean e| and RMSE; against the noisy
    // slip dashed.
    let colors = [palette::UKF, palette::AUKF, palette::FAIL];
    for study in ["paper-line", "paper-circle"] {
        let series: Vec<Series> = Reading::MEANS
            .iter()
            .enumerate()
            .map(|(k, reading)| Series {
                label: reading.label().to_string(),
                points: rows
                    .iter()
                    .filter(|r| {
                        r.study == study
                            && r.reading == *reading
                            && r.setting.noise == 1.0
                            && r.setting.slip_noise > 0.0
                    })
                    .map(|r| (r.setting.q_slip.log10(), r.geomean().log10()))
                    .collect(),
                color: colors[k % 3],
                dashed: k >= 3,
            })
            .collect();
        let line = [wmr_viz::plots::HLine {
            label: "the paper's magnitude".into(),
            y: 0.0,
            color: palette::TRUTH,
        }];
        chart(
            &dir.join(format!(
                "sensitivity_{}",
                study.trim_start_matches("paper-")
            )),
            &format!(
                "{study}: ours / the paper's \"mean\" (6 entries; sensor noise x1, slip noise 1/30)"
            ),
            "log10 Q of the slip states",
            "log10 (ours / paper's)",
            &series,
            &line,
            &[],
            false,
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratios_and_cells() {
        let r = Row {
            study: "paper-line",
            setting: Setting {
                q_slip: 1e-4,
                noise: 1.0,
                slip_noise: 0.1,
            },
            reading: Reading::AbsMeanNominal,
            ratios: [2.0, 0.5, 1.0, 1.0, 4.0, 0.25],
            ordering: 3,
        };
        assert!((r.geomean() - 1.0).abs() < 1e-12);
        let mut near = r.clone();
        near.ratios = [1.5; 6];
        near.ordering = 2;
        let c = closeness(&[&r, &near]);
        assert_eq!(
            c,
            Closeness {
                cells: 2,
                within2: 1,
                ordered: 1,
                both: 0
            }
        );
        assert!((r.worst() - 4.0).abs() < 1e-12);
        assert!(is_default(&r.setting));
        let md = markdown(&[r], 1);
        // A pipe inside a label would split the table's cells.
        assert!(md.contains("\\|mean e\\|, nominal"), "{md}");
        assert!(
            md.contains("0 are within a factor 2 of every entry, 1 have the paper's ordering"),
            "{md}"
        );
    }
}
