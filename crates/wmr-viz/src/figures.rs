//! The panels (a)–(j) of the paper's Figs 4 and 5 for one or more runs.

use std::path::Path;

use plotters::style::RGBColor;
use unified_control::Trajectory;

use wmr_logs::estimate::{EstimateRow, Estimation};
use wmr_logs::robotlog::TruthRow;
use wmr_scenario::{LogRow, RunLog, Scenario};

use crate::error::VizError;
use crate::plots::{HLine, Series, chart, palette};

/// One run to draw, with its legend label and colour.
#[derive(Clone, Copy, Debug)]
pub struct Drawn<'a> {
    /// Legend label.
    pub label: &'a str,
    /// The run.
    pub log: &'a RunLog,
    /// Colour.
    pub color: RGBColor,
}

fn ts(log: &RunLog, f: fn(&LogRow) -> f64) -> Vec<(f64, f64)> {
    log.rows.iter().map(|r| (r.t, f(r))).collect()
}

/// The file stems of the panels, in order (a)–(j).
pub const PANELS: [&str; 10] = [
    "a_trajectory",
    "b_e1",
    "c_e2",
    "d_e3",
    "e_distance",
    "f_i_l",
    "g_i_r",
    "h_delta",
    "i_omega_l",
    "j_omega_r",
];

/// Draw panels (a)–(j) into `dir` as `<panel>.svg` and `<panel>.png`.
/// `figure` prefixes the titles (e.g. "Fig. 4").
///
/// # Errors
///
/// [`VizError::Plot`].
pub fn draw_panels(
    dir: &Path,
    figure: &str,
    sc: &Scenario,
    runs: &[Drawn<'_>],
) -> Result<(), VizError> {
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let p = Panels {
        dir,
        figure,
        sc,
        runs,
        first,
    };
    p.trajectory()?;
    let zero = [HLine {
        label: "0".into(),
        y: 0.0,
        color: RGBColor(150, 150, 150),
    }];
    p.over_time(
        1,
        "(b) tracking error e1 = x - x_r",
        "e1 (m)",
        |r| r.e1,
        &zero,
    )?;
    p.over_time(
        2,
        "(c) tracking error e2 = y - y_r",
        "e2 (m)",
        |r| r.e2,
        &zero,
    )?;
    let e3 = "(d) tracking error e3 = theta - theta_r";
    p.over_time(3, e3, "e3 (rad)", |r| r.e3, &zero)?;
    let mut radii = Vec::new();
    if let Some(o) = sc.obstacles.first() {
        radii.push(HLine {
            label: format!("avoidance radius l = {} m", o.l),
            y: o.l,
            color: palette::AVOID,
        });
        radii.push(HLine {
            label: format!("detection radius L = {} m", o.big_l),
            y: o.big_l,
            color: palette::DETECT,
        });
    }
    let e = "(e) distance to the obstacle";
    p.over_time(4, e, "d_ro (m)", |r| r.d_ro, &radii)?;
    p.slip("i_L", 5, |r| r.est_i_l, |r| r.nominal_i_l, "i_L (-)")?;
    p.slip("i_R", 6, |r| r.est_i_r, |r| r.nominal_i_r, "i_R (-)")?;
    p.slip(
        "delta",
        7,
        |r| r.est_delta,
        |r| r.nominal_delta,
        "delta (-)",
    )?;
    let (i, j) = ("(i) left wheel speed", "(j) right wheel speed");
    p.over_time(8, i, "omega_L (rad/s)", |r| r.omega_l, &[])?;
    p.over_time(9, j, "omega_R (rad/s)", |r| r.omega_r, &[])
}

/// The panels of one figure for some runs.
struct Panels<'a> {
    dir: &'a Path,
    figure: &'a str,
    sc: &'a Scenario,
    runs: &'a [Drawn<'a>],
    first: &'a Drawn<'a>,
}

impl Panels<'_> {
    /// One series per run of `f` over time; every run after the first is
    /// dashed, so a run drawn over an earlier one that it matches leaves
    /// the earlier one visible between its dashes.
    fn per_run(&self, f: fn(&LogRow) -> f64) -> Vec<Series> {
        self.runs
            .iter()
            .enumerate()
            .map(|(k, d)| Series {
                label: d.label.to_string(),
                points: ts(d.log, f),
                color: d.color,
                dashed: k > 0,
            })
            .collect()
    }

    /// Panel `(a)`: the reference and each run's path, with the obstacles.
    fn trajectory(&self) -> Result<(), VizError> {
        let rf = self.sc.timed_reference();
        let rows = &self.first.log.rows;
        let reference: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| {
                let s = rf.sample(r.t);
                (s.x, s.y)
            })
            .collect();
        let mut traj = vec![Series {
            label: "reference".into(),
            points: reference,
            color: palette::TRUTH,
            dashed: true,
        }];
        for (k, d) in self.runs.iter().enumerate() {
            traj.push(Series {
                label: format!("robot, {}", d.label),
                points: d.log.rows.iter().map(|r| (r.x, r.y)).collect(),
                color: d.color,
                dashed: k > 0,
            });
        }
        chart(
            &self.dir.join(PANELS[0]),
            &format!("{}(a) trajectory and obstacle", self.figure),
            "x (m)",
            "y (m)",
            &traj,
            &[],
            &self.sc.obstacles,
            true,
        )
    }

    /// Panel `panel`: `f` of every run over time, with horizontal lines.
    fn over_time(
        &self,
        panel: usize,
        title: &str,
        unit: &str,
        f: fn(&LogRow) -> f64,
        lines: &[HLine],
    ) -> Result<(), VizError> {
        let series = self.per_run(f);
        self.series_chart(PANELS[panel], title, unit, &series, lines)
    }

    fn series_chart(
        &self,
        stem: &str,
        title: &str,
        unit: &str,
        series: &[Series],
        lines: &[HLine],
    ) -> Result<(), VizError> {
        let title = format!("{}{title}", self.figure);
        chart(
            &self.dir.join(stem),
            &title,
            "t (s)",
            unit,
            series,
            lines,
            &[],
            false,
        )
    }

    /// A slip panel: every run's estimate, and the noise-free truth.
    fn slip(
        &self,
        name: &str,
        panel: usize,
        est: fn(&LogRow) -> f64,
        nominal: fn(&LogRow) -> f64,
        unit: &str,
    ) -> Result<(), VizError> {
        let stem = PANELS[panel];
        let mut s = self.per_run(est);
        for x in &mut s {
            x.label = format!("estimate, {}", x.label);
        }
        s.push(Series {
            label: "true (noise-free)".into(),
            points: ts(self.first.log, nominal),
            color: palette::TRUTH,
            dashed: true,
        });
        let title = format!("({}) slip parameter {name} estimation", &stem[..1]);
        self.series_chart(stem, &title, unit, &s, &[])?;
        self.difference(stem, name, est, unit)
    }

    /// `<stem>_difference`: each later run's estimate minus the first's,
    /// where the curves of the panel coincide (two runs or more).
    fn difference(
        &self,
        stem: &str,
        name: &str,
        est: fn(&LogRow) -> f64,
        unit: &str,
    ) -> Result<(), VizError> {
        let Some((first, rest)) = self.runs.split_first() else {
            return Ok(());
        };
        if rest.is_empty() {
            return Ok(());
        }
        let series: Vec<Series> = rest
            .iter()
            .map(|d| Series {
                label: format!("{} - {}", d.label, first.label),
                points: d
                    .log
                    .rows
                    .iter()
                    .zip(&first.log.rows)
                    .map(|(a, b)| (a.t, est(a) - est(b)))
                    .collect(),
                color: d.color,
                dashed: false,
            })
            .collect();
        let zero = [HLine {
            label: "0".into(),
            y: 0.0,
            color: RGBColor(150, 150, 150),
        }];
        let title = format!("({}) {name}: difference of the estimates", &stem[..1]);
        self.series_chart(&format!("{stem}_difference"), &title, unit, &series, &zero)
    }
}

/// The file stems of [`draw_slip_estimates`], for i_L, i_R and δ.
pub const SLIP_PANELS: [&str; 3] = ["slip_i_l", "slip_i_r", "slip_delta"];

/// The slip estimates of a robot log's pass, filtered and smoothed, each
/// with its ±3σ band, and the truth when it is known (a simulated log's
/// `truth.csv`): one chart per slip parameter in `dir`
/// ([`SLIP_PANELS`]). Long logs are thinned to at most 4000 points per
/// curve for drawing.
///
/// # Errors
///
/// [`VizError::Plot`].
pub fn draw_slip_estimates(
    dir: &Path,
    title: &str,
    est: &Estimation,
    truth: Option<&[TruthRow]>,
) -> Result<(), VizError> {
    use crate::plots::{Band, band_chart};
    let stride = est.rows.len().div_ceil(4000).max(1);
    // (panel, name, state index, the truth's nominal value)
    type Pick = fn(&TruthRow) -> f64;
    let panels: [(&str, &str, usize, Pick); 3] = [
        (SLIP_PANELS[0], "i_L", 4, |r| r.nominal_i_l),
        (SLIP_PANELS[1], "i_R", 3, |r| r.nominal_i_r),
        (SLIP_PANELS[2], "δ", 5, |r| r.nominal_delta),
    ];
    for (stem, name, i, pick) in panels {
        let rows = || est.rows.iter().step_by(stride);
        let band = |label: &str, color, mean: fn(&EstimateRow) -> ([f64; 6], [f64; 6])| Band {
            label: label.to_string(),
            points: rows()
                .map(|r| {
                    let (m, s) = mean(r);
                    (r.t, m[i] - 3.0 * s[i], m[i] + 3.0 * s[i])
                })
                .collect(),
            color,
        };
        let line = |label: &str, color, dashed, mean: fn(&EstimateRow) -> [f64; 6]| Series {
            label: label.to_string(),
            points: rows().map(|r| (r.t, mean(r)[i])).collect(),
            color,
            dashed,
        };
        let bands = [
            band("filtered ± 3σ", palette::UKF, |r| {
                (r.filtered, r.filtered_sd)
            }),
            band("smoothed ± 3σ", palette::AUKF, |r| {
                (r.smoothed, r.smoothed_sd)
            }),
        ];
        let mut series = vec![
            line("filtered", palette::UKF, false, |r| r.filtered),
            line("smoothed", palette::AUKF, false, |r| r.smoothed),
        ];
        if let Some(truth) = truth {
            series.push(Series {
                label: "nominal (truth)".into(),
                points: truth
                    .iter()
                    .step_by(stride)
                    .map(|r| (r.t, pick(r)))
                    .collect(),
                color: palette::TRUTH,
                dashed: true,
            });
        }
        band_chart(
            &dir.join(stem),
            &format!("{title}: {name}"),
            ("t (s)", name),
            &series,
            &bands,
        )?;
    }
    Ok(())
}

/// The held-out position error of an evaluation (`wmr evaluate`) against
/// the hold-out length, one curve per filter and noise (dashed: the
/// scenario's noise), mean and window end: `dir/holdout_mean.{svg,png}` and
/// `dir/holdout_end.{svg,png}`.
///
/// # Errors
///
/// [`VizError::Plot`].
pub fn draw_evaluation(
    dir: &Path,
    title: &str,
    e: &wmr_logs::evaluate::Evaluation,
) -> Result<(), VizError> {
    use wmr_logs::evaluate::{NoiseSource, Score};
    let mut kinds: Vec<(wmr_scenario::Estimator, NoiseSource)> = Vec::new();
    let mut filters: Vec<wmr_scenario::Estimator> = Vec::new();
    for s in &e.scores {
        if !kinds.contains(&(s.filter, s.noise)) {
            kinds.push((s.filter, s.noise));
        }
        if !filters.contains(&s.filter) {
            filters.push(s.filter);
        }
    }
    let cycle = crate::plots::palette::CYCLE;
    let color = |f| cycle[filters.iter().position(|&g| g == f).unwrap_or(0) % cycle.len()];
    type Pick = fn(&Score) -> f64;
    let pick: [(&str, &str, Pick); 2] = [
        ("holdout_mean", "mean held-out position error (m)", |s| {
            s.mean
        }),
        ("holdout_end", "position error at the window end (m)", |s| {
            s.end
        }),
    ];
    for (stem, y_label, value) in pick {
        let series: Vec<Series> = kinds
            .iter()
            .map(|&(f, n)| Series {
                label: format!("{} ({})", f.name(), n.name()),
                points: e
                    .scores
                    .iter()
                    .filter(|s| s.filter == f && s.noise == n && value(s).is_finite())
                    .map(|s| (s.holdout, value(s)))
                    .collect(),
                color: color(f),
                dashed: n == NoiseSource::Scenario,
            })
            .collect();
        chart(
            &dir.join(stem),
            title,
            "hold-out length H (s)",
            y_label,
            &series,
            &[],
            &[],
            false,
        )?;
    }
    Ok(())
}
