//! Metrics of one run, and their Monte-Carlo aggregates.

use serde::Serialize;

use crate::config::{Scenario, SettleReference};
use crate::runlog::{LogRow, Region, RunLog};

/// Error statistics of one estimated slip parameter against one truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorStats {
    /// `max_k |ê_k − e_k|`.
    pub max_abs: f64,
    /// `mean_k |ê_k − e_k|`.
    pub mean_abs: f64,
    /// `mean_k (ê_k − e_k)`.
    pub signed_mean: f64,
    /// `√(mean_k (ê_k − e_k)²)`.
    pub rmse: f64,
    /// `max_k (ê_k − e_k)`: the largest overestimate.
    pub max_over: f64,
    /// `max_k (e_k − ê_k)`: the largest underestimate.
    pub max_under: f64,
}

impl ErrorStats {
    fn of(err: impl Iterator<Item = f64>) -> Self {
        let (mut max, mut sa, mut s, mut s2, mut n) = (0.0f64, 0.0, 0.0, 0.0, 0usize);
        let (mut over, mut under) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for e in err {
            max = max.max(e.abs());
            over = over.max(e);
            under = under.max(-e);
            sa += e.abs();
            s += e;
            s2 += e * e;
            n += 1;
        }
        let n = n.max(1) as f64;
        Self {
            max_abs: max,
            mean_abs: sa / n,
            signed_mean: s / n,
            rmse: (s2 / n).sqrt(),
            // No samples: 0, as the other statistics.
            max_over: if over.is_finite() { over } else { 0.0 },
            max_under: if under.is_finite() { under } else { 0.0 },
        }
    }
}

/// Errors of one slip parameter against the noise-free nominal slip and
/// against the noisy true slip the plant used.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ParamErrors {
    /// Against the nominal (noise-free) profile.
    pub vs_nominal: ErrorStats,
    /// Against the noisy truth.
    pub vs_truth: ErrorStats,
}

/// Smoothness of one wheel's command sequence `ω(k)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WheelSmoothness {
    /// `mean_k |ω(k+1) − ω(k)|` (rad/s per step).
    pub mean_abs_step: f64,
    /// `max_k |ω(k+1) − ω(k)|` (rad/s per step).
    pub max_abs_step: f64,
    /// Total variation `Σ_k |ω(k+1) − ω(k)|` (rad/s).
    pub total_variation: f64,
}

impl WheelSmoothness {
    fn of(w: impl Iterator<Item = f64>) -> Self {
        let (mut prev, mut sum, mut max, mut n) = (None::<f64>, 0.0f64, 0.0f64, 0usize);
        for x in w {
            if let Some(p) = prev {
                let d = (x - p).abs();
                sum += d;
                max = max.max(d);
                n += 1;
            }
            prev = Some(x);
        }
        Self {
            mean_abs_step: sum / n.max(1) as f64,
            max_abs_step: max,
            total_variation: sum,
        }
    }
}

/// Control quality of one run: smoothness of the wheel commands (what the
/// controller asks the motors for) and of the wheels' actual speeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ControlQuality {
    /// The left wheel's commands.
    pub command_left: WheelSmoothness,
    /// The right wheel's commands.
    pub command_right: WheelSmoothness,
    /// The left wheel's actual speed (equal to the command with the ideal
    /// actuator).
    pub actual_left: WheelSmoothness,
    /// The right wheel's actual speed.
    pub actual_right: WheelSmoothness,
    /// The larger of the two wheels' mean |Δω| of the commands.
    pub mean_abs_step: f64,
    /// The larger of the two wheels' max |Δω| of the commands.
    pub max_abs_step: f64,
}

/// Every metric of one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Estimator.
    pub filter: String,
    /// Seed.
    pub seed: u64,
    /// i_L estimation errors.
    pub i_l: ParamErrors,
    /// i_R estimation errors.
    pub i_r: ParamErrors,
    /// δ estimation errors.
    pub delta: ParamErrors,
    /// Smallest elliptical distance d_ro of the true robot to an obstacle.
    pub min_distance: f64,
    /// Whether the true robot ever had d_ro ≤ l.
    pub collided: bool,
    /// Time (s) the true robot spent inside a detection region.
    pub time_in_detection: f64,
    /// RMSE of the position error ‖(e₁, e₂)‖ over the steps outside every
    /// detection region.
    pub tracking_rmse_outside: f64,
    /// Position error at the last step (m).
    pub final_position_error: f64,
    /// First time after which ‖e‖ stays within `settle_fraction · ‖e(0)‖`
    /// whenever the robot is outside the detection regions, for at least
    /// `settle_dwell` before the end (or within the
    /// part of the run before the first detection, of its peak ‖e‖:
    /// `metrics.settle_reference`); `None`: never.
    pub settling_time_fraction: Option<f64>,
    /// The same with the absolute band `settle_abs`.
    pub settling_time_abs: Option<f64>,
    /// The settling claim read every way (R25): the true, estimated and
    /// measured position error against the initial-error, disturbance and
    /// absolute bands, before the obstacle, each held for `settle_dwell`.
    pub settling: Vec<SettlingReading>,
    /// The relative band itself (m): `settle_fraction` times the initial
    /// (or peak) error.
    pub settle_band: f64,
    /// Mean position error ‖(e₁, e₂)‖ over the last 2 s of the run (m), the
    /// estimation error included (the truth is used).
    pub tracking_error_last_2s: f64,
    /// `Σ (ω_L² + ω_R²) T_s` of the wheel commands (rad²/s).
    pub control_effort: f64,
    /// Smoothness of the wheel commands and speeds.
    pub control: ControlQuality,
    /// Fraction of steps with a saturated wheel.
    pub saturation_fraction: f64,
    /// Steps at which the estimated pose was inside an avoidance region.
    pub estimate_collisions: usize,
    /// Time (s) the reference was frozen.
    pub time_frozen: f64,
}

/// Which position a settling error is measured on (R25: the paper's
/// hardware could only see the camera's pose or the filter's estimate).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorSource {
    /// The true pose (only a simulation has it).
    Truth,
    /// The filter's estimate.
    Estimate,
    /// The position reading (the camera's), at the steps that have one.
    Measurement,
}

impl ErrorSource {
    /// All three, in table order.
    pub const ALL: [ErrorSource; 3] = [Self::Truth, Self::Estimate, Self::Measurement];

    /// The position error `‖p − p_r‖` of a row, if this source has one there.
    pub fn error(self, r: &LogRow) -> Option<f64> {
        match self {
            Self::Truth => Some(r.e1.hypot(r.e2)),
            Self::Estimate => Some((r.est_x - r.ref_x).hypot(r.est_y - r.ref_y)),
            Self::Measurement => Some((r.meas_x? - r.ref_x).hypot(r.meas_y? - r.ref_y)),
        }
    }
}

/// What a settling band is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BandKind {
    /// `settle_fraction` of the true initial error, where there is one
    /// (at least `settle_abs`).
    InitialError,
    /// `settle_fraction` of the disturbance's peak: the largest true error
    /// from the first step on a terrain patch to the obstacle.
    Disturbance,
    /// The absolute `settle_abs`.
    Absolute,
    /// The absolute `settle_abs_fine`.
    AbsoluteFine,
}

impl BandKind {
    /// All four, in table order.
    pub const ALL: [BandKind; 4] = [
        Self::InitialError,
        Self::Disturbance,
        Self::Absolute,
        Self::AbsoluteFine,
    ];
}

/// One reading of the settling claim: an error source, a band, and when
/// the error settled into it for good before the obstacle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SettlingReading {
    /// What the error is measured on.
    pub source: ErrorSource,
    /// What the band is.
    pub band_kind: BandKind,
    /// The band (m); none where the run has no such band (no initial
    /// error, no terrain patch).
    pub band: Option<f64>,
    /// The settling time (s); none: the band is undefined or never held
    /// for the dwell.
    pub time: Option<f64>,
}

/// The first sample time after which every sample `(t, ‖e‖)` is within
/// `band`, provided that stretch lasts at least `dwell` before `end` (the
/// time of the last step measured): `Some(t₀)` when no sample is outside;
/// `None` when the error never stays inside for the dwell, including a
/// run that only enters the band on its last samples.
///
/// # Example
///
/// ```
/// use wmr_scenario::settling;
/// let e = [(0.0, 1.0), (1.0, 0.5), (2.0, 0.01), (3.0, 0.01), (4.0, 0.01)];
/// assert_eq!(settling(e.iter().copied(), 0.1, 1.5, 4.0), Some(2.0));
/// // Inside for 2 s only: not settled with a dwell of 3 s.
/// assert_eq!(settling(e.iter().copied(), 0.1, 3.0, 4.0), None);
/// ```
pub fn settling(
    samples: impl Iterator<Item = (f64, f64)>,
    band: f64,
    dwell: f64,
    end: f64,
) -> Option<f64> {
    let mut entered = None;
    for (t, e) in samples {
        if !(e <= band) {
            entered = None;
        } else if entered.is_none() {
            entered = Some(t);
        }
    }
    let since = entered?;
    (end - since >= dwell - 1e-9).then_some(since)
}

/// The rows before the robot first enters a detection region.
fn before_obstacle(rows: &[LogRow]) -> &[LogRow] {
    let end = rows
        .iter()
        .position(|r| r.region != Region::Outside)
        .unwrap_or(rows.len());
    &rows[..end]
}

/// The settling readings of a run: every source against every band, over
/// the part of the run before the obstacle.
fn settling_readings(sc: &Scenario, rows: &[LogRow]) -> Vec<SettlingReading> {
    let m = &sc.metrics;
    let w = before_obstacle(rows);
    let end = w.last().map_or(0.0, |r| r.t);
    let e0 = rows.first().map_or(0.0, |r| r.e1.hypot(r.e2));
    let patch = w.iter().position(|r| r.on_patch);
    let peak = patch.map(|k| w[k..].iter().map(|r| r.e1.hypot(r.e2)).fold(0.0, f64::max));
    let band_of = |kind| match kind {
        BandKind::InitialError => (e0 >= m.settle_abs).then_some(m.settle_fraction * e0),
        BandKind::Disturbance => peak.map(|p| m.settle_fraction * p),
        BandKind::Absolute => Some(m.settle_abs),
        BandKind::AbsoluteFine => Some(m.settle_abs_fine),
    };
    let mut out = Vec::with_capacity(12);
    for source in ErrorSource::ALL {
        for band_kind in BandKind::ALL {
            let band = band_of(band_kind);
            let samples = w.iter().filter_map(|r| Some((r.t, source.error(r)?)));
            let time = band.and_then(|b| settling(samples, b, m.settle_dwell, end));
            out.push(SettlingReading {
                source,
                band_kind,
                band,
                time,
            });
        }
    }
    out
}

/// The settling time of the true error outside the detection regions.
fn settling_outside(rows: &[LogRow], band: f64, dwell: f64) -> Option<f64> {
    let end = rows.last().map_or(0.0, |r| r.t);
    let outside = rows.iter().filter(|r| r.region == Region::Outside);
    settling(outside.map(|r| (r.t, r.e1.hypot(r.e2))), band, dwell, end)
}

impl Metrics {
    /// Compute the metrics of a run.
    pub fn of(sc: &Scenario, log: &RunLog) -> Self {
        let rows = &log.rows;
        let param = |est: fn(&LogRow) -> f64, nom: fn(&LogRow) -> f64, tru: fn(&LogRow) -> f64| {
            ParamErrors {
                vs_nominal: ErrorStats::of(rows.iter().map(|r| est(r) - nom(r))),
                vs_truth: ErrorStats::of(rows.iter().map(|r| est(r) - tru(r))),
            }
        };
        let outside: Vec<f64> = rows
            .iter()
            .filter(|r| r.region == Region::Outside)
            .map(|r| r.e1 * r.e1 + r.e2 * r.e2)
            .collect();
        let e0 = rows.first().map_or(0.0, |r| r.e1.hypot(r.e2));
        let (window, band_of) = match sc.metrics.settle_reference {
            SettleReference::InitialError => (&rows[..], e0),
            SettleReference::BeforeObstacle => {
                let w = before_obstacle(rows);
                (w, w.iter().map(|r| r.e1.hypot(r.e2)).fold(0.0, f64::max))
            }
        };
        let n = rows.len().max(1) as f64;
        let dwell = sc.metrics.settle_dwell;
        let last = ((2.0 / sc.ts).round() as usize).clamp(1, rows.len().max(1));
        let tail = &rows[rows.len().saturating_sub(last)..];
        let smooth = |f: fn(&LogRow) -> f64| WheelSmoothness::of(rows.iter().map(f));
        let control = {
            let (cl, cr) = (smooth(|r| r.cmd_omega_l), smooth(|r| r.cmd_omega_r));
            ControlQuality {
                command_left: cl,
                command_right: cr,
                actual_left: smooth(|r| r.omega_l),
                actual_right: smooth(|r| r.omega_r),
                mean_abs_step: cl.mean_abs_step.max(cr.mean_abs_step),
                max_abs_step: cl.max_abs_step.max(cr.max_abs_step),
            }
        };
        Self {
            filter: log.filter.name().to_string(),
            seed: log.seed,
            i_l: param(|r| r.est_i_l, |r| r.nominal_i_l, |r| r.i_l),
            i_r: param(|r| r.est_i_r, |r| r.nominal_i_r, |r| r.i_r),
            delta: param(|r| r.est_delta, |r| r.nominal_delta, |r| r.delta),
            min_distance: rows.iter().map(|r| r.d_ro).fold(f64::INFINITY, f64::min),
            collided: rows.iter().any(|r| r.region == Region::Avoidance),
            time_in_detection: rows
                .iter()
                .filter(|r| r.region == Region::Detection)
                .count() as f64
                * sc.ts,
            tracking_rmse_outside: if outside.is_empty() {
                0.0
            } else {
                (outside.iter().sum::<f64>() / outside.len() as f64).sqrt()
            },
            final_position_error: rows.last().map_or(0.0, |r| r.e1.hypot(r.e2)),
            settling_time_fraction: settling_outside(
                window,
                sc.metrics.settle_fraction * band_of,
                dwell,
            ),
            settling_time_abs: settling_outside(window, sc.metrics.settle_abs, dwell),
            settling: settling_readings(sc, rows),
            settle_band: sc.metrics.settle_fraction * band_of,
            tracking_error_last_2s: tail.iter().map(|r| r.e1.hypot(r.e2)).sum::<f64>()
                / tail.len().max(1) as f64,
            control_effort: rows
                .iter()
                .map(|r| r.cmd_omega_l * r.cmd_omega_l + r.cmd_omega_r * r.cmd_omega_r)
                .sum::<f64>()
                * sc.ts,
            control,
            saturation_fraction: rows.iter().filter(|r| r.saturated).count() as f64 / n,
            estimate_collisions: log.estimate_collisions,
            time_frozen: rows.iter().filter(|r| r.frozen).count() as f64 * sc.ts,
        }
    }
}

/// Mean, standard deviation and 95 % confidence interval of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Number of samples.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub std: f64,
    /// Half-width of the 95 % CI of the mean (Student t).
    pub ci95: f64,
    /// Smallest sample.
    pub min: f64,
    /// Largest sample.
    pub max: f64,
}

/// Two-sided 97.5 % quantile of Student's t with `dof` degrees of freedom.
fn t975(dof: usize) -> f64 {
    // Exact table for small samples, then the Cornish–Fisher expansion.
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if dof == 0 {
        return f64::INFINITY;
    }
    if dof <= 30 {
        return TABLE[dof - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let v = dof as f64;
    z + (z.powi(3) + z) / (4.0 * v)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
}

impl Summary {
    /// Summarise a sample.
    ///
    /// # Example
    ///
    /// ```
    /// let s = wmr_scenario::Summary::of(&[1.0, 2.0, 3.0]);
    /// assert_eq!((s.mean, s.std), (2.0, 1.0));
    /// assert!((s.ci95 - 4.303 / 3f64.sqrt()).abs() < 1e-12);
    /// ```
    pub fn of(xs: &[f64]) -> Self {
        let n = xs.len();
        let mean = xs.iter().sum::<f64>() / n.max(1) as f64;
        let var = if n > 1 {
            xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        let std = var.sqrt();
        Self {
            n,
            mean,
            std,
            ci95: if n > 1 {
                t975(n - 1) * std / (n as f64).sqrt()
            } else {
                f64::INFINITY
            },
            min: xs.iter().copied().fold(f64::INFINITY, f64::min),
            max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The definition read directly: the earliest sample from which every
    /// later sample is inside the band, if that stretch lasts the dwell.
    fn brute(s: &[(f64, f64)], band: f64, dwell: f64, end: f64) -> Option<f64> {
        (0..s.len())
            .find(|&i| s[i..].iter().all(|&(_, e)| e <= band))
            .map(|i| s[i].0)
            .filter(|&t| end - t >= dwell - 1e-9)
    }

    #[test]
    fn a_run_that_enters_the_band_on_its_last_sample_has_not_settled() {
        // The "2 of 100 at 23.40 s" of issue 26: only the last sample
        // before the obstacle is inside.
        let s: Vec<(f64, f64)> = (0..100)
            .map(|k| (0.02 * k as f64, if k < 99 { 0.5 } else { 0.001 }))
            .collect();
        let end = s[99].0;
        assert_eq!(settling(s.iter().copied(), 0.01, 1.0, end), None);
        // Without the dwell it would count (what settling() did before).
        assert_eq!(settling(s.iter().copied(), 0.01, 0.0, end), Some(end));
        // Inside for the last 1 s: settled when it entered.
        let s: Vec<(f64, f64)> = (0..100)
            .map(|k| (0.02 * k as f64, if k < 49 { 0.5 } else { 0.001 }))
            .collect();
        let got = settling(s.iter().copied(), 0.01, 1.0, end).unwrap();
        approx::assert_abs_diff_eq!(got, 0.98, epsilon = 1e-12);
    }

    #[test]
    fn a_nan_error_is_outside_every_band() {
        let s = [(0.0, 0.0), (1.0, f64::NAN), (2.0, 0.0)];
        assert_eq!(settling(s.iter().copied(), 1.0, 0.5, 3.0), Some(2.0));
    }

    proptest! {
        #[test]
        fn settling_agrees_with_its_definition(
            errs in proptest::collection::vec(0.0f64..1.0, 0..60),
            band in 0.0f64..1.0,
            dwell in 0.0f64..1.5,
        ) {
            let s: Vec<(f64, f64)> =
                errs.iter().enumerate().map(|(k, &e)| (0.05 * k as f64, e)).collect();
            let end = s.last().map_or(0.0, |x| x.0);
            prop_assert_eq!(settling(s.iter().copied(), band, dwell, end), brute(&s, band, dwell, end));
        }
    }
}
