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
}

impl ErrorStats {
    fn of(err: impl Iterator<Item = f64>) -> Self {
        let (mut max, mut sa, mut s, mut s2, mut n) = (0.0f64, 0.0, 0.0, 0.0, 0usize);
        for e in err {
            max = max.max(e.abs());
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
    /// whenever the robot is outside the detection regions (or within the
    /// part of the run before the first detection, of its peak ‖e‖:
    /// `metrics.settle_reference`); `None`: never.
    pub settling_time_fraction: Option<f64>,
    /// The same with the absolute band `settle_abs`.
    pub settling_time_abs: Option<f64>,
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

fn settling(rows: &[LogRow], band: f64) -> Option<f64> {
    let mut last_bad = None;
    for (k, r) in rows.iter().enumerate() {
        if r.region == Region::Outside && r.e1.hypot(r.e2) > band {
            last_bad = Some(k);
        }
    }
    match last_bad {
        None => Some(0.0),
        Some(k) if k + 1 < rows.len() => Some(rows[k + 1].t),
        Some(_) => None,
    }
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
                let end = rows
                    .iter()
                    .position(|r| r.region != Region::Outside)
                    .unwrap_or(rows.len());
                let w = &rows[..end];
                (w, w.iter().map(|r| r.e1.hypot(r.e2)).fold(0.0, f64::max))
            }
        };
        let n = rows.len().max(1) as f64;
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
            settling_time_fraction: settling(window, sc.metrics.settle_fraction * band_of),
            settling_time_abs: settling(window, sc.metrics.settle_abs),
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
