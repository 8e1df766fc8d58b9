//! Does estimating slip pay on a robot? (`wmr evaluate`.)
//!
//! The log's absolute pose readings (the camera pose and the heading) are
//! removed in hold-out windows of `H` seconds, one every `every` seconds
//! from `offset`; each filter then runs causally over the log, and its
//! filtered pose is compared inside the windows with the truth (the
//! `truth.csv` of `--export-log`, or any pose CSV with `t, x, y, theta`).
//! The slip-blind filter is the same filter with the slip states frozen at
//! zero: what the robot's odometry alone gives between pose readings.
//!
//! For every filter, noise (the scenario's, and the noise [`tune`] fits
//! on the log with the longest windows removed, so no held-out reading is
//! ever seen) and `H`, a [`Score`] gives the held-out position error (the
//! mean over held-out rows, the mean at the windows' ends, the max), the
//! fraction of held-out rows whose pose NEES lies inside the 95 % χ²₃
//! bound, and the position error at the rows where a pose was fused.

use std::io::Read;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use wmr_scenario::{Estimator, Quantity, Scenario, ScenarioError};

use crate::error::LogError;
use crate::estimate::{Online, TuneOptions, Tuned, log_scenario, tune};
use crate::problem::{LogProblem, Unfit};
use crate::robotlog::{Channel, MAX_LOG_ROWS, RobotLog};

/// The 95 % quantile of χ² with 3 degrees of freedom (the pose NEES bound).
pub const CHI2_3_95: f64 = 7.814_727_903_251_178;

/// A truth trajectory: poses at increasing times.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PoseTruth {
    /// Times (s), strictly increasing.
    pub t: Vec<f64>,
    /// `[x, y, θ]` at each time.
    pub pose: Vec<[f64; 3]>,
}

impl PoseTruth {
    /// Read a truth CSV: any file with the columns `t`, `x`, `y`, `theta`
    /// (others, such as the slip columns of `truth.csv`, are ignored;
    /// lines starting with `#` are comments).
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Io`] if it cannot be read; otherwise as
    /// [`parse`](Self::parse).
    pub fn read(path: &Path) -> Result<Self, LogError> {
        let file =
            std::fs::File::open(path).map_err(|e| LogError::from(ScenarioError::io(path, e)))?;
        Self::parse(std::io::BufReader::new(file), &path.display().to_string())
    }

    /// Parse a truth CSV from `input`; errors name `name` and the line.
    ///
    /// # Errors
    ///
    /// [`LogError::BadLog`]: a missing column, a field that is not a
    /// finite number, a time that does not increase, no rows;
    /// [`ScenarioError::TooLarge`] above [`MAX_LOG_ROWS`] rows.
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_logs::evaluate::PoseTruth;
    /// let t = PoseTruth::parse("t,x,y,theta,extra\n0,0,0,3.1,9\n1,1,0,-3.1,9\n".as_bytes(), "truth.csv")?;
    /// let p = t.at(0.5).unwrap();
    /// assert_eq!(p[0], 0.5);
    /// // The heading is interpolated the short way round, through π.
    /// assert!(p[2].abs() > 3.14);
    /// assert!(t.at(1.5).is_none());
    /// # Ok::<(), wmr_logs::LogError>(())
    /// ```
    pub fn parse<R: Read>(input: R, name: &str) -> Result<Self, LogError> {
        let bad = |line: u64, problem| LogError::BadLog {
            path: name.to_string(),
            line,
            problem,
        };
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(input);
        let header = reader
            .headers()
            .map_err(|e| bad(1, LogProblem::NotATruthRow).with_csv(e))?
            .clone();
        let mut at = [0usize; 4];
        for (slot, column) in at.iter_mut().zip(["t", "x", "y", "theta"]) {
            *slot = header
                .iter()
                .position(|h| h == column)
                .ok_or_else(|| bad(1, LogProblem::MissingColumn { column }))?;
        }
        let mut out = Self::default();
        for record in reader.records() {
            let record = record.map_err(|e| bad(0, LogProblem::NotATruthRow).with_csv(e))?;
            let line = record.position().map_or(0, |p| p.line());
            let mut v = [0.0; 4];
            for (d, &i) in v.iter_mut().zip(&at) {
                let field = record.get(i).unwrap_or("");
                *d = field.parse::<f64>().map_err(|_| {
                    bad(
                        line,
                        LogProblem::NotANumber {
                            column: header[i].to_string(),
                            value: field.to_string(),
                        },
                    )
                })?;
                if !d.is_finite() {
                    let column = header[i].to_string();
                    return Err(bad(line, LogProblem::NotFinite { column, value: *d }));
                }
            }
            if let Some(&previous) = out.t.last().filter(|&&p| !(v[0] > p)) {
                return Err(bad(
                    line,
                    LogProblem::TimeNotIncreasing { t: v[0], previous },
                ));
            }
            if out.t.len() == MAX_LOG_ROWS {
                return Err(LogError::from(ScenarioError::TooLarge {
                    what: Quantity::LogRows,
                    requested: MAX_LOG_ROWS as u128 + 1,
                    limit: MAX_LOG_ROWS as u128,
                }));
            }
            out.t.push(v[0]);
            out.pose.push([v[1], v[2], v[3]]);
        }
        if out.t.is_empty() {
            return Err(bad(2, LogProblem::NoRows));
        }
        Ok(out)
    }

    /// The pose at time `t`, linear between the two nearest rows (the
    /// heading along the shorter arc); `None` outside the truth's span.
    pub fn at(&self, t: f64) -> Option<[f64; 3]> {
        let (first, last) = (*self.t.first()?, *self.t.last()?);
        if !(t >= first && t <= last) {
            return None;
        }
        let j = self.t.partition_point(|&s| s <= t);
        if j == 0 || self.t[j - 1] == t {
            return Some(self.pose[j.max(1) - 1]);
        }
        let (a, b) = (&self.pose[j - 1], &self.pose[j]);
        let w = (t - self.t[j - 1]) / (self.t[j] - self.t[j - 1]);
        let dth = wmr_slip::wrap_angle(b[2] - a[2]);
        Some([
            a[0] + w * (b[0] - a[0]),
            a[1] + w * (b[1] - a[1]),
            wmr_slip::wrap_angle(a[2] + w * dth),
        ])
    }
}

impl LogError {
    /// A CSV reader's error in place of the problem, where it says more.
    fn with_csv(self, e: csv::Error) -> Self {
        match (self, e.kind()) {
            (LogError::BadLog { path, .. }, csv::ErrorKind::Utf8 { .. }) => LogError::BadLog {
                path,
                line: e.position().map_or(0, |p| p.line()),
                problem: LogProblem::NotUtf8,
            },
            (other, _) => other,
        }
    }
}

/// Where the hold-out windows lie: one of `H` seconds every `every`
/// seconds, the first `offset` seconds after the log's start.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HoldOut {
    /// The period of the windows (s), > 0.
    pub every: f64,
    /// The start of the first window after the log's start (s), ≥ 0.
    pub offset: f64,
}

impl Default for HoldOut {
    /// A window every 20 s, the first 10 s in.
    fn default() -> Self {
        Self {
            every: 20.0,
            offset: 10.0,
        }
    }
}

impl HoldOut {
    /// The windows `[a, a + h)` of length `h` within `[t0, t1]` (each
    /// window ends before `t1`, so it is held out whole).
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_logs::evaluate::HoldOut;
    /// let w = HoldOut { every: 20.0, offset: 10.0 }.windows(0.0, 65.0, 3.0);
    /// assert_eq!(w, vec![(10.0, 13.0), (30.0, 33.0), (50.0, 53.0)]);
    /// ```
    pub fn windows(&self, t0: f64, t1: f64, h: f64) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        if !(self.every > 0.0 && h > 0.0 && self.offset >= 0.0) {
            return out;
        }
        let mut k = 0u32;
        loop {
            let a = t0 + self.offset + f64::from(k) * self.every;
            if a + h > t1 {
                return out;
            }
            out.push((a, a + h));
            k += 1;
        }
    }
}

/// The window a time lies in, if any.
fn window_of(windows: &[(f64, f64)], t: f64) -> Option<usize> {
    let j = windows.partition_point(|w| w.0 <= t);
    (j > 0 && t < windows[j - 1].1).then(|| j - 1)
}

/// The log with its absolute readings (pose and heading) removed inside
/// `windows`.
pub fn hold_out(log: &RobotLog, windows: &[(f64, f64)]) -> RobotLog {
    let mut out = log.clone();
    for s in &mut out.samples {
        if window_of(windows, s.t).is_some() {
            s.readings[Channel::Pose.index()] = None;
            s.readings[Channel::Heading.index()] = None;
        }
    }
    out
}

/// The slip-blind form of a scenario's filter: the slip states frozen at
/// zero (`P₀` and `Q` of the slip ≈ 0), so the pose follows the odometry
/// alone between readings.
pub fn slip_blind(sc: &Scenario) -> Scenario {
    let mut out = sc.clone();
    let e = &mut out.estimator;
    for i in 3..6 {
        e.p0[i] = 1e-12;
        e.q[i] = 0.0;
    }
    e.initial_slip = wmr_slip::SlipParams::NONE;
    out
}

/// Whose noise a filter runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseSource {
    /// The scenario's `q` and sensor noise.
    Scenario,
    /// The noise [`tune`] fits on the log with the longest windows held
    /// out.
    Tuned,
}

impl NoiseSource {
    /// The name in tables.
    pub fn name(self) -> &'static str {
        match self {
            NoiseSource::Scenario => "scenario",
            NoiseSource::Tuned => "tuned",
        }
    }
}

/// One filter's result at one hold-out length.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Score {
    /// The filter ([`Estimator::SlipBlind`]: the slip-blind filter),
    /// written by its command-line name.
    #[serde(serialize_with = "by_name")]
    pub filter: Estimator,
    /// Whose noise it ran with.
    pub noise: NoiseSource,
    /// The hold-out length `H` (s).
    pub holdout: f64,
    /// Windows scored.
    pub windows: usize,
    /// Held-out rows scored.
    pub steps: usize,
    /// Mean position error over held-out rows (m).
    pub mean: f64,
    /// Mean position error at the windows' last rows (m).
    pub end: f64,
    /// Largest held-out position error (m).
    pub max: f64,
    /// Fraction of held-out rows whose pose NEES ≤ [`CHI2_3_95`].
    pub consistent: f64,
    /// Mean position error at the rows where a pose reading was fused (m).
    pub fused: f64,
}

fn by_name<S: serde::Serializer>(e: &Estimator, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(e.name())
}

/// Options of [`evaluate`].
#[derive(Clone, Debug, PartialEq)]
pub struct EvaluateOptions {
    /// The hold-out lengths `H` (s).
    pub holdouts: Vec<f64>,
    /// Where the windows lie.
    pub windows: HoldOut,
    /// The slip-aware filters to run (the slip-blind one always runs).
    pub filters: Vec<Estimator>,
    /// How to fit the tuned noise; `None`: the scenario's noise only.
    pub tune: Option<TuneOptions>,
}

impl Default for EvaluateOptions {
    /// `H` ∈ {1, 3, 10} s, [`HoldOut::default`], the UKF and every
    /// adaptive scheme, tuning with at most 1500 iterations.
    fn default() -> Self {
        Self {
            holdouts: vec![1.0, 3.0, 10.0],
            windows: HoldOut::default(),
            filters: Estimator::FILTERS.to_vec(),
            tune: Some(TuneOptions {
                max_iterations: 1500,
                ..TuneOptions::default()
            }),
        }
    }
}

/// What [`evaluate`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// One score per filter, noise and hold-out length.
    pub scores: Vec<Score>,
    /// The fitted noise of the slip-aware and the slip-blind filter.
    pub tuned: Option<(Tuned, Tuned)>,
}

impl Evaluation {
    /// The score of `filter` with `noise` at `holdout`.
    pub fn score(&self, filter: Estimator, noise: NoiseSource, holdout: f64) -> Option<&Score> {
        self.scores
            .iter()
            .find(|s| s.filter == filter && s.noise == noise && s.holdout == holdout)
    }

    /// The scores as a Markdown table: a row per filter and noise, the
    /// held-out mean / window end / max position error (m) and the
    /// consistent fraction for each hold-out length, and the error at the
    /// fused steps.
    pub fn markdown(&self) -> String {
        let mut hs: Vec<f64> = Vec::new();
        let mut rows: Vec<(Estimator, NoiseSource)> = Vec::new();
        for s in &self.scores {
            if !hs.contains(&s.holdout) {
                hs.push(s.holdout);
            }
            if !rows.contains(&(s.filter, s.noise)) {
                rows.push((s.filter, s.noise));
            }
        }
        let mut out = String::from("| filter | noise |");
        for h in &hs {
            out.push_str(&format!(" H = {h} s: mean / end / max (m), NEES in 95 % |"));
        }
        out.push_str(" fused-step error (m) |\n|---|---|");
        out.push_str(&"---|".repeat(hs.len() + 1));
        out.push('\n');
        for (f, n) in rows {
            out.push_str(&format!("| {} | {} |", f.name(), n.name()));
            let mut fused = f64::NAN;
            for &h in &hs {
                match self.score(f, n, h) {
                    Some(s) => {
                        fused = s.fused;
                        out.push_str(&format!(
                            " {:.3} / {:.3} / {:.3}, {:.0} % |",
                            s.mean,
                            s.end,
                            s.max,
                            100.0 * s.consistent
                        ));
                    }
                    None => out.push_str(" — |"),
                }
            }
            out.push_str(&format!(" {fused:.4} |\n"));
        }
        out
    }

    /// Write the scores as CSV.
    ///
    /// # Errors
    ///
    /// The writer's error.
    pub fn write_csv<W: std::io::Write>(&self, w: W) -> Result<(), csv::Error> {
        let mut c = csv::Writer::from_writer(w);
        for s in &self.scores {
            c.serialize(s)?;
        }
        c.flush()?;
        Ok(())
    }
}

/// Per-row sums of one run.
#[derive(Default)]
struct Tally {
    steps: usize,
    sum: f64,
    max: f64,
    inside: usize,
    ends: Vec<(usize, f64)>,
    fused_sum: f64,
    fused_n: usize,
}

impl Tally {
    fn held(&mut self, window: usize, err: f64, nees: f64) {
        self.steps += 1;
        self.sum += err;
        self.max = self.max.max(err);
        self.inside += usize::from(nees <= CHI2_3_95);
        match self.ends.last_mut() {
            Some(last) if last.0 == window => last.1 = err,
            _ => self.ends.push((window, err)),
        }
    }

    fn score(&self, filter: Estimator, noise: NoiseSource, holdout: f64) -> Score {
        let ratio = |a: f64, n: usize| if n == 0 { f64::NAN } else { a / n as f64 };
        let end_sum: f64 = self.ends.iter().map(|e| e.1).sum();
        Score {
            filter,
            noise,
            holdout,
            windows: self.ends.len(),
            steps: self.steps,
            mean: ratio(self.sum, self.steps),
            end: ratio(end_sum, self.ends.len()),
            max: self.max,
            consistent: ratio(self.inside as f64, self.steps),
            fused: ratio(self.fused_sum, self.fused_n),
        }
    }
}

/// The position error and the pose NEES of a filtered state against the
/// truth.
fn errors(
    x: &nalgebra::SVector<f64, 6>,
    p: &nalgebra::SMatrix<f64, 6, 6>,
    truth: &[f64; 3],
) -> (f64, f64) {
    let e = Vector3::new(
        x[0] - truth[0],
        x[1] - truth[1],
        wmr_slip::wrap_angle(x[2] - truth[2]),
    );
    let pp: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    let nees = match pp.cholesky() {
        Some(c) => e.dot(&c.solve(&e)),
        None => f64::INFINITY,
    };
    (e.xy().norm(), nees)
}

/// One causal run of `kind` (on `sc`, already the log's scenario) over the
/// held-out log, scored against the truth.
fn run(
    kind: Estimator,
    sc: &Scenario,
    channels: &[Channel],
    log: &RobotLog,
    truth: &PoseTruth,
    windows: &[(f64, f64)],
) -> Result<Tally, LogError> {
    let mut online = Online::of_log_scenario(kind, sc, channels)?;
    let mut tally = Tally::default();
    for s in &log.samples {
        let step = online.step(s)?;
        let Some(true_pose) = truth.at(s.t) else {
            continue;
        };
        let (err, nees) = errors(&step.rts.mean, &step.rts.cov, &true_pose);
        match window_of(windows, s.t) {
            Some(w) => tally.held(w, err, nees),
            None if s.reading(Channel::Pose).is_some() && step.fused > 0 => {
                tally.fused_sum += err;
                tally.fused_n += 1;
            }
            None => {}
        }
    }
    Ok(tally)
}

/// Each noise source with its slip-aware and slip-blind scenarios.
type Noises = Vec<(NoiseSource, Scenario, Scenario)>;

/// The slip-aware and the slip-blind scenarios with each noise source, and
/// the fitted noise.
fn noises(
    sc: &Scenario,
    log: &RobotLog,
    opts: &EvaluateOptions,
    t_span: (f64, f64),
    progress: &mut dyn FnMut(usize),
) -> Result<(Noises, Option<(Tuned, Tuned)>), LogError> {
    let blind = slip_blind(sc);
    let mut out = vec![(NoiseSource::Scenario, sc.clone(), blind.clone())];
    let Some(t) = opts.tune else {
        return Ok((out, None));
    };
    let longest = opts.holdouts.iter().copied().fold(0.0, f64::max);
    let tune_log = hold_out(log, &opts.windows.windows(t_span.0, t_span.1, longest));
    let aware = tune(sc, &tune_log, t, progress)?;
    let frozen = TuneOptions {
        fit_slip_noise: false,
        ..t
    };
    let blind_tuned = tune(&blind, &tune_log, frozen, progress)?;
    out.push((
        NoiseSource::Tuned,
        aware.apply(sc),
        blind_tuned.apply(&blind),
    ));
    Ok((out, Some((aware, blind_tuned))))
}

/// Hold out the pose readings of `log` in windows, run every filter of
/// `opts` and the slip-blind filter over it with each noise, and score
/// their filtered poses against `truth` (see the [module](self) docs).
///
/// `progress` is called with the number of runs (and tuning passes) done.
///
/// # Errors
///
/// As [`estimate`](crate::estimate::estimate) and [`tune`];
/// [`LogError::Unfit`] if the log has no pose channel to hold out, or no
/// window fits in it.
///
/// # Example
///
/// ```
/// use wmr_logs::evaluate::{evaluate, EvaluateOptions, NoiseSource, PoseTruth};
/// use wmr_logs::simulate_with_log;
/// use wmr_scenario::{Estimator, Scenario};
/// let sc = Scenario::builtin("paper-line")?;
/// let (run, log) = simulate_with_log(&sc, Estimator::Ukf, 0)?;
/// let truth = PoseTruth {
///     t: run.rows.iter().map(|r| r.t).collect(),
///     pose: run.rows.iter().map(|r| [r.x, r.y, r.theta]).collect(),
/// };
/// let opts = EvaluateOptions {
///     holdouts: vec![1.0],
///     windows: wmr_logs::evaluate::HoldOut { every: 5.0, offset: 2.0 },
///     filters: vec![Estimator::Ukf],
///     tune: None,
/// };
/// let e = evaluate(&sc, &log, &truth, &opts, &mut |_| {})?;
/// let blind = e.score(Estimator::SlipBlind, NoiseSource::Scenario, 1.0).unwrap();
/// let ukf = e.score(Estimator::Ukf, NoiseSource::Scenario, 1.0).unwrap();
/// assert_eq!(ukf.windows, 4);
/// // On the paper's slipping robot, estimating the slip pays.
/// assert!(ukf.mean < blind.mean);
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
///
/// # References
///
/// Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with Applications
/// to Tracking and Navigation*, Wiley 2001, §5.4 (NEES consistency).
pub fn evaluate(
    sc: &Scenario,
    log: &RobotLog,
    truth: &PoseTruth,
    opts: &EvaluateOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<Evaluation, LogError> {
    let log = &*log.in_wheel_speeds(&sc.robot);
    if !log.channels.contains(&Channel::Pose) {
        return Err(LogError::Unfit(Unfit::NothingToHoldOut));
    }
    let span = match (log.samples.first(), log.samples.last()) {
        (Some(a), Some(b)) => (a.t, b.t),
        _ => return Err(LogError::Unfit(Unfit::NothingToHoldOut)),
    };
    let (noises, tuned) = noises(sc, log, opts, span, progress)?;
    let mut scores = Vec::new();
    let mut done = 0;
    for &h in &opts.holdouts {
        let windows = opts.windows.windows(span.0, span.1, h);
        if windows.is_empty() {
            return Err(LogError::Unfit(Unfit::NothingToHoldOut));
        }
        let held = hold_out(log, &windows);
        for (noise, aware, blind) in &noises {
            let runs = std::iter::once((Estimator::SlipBlind, blind))
                .chain(opts.filters.iter().map(|&k| (k, aware)));
            for (kind, s) in runs {
                let (s2, channels) = log_scenario(s, &held)?;
                let as_kind = if kind == Estimator::SlipBlind {
                    Estimator::Ukf
                } else {
                    kind
                };
                let tally = run(as_kind, &s2, &channels, &held, truth, &windows).map_err(|e| {
                    LogError::Evaluation {
                        filter: kind,
                        noise: noise.name(),
                        holdout: h,
                        cause: Box::new(e),
                    }
                })?;
                scores.push(tally.score(kind, *noise, h));
                done += 1;
                progress(done);
            }
        }
    }
    Ok(Evaluation { scores, tuned })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_and_hold_out_remove_only_absolute_readings_inside() {
        let text = "t,omega_l,omega_r,x,y,theta,heading,vx,vy,vtheta\n\
                    0,1,1,0,0,0,0,1,0,0\n1,1,1,0,0,0,0,1,0,0\n2,1,1,0,0,0,0,1,0,0\n3,1,1,0,0,0,0,1,0,0\n";
        let log = RobotLog::parse(text.as_bytes(), "l").unwrap();
        let w = HoldOut {
            every: 10.0,
            offset: 1.0,
        }
        .windows(0.0, 3.0, 2.0);
        assert_eq!(w, vec![(1.0, 3.0)]);
        let held = hold_out(&log, &w);
        let has = |i: usize, c| held.samples[i].reading(c).is_some();
        assert!(has(0, Channel::Pose) && has(3, Channel::Pose));
        assert!(!has(1, Channel::Pose) && !has(2, Channel::Heading));
        assert!(has(1, Channel::Velocity) && has(2, Channel::Velocity));
        assert_eq!(window_of(&w, 3.0), None);
        assert_eq!(window_of(&w, 1.0), Some(0));
    }

    #[test]
    fn the_nees_bound_is_the_chi_square_quantile() {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        let q = ChiSquared::new(3.0).unwrap().inverse_cdf(0.95);
        approx::assert_relative_eq!(q, CHI2_3_95, max_relative = 1e-9);
    }

    #[test]
    fn errors_are_the_distance_and_the_mahalanobis_norm() {
        let mut x = nalgebra::SVector::<f64, 6>::zeros();
        x[0] = 3.0;
        x[1] = 4.0;
        let p = nalgebra::SMatrix::<f64, 6, 6>::identity() * 4.0;
        let (e, nees) = errors(&x, &p, &[0.0, 0.0, 0.0]);
        assert_eq!(e, 5.0);
        approx::assert_relative_eq!(nees, 25.0 / 4.0, epsilon = 1e-12);
    }

    #[test]
    fn bad_truth_files_name_their_line() {
        for (text, line) in [
            ("t,x,y\n0,0,0\n", 1),
            ("t,x,y,theta\n0,0,0,0\n0,1,1,1\n", 3),
            ("t,x,y,theta\n0,0,zero,0\n", 2),
            ("t,x,y,theta\n", 2),
        ] {
            match PoseTruth::parse(text.as_bytes(), "truth.csv") {
                Err(LogError::BadLog { line: l, .. }) => assert_eq!(l, line, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
