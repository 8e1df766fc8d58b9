//! Estimation from a robot's own log: the forward filter of a scenario, the
//! unscented RTS smoother, and maximum-likelihood noise tuning
//! (`wmr estimate`, `wmr tune`; the format is [`crate::robotlog`]).

use std::cell::{Cell, RefCell};

use nalgebra::SVector;
use ukf_core::{RtsStep, UnscentedRts};
use wmr_slip::filter::SlipStateSpace;

use wmr_scenario::{
    Estimator, LogPass, PassScores, Quantity, Scenario, ScenarioError, SensorKind, SensorStream,
    StepFailure, log_pass,
};

use crate::error::LogError;
use crate::problem::{Unfit, stream_kind_name};
use crate::robotlog::{Channel, MAX_LOG_ROWS, RobotLog, Sample};

/// The state's names, in the filter's order (`wmr_slip::filter::idx`).
pub const STATE_NAMES: [&str; 6] = ["x", "y", "theta", "i_r", "i_l", "delta"];

/// One row of `estimate.csv`: the filtered and the smoothed state and
/// their standard deviations at a log row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateRow {
    /// Time (s).
    pub t: f64,
    /// Filtered state `[x, y, θ, i_R, i_L, δ]`.
    pub filtered: [f64; 6],
    /// Filtered standard deviations.
    pub filtered_sd: [f64; 6],
    /// Smoothed state.
    pub smoothed: [f64; 6],
    /// Smoothed standard deviations.
    pub smoothed_sd: [f64; 6],
    /// Readings fused at this row.
    pub fused: usize,
    /// Readings the innovation gate rejected at this row.
    pub gated: usize,
}

impl EstimateRow {
    /// How many values a row has: the columns of [`Estimation::header`].
    pub const WIDTH: usize = 27;

    /// The row's values in the order of [`Estimation::header`] (the counts
    /// as exact small floats).
    pub fn values(&self) -> [f64; Self::WIDTH] {
        let mut v = [0.0; Self::WIDTH];
        v[0] = self.t;
        for (k, block) in [
            &self.filtered,
            &self.filtered_sd,
            &self.smoothed,
            &self.smoothed_sd,
        ]
        .into_iter()
        .enumerate()
        {
            v[1 + 6 * k..7 + 6 * k].copy_from_slice(block);
        }
        v[25] = self.fused as f64;
        v[26] = self.gated as f64;
        v
    }
}

/// The result of [`estimate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Estimation {
    /// One row per log row.
    pub rows: Vec<EstimateRow>,
    /// The innovation log-likelihood `Σ −½(νᵀS⁻¹ν + ln det 2πS)` of every
    /// fused reading.
    pub log_likelihood: f64,
    /// The log's channels, as fused: the filter's own sensor first.
    pub channels: Vec<Channel>,
}

impl Estimation {
    /// The CSV header of [`write_csv`](Self::write_csv).
    pub fn header() -> Vec<String> {
        let mut h = vec!["t".to_string()];
        for prefix in ["filtered_", "filtered_sd_", "smoothed_", "smoothed_sd_"] {
            h.extend(STATE_NAMES.iter().map(|n| format!("{prefix}{n}")));
        }
        h.push("fused".into());
        h.push("gated".into());
        h
    }

    /// Write `estimate.csv` to `w`.
    ///
    /// # Errors
    ///
    /// The writer's error.
    pub fn write_csv<W: std::io::Write>(&self, w: W) -> Result<(), csv::Error> {
        let mut c = csv::Writer::from_writer(w);
        c.write_record(Self::header())?;
        let mut rec: Vec<String> = Vec::with_capacity(EstimateRow::WIDTH);
        for r in &self.rows {
            rec.clear();
            rec.extend(r.values().iter().map(f64::to_string));
            c.write_record(&rec)?;
        }
        c.flush()?;
        Ok(())
    }
}

/// The noise standard deviations a scenario gives a channel, or `None`.
fn channel_std(sc: &Scenario, c: Channel) -> Option<Vec<f64>> {
    let s = &sc.sensors;
    match s.kind {
        SensorKind::MultiRate => s
            .stream
            .iter()
            .find(|st| Channel::of_stream(st.kind) == c)
            .map(|st| st.std.clone()),
        _ => match c {
            Channel::Pose => Some(s.pose_std.to_vec()),
            Channel::Velocity => Some(s.velocity_std.to_vec()),
            Channel::Odometry | Channel::Heading => None,
        },
    }
}

/// The order in which a scenario fuses the channels: its own sensor's
/// first, then its other streams, then the rest in [`Channel::ALL`] order.
fn preference(sc: &Scenario) -> Vec<Channel> {
    let mut order: Vec<Channel> = match sc.sensors.kind {
        SensorKind::Pose | SensorKind::PoseVelocity => vec![Channel::Pose, Channel::Velocity],
        SensorKind::Velocity => vec![Channel::Velocity, Channel::Pose],
        SensorKind::MultiRate => sc
            .sensors
            .stream
            .iter()
            .map(|st| Channel::of_stream(st.kind))
            .collect(),
    };
    for c in Channel::ALL {
        if !order.contains(&c) {
            order.push(c);
        }
    }
    order
}

/// The scenario whose filter a log's pass runs: `sc` with one on-time
/// stream per channel of the log (with the scenario's noise for it), in
/// the scenario's order; and those channels.
///
/// # Errors
///
/// [`LogError::Unfit`] if the log has a channel the scenario gives
/// no noise for, or no channel of three quantities (the filter's own
/// sensor).
pub fn log_scenario(sc: &Scenario, log: &RobotLog) -> Result<(Scenario, Vec<Channel>), LogError> {
    let channels: Vec<Channel> = preference(sc)
        .into_iter()
        .filter(|c| log.channels.contains(c))
        .collect();
    if !channels.iter().any(|c| c.dim() == 3) {
        return Err(LogError::Unfit(Unfit::NoThreeQuantityChannel));
    }
    let mut stream = Vec::with_capacity(channels.len());
    for &c in &channels {
        let std = channel_std(sc, c).ok_or(LogError::Unfit(Unfit::NoNoiseFor(c)))?;
        stream.push(SensorStream {
            kind: c.stream_kind(),
            std,
            rate: None,
            latency: 0.0,
        });
    }
    let mut out = sc.clone();
    out.sensors.kind = SensorKind::MultiRate;
    out.sensors.stream = stream;
    Ok((out, channels))
}

fn check_kind(kind: Estimator) -> Result<(), LogError> {
    match kind {
        Estimator::Oracle | Estimator::SlipBlind => {
            Err(LogError::Unfit(Unfit::NotALogEstimator(kind)))
        }
        _ => Ok(()),
    }
}

/// The forward pass: one smoother step per row, the log-likelihood, and
/// the fused and gated counts.
struct Forward {
    steps: Vec<RtsStep<6, 2>>,
    counts: Vec<(usize, usize)>,
    log_likelihood: f64,
}

fn forward(
    kind: Estimator,
    sc: &Scenario,
    log: &RobotLog,
    channels: &[Channel],
    keep: bool,
    progress: &mut dyn FnMut(usize),
) -> Result<Forward, LogError> {
    if log.samples.len() > MAX_LOG_ROWS {
        return Err(LogError::from(ScenarioError::TooLarge {
            what: Quantity::LogRows,
            requested: log.samples.len() as u128,
            limit: MAX_LOG_ROWS as u128,
        }));
    }
    let mut online = Online::of_log_scenario(kind, sc, channels)?;
    let n = if keep { log.samples.len() } else { 0 };
    let mut out = Forward {
        steps: Vec::with_capacity(n),
        counts: Vec::with_capacity(n),
        log_likelihood: 0.0,
    };
    for (j, s) in log.samples.iter().enumerate() {
        if keep {
            let step = online.step(s)?;
            out.log_likelihood += step.log_likelihood;
            out.steps.push(step.rts);
            out.counts.push((step.fused, step.gated));
        } else {
            out.log_likelihood += online.score(s)?.log_likelihood;
        }
        if j % 1024 == 0 {
            progress(j);
        }
    }
    progress(log.samples.len());
    Ok(out)
}

/// What [`Online::step`] returns for one row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnlineStep {
    /// The filtered mean, covariance, and the input, `dt` and `Q` of the
    /// prediction into this row (`dt` is 1 and unused at the first row):
    /// what the smoother needs.
    pub rts: RtsStep<6, 2>,
    /// Readings fused at this row.
    pub fused: usize,
    /// Readings the innovation gate rejected at this row.
    pub gated: usize,
    /// The innovation log-likelihood of this row's fused readings.
    pub log_likelihood: f64,
    /// The sum of this row's fused readings' NIS (χ² with `nis_dim`
    /// degrees of freedom for a consistent filter).
    pub nis: f64,
    /// The total dimension of this row's fused readings.
    pub nis_dim: usize,
}

/// The scenario's filter run on a robot's readings as they arrive, one
/// [`Sample`] at a time: what [`estimate`] runs over a whole log, for a
/// robot's own loop (and the Python `SlipFilter`).
///
/// Each row predicts over its own time step (none into the first row) with
/// its wheel speeds (an empty wheel cell keeps the last), then fuses its
/// readings in the scenario's order, with the scenario's gate and
/// adaptation.
///
/// # Example
///
/// ```
/// use wmr_logs::{estimate::Online, robotlog::{Channel, Sample}};
/// use wmr_scenario::{Estimator, Scenario};
/// let sc = Scenario::builtin("paper-line")?;
/// let mut f = Online::new(&sc, Estimator::Aukf, &[Channel::Pose])?;
/// let mut s = Sample { t: 0.0, wheels: Some([8.0, 8.0]), readings: [None; 4] };
/// s.set_reading(Channel::Pose, [0.0, 0.0, 0.0]);
/// assert_eq!(f.step(&s)?.fused, 1);
/// s.t = 0.05;
/// let step = f.step(&s)?;
/// assert!(step.rts.mean[0].is_finite());
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
///
/// # References
///
/// - Cui et al., eqs 10–20 (the filter and its adaptation).
pub struct Online {
    pass: Box<dyn LogPass>,
    channels: Vec<Channel>,
    readings: Vec<(usize, [f64; 3])>,
    u: SVector<f64, 2>,
    prev_t: Option<f64>,
    row: usize,
    robot: wmr_slip::Robot,
    standstill: f64,
    input: crate::robotlog::Input,
}

impl std::fmt::Debug for Online {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Online")
            .field("channels", &self.channels)
            .field("row", &self.row)
            .field("prev_t", &self.prev_t)
            .finish_non_exhaustive()
    }
}

impl Online {
    /// The filter `kind` of scenario `sc` for readings on `channels` (as
    /// for a log with those columns: [`log_scenario`]).
    ///
    /// # Errors
    ///
    /// As [`log_scenario`]; [`LogError::Unfit`] for the oracle and
    /// slip-blind kinds, or an estimator the scenario cannot build.
    pub fn new(sc: &Scenario, kind: Estimator, channels: &[Channel]) -> Result<Self, LogError> {
        check_kind(kind)?;
        let header = RobotLog {
            input: crate::robotlog::Input::Wheels,
            channels: Channel::ALL
                .into_iter()
                .filter(|c| channels.contains(c))
                .collect(),
            samples: Vec::new(),
        };
        let (sc2, channels) = log_scenario(sc, &header)?;
        Self::of_log_scenario(kind, &sc2, &channels)
    }

    pub(crate) fn of_log_scenario(
        kind: Estimator,
        sc: &Scenario,
        channels: &[Channel],
    ) -> Result<Self, LogError> {
        Ok(Self {
            pass: log_pass(kind, sc)?,
            channels: channels.to_vec(),
            readings: Vec::with_capacity(channels.len()),
            u: SVector::zeros(),
            prev_t: None,
            row: 0,
            robot: sc.robot,
            standstill: sc.estimator.slip.standstill,
            input: crate::robotlog::Input::Wheels,
        })
    }

    /// Read each row's input pair as `input` says: with
    /// [`Input::Body`](crate::robotlog::Input::Body), [`Sample::wheels`] is
    /// `[v, omega]`, converted through the scenario's robot as a log's
    /// `v, omega` columns are.
    pub fn with_input(mut self, input: crate::robotlog::Input) -> Self {
        self.input = input;
        self
    }

    /// The channels fused, in fusion order (the filter's own sensor first).
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Fuse one row: predict with its wheel speeds (below the scenario's
    /// `estimator.slip.standstill` speed: zero), then fuse its readings.
    ///
    /// # Errors
    ///
    /// [`LogError::Unfit`] for a time that is not finite or does not
    /// increase; [`LogError::Estimation`] (with the row and time) if
    /// the filter fails, which leaves it as it was before the failing
    /// operation.
    pub fn step(&mut self, s: &Sample) -> Result<OnlineStep, LogError> {
        let dt = self.prepare(s)?;
        let step = self.pass.step(dt, &self.readings, &self.u);
        let step = self.close(s, step)?;
        let scores = step.scores;
        Ok(OnlineStep {
            rts: RtsStep {
                mean: step.x,
                cov: step.p,
                u: self.u,
                dt: dt.unwrap_or(1.0),
                q: step.q,
            },
            fused: scores.fused,
            gated: scores.gated,
            log_likelihood: scores.log_likelihood,
            nis: scores.nis,
            nis_dim: scores.nis_dim,
        })
    }

    /// [`step`](Self::step) with only the row's scores returned: the same
    /// filter, left in the same state, without copying out its posterior
    /// (what a likelihood over a log needs).
    ///
    /// # Errors
    ///
    /// As [`step`](Self::step).
    pub fn score(&mut self, s: &Sample) -> Result<PassScores, LogError> {
        let dt = self.prepare(s)?;
        let scores = self.pass.score(dt, &self.readings, &self.u);
        self.close(s, scores)
    }

    /// Check the row's time, take its wheel speeds and gather its readings:
    /// the time step since the previous row (none at the first).
    fn prepare(&mut self, s: &Sample) -> Result<Option<f64>, LogError> {
        if !s.t.is_finite() || self.prev_t.is_some_and(|p| s.t <= p) {
            let (row, t) = (self.row, s.t);
            return Err(LogError::Unfit(Unfit::TimeNotAfterPrevious { row, t }));
        }
        if let Some(w) = s.wheels {
            let w = match self.input {
                crate::robotlog::Input::Body => {
                    crate::robotlog::wheels_of_body(&self.robot, w[0], w[1])
                }
                _ => w,
            };
            let [l, r] = wmr_slip::standstill(&self.robot, w, self.standstill);
            self.u = SVector::<f64, 2>::new(l, r);
        }
        self.readings.clear();
        for (i, &c) in self.channels.iter().enumerate() {
            if let Some(v) = s.reading(c) {
                let mut z = [0.0; 3];
                z[..v.len()].copy_from_slice(v);
                self.readings.push((i, z));
            }
        }
        Ok(self.prev_t.map(|p| s.t - p))
    }

    /// The row's outcome: a failure with the row and time; on success the
    /// row is counted.
    fn close<T>(&mut self, s: &Sample, out: Result<T, StepFailure>) -> Result<T, LogError> {
        let out = out.map_err(|cause| LogError::Estimation {
            row: self.row,
            time: s.t,
            cause,
        })?;
        self.prev_t = Some(s.t);
        self.row += 1;
        Ok(out)
    }
}

fn sd(p: &nalgebra::SMatrix<f64, 6, 6>) -> [f64; 6] {
    core::array::from_fn(|i| p[(i, i)].max(0.0).sqrt())
}

/// Run the scenario's filter (`kind`: any estimator but the oracle and
/// slip-blind) over a robot log, then the unscented RTS smoother.
///
/// Each row predicts over its own time step with its wheel speeds (the
/// last given, if the row has none), then fuses the row's readings in the
/// order of [`Estimation::channels`]. The filter starts from the
/// scenario's `[initial]` pose and `estimator.initial_slip`, with its `p0`,
/// `q` and the sensors' noise; the smoother uses the Q of each prediction
/// (an adaptive filter's as it was then).
///
/// `progress` is called with the number of rows done.
///
/// # Errors
///
/// [`LogError::Estimation`] naming the row and time where the filter
/// or the smoother failed; [`LogError::Unfit`] as [`log_scenario`].
///
/// # Example
///
/// ```
/// use wmr_logs::{estimate::estimate, simulate_with_log};
/// use wmr_scenario::{Estimator, Scenario};
/// let sc = Scenario::builtin("paper-line")?;
/// let (_, log) = simulate_with_log(&sc, Estimator::Ukf, 0)?;
/// let e = estimate(&sc, Estimator::Ukf, &log, &mut |_| {})?;
/// assert_eq!(e.rows.len(), log.samples.len());
/// // The smoother is at least as certain as the filter.
/// assert!(e.rows[500].smoothed_sd[4] <= e.rows[500].filtered_sd[4]);
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
///
/// # References
///
/// S. Särkkä, "Unscented Rauch–Tung–Striebel smoother", IEEE TAC 2008.
pub fn estimate(
    sc: &Scenario,
    kind: Estimator,
    log: &RobotLog,
    progress: &mut dyn FnMut(usize),
) -> Result<Estimation, LogError> {
    check_kind(kind)?;
    let log = &*log.in_wheel_speeds(&sc.robot);
    let (sc2, channels) = log_scenario(sc, log)?;
    let fwd = forward(kind, &sc2, log, &channels, true, progress)?;
    let mut rows: Vec<EstimateRow> = fwd
        .steps
        .iter()
        .zip(&log.samples)
        .zip(&fwd.counts)
        .map(|((s, sample), &(fused, gated))| EstimateRow {
            t: sample.t,
            filtered: s.mean.into(),
            filtered_sd: sd(&s.cov),
            smoothed: [0.0; 6],
            smoothed_sd: [0.0; 6],
            fused,
            gated,
        })
        .collect();
    let mut steps = fwd.steps;
    let process = sc.process();
    let rts = UnscentedRts::<6, 13, _>::new(SlipStateSpace, sc.estimator.filter_options())
        .map_err(|e| LogError::Unfit(Unfit::Sigma(e)))?;
    rts.smooth(&process, &mut steps).map_err(|e| {
        let row = match e {
            ukf_core::UkfError::Smoothing { step, .. } => step,
            _ => 0,
        };
        LogError::Estimation {
            row,
            time: log.samples.get(row).map_or(0.0, |s| s.t),
            cause: StepFailure::Smoother(e),
        }
    })?;
    for (r, s) in rows.iter_mut().zip(&steps) {
        let mut m: [f64; 6] = s.mean.into();
        m[2] = wmr_slip::wrap_angle(m[2]);
        r.smoothed = m;
        r.smoothed_sd = sd(&s.cov);
    }
    Ok(Estimation {
        rows,
        log_likelihood: fwd.log_likelihood,
        channels,
    })
}

/// The innovation log-likelihood of the scenario's filter over a log
/// (the quantity [`tune`] maximises).
///
/// # Errors
///
/// As [`estimate`].
pub fn log_likelihood(sc: &Scenario, kind: Estimator, log: &RobotLog) -> Result<f64, LogError> {
    check_kind(kind)?;
    let log = &*log.in_wheel_speeds(&sc.robot);
    let (sc2, channels) = log_scenario(sc, log)?;
    Ok(forward(kind, &sc2, log, &channels, false, &mut |_| {})?.log_likelihood)
}

/// Fitted noise: the diagonal `Q` and each channel's variances.
#[derive(Clone, Debug, PartialEq)]
pub struct Tuned {
    /// The diagonal of `Q`, in the state's order.
    pub q: [f64; 6],
    /// Each channel's measurement standard deviations, own sensor first,
    /// exactly as the fit's filter used them (what [`apply`](Self::apply)
    /// installs); [`variances`](Self::variances) gives `R`'s diagonal.
    pub r_std: Vec<(Channel, Vec<f64>)>,
    /// The log-likelihood with the scenario's noise (of the fixed-noise
    /// filter without a gate, as the fit runs it).
    pub before: f64,
    /// The log-likelihood with the fitted noise.
    pub after: f64,
    /// How many filter passes the fit took.
    pub evaluations: usize,
}

/// Options of [`tune`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TuneOptions {
    /// The most Nelder–Mead iterations.
    pub max_iterations: u64,
    /// Stop when the standard deviation of the simplex's costs is below
    /// this.
    pub tolerance: f64,
    /// The initial simplex's step in each log-variance (1: a factor e).
    pub step: f64,
    /// Whether the slip states' process noise is fitted too (`false`: it
    /// stays the scenario's, as for a slip-blind filter whose slip is
    /// frozen).
    pub fit_slip_noise: bool,
}

impl Default for TuneOptions {
    /// 3000 iterations, tolerance 1e-4 in log-likelihood, step 1, the
    /// slip noise fitted.
    fn default() -> Self {
        Self {
            max_iterations: 3000,
            tolerance: 1e-4,
            step: 1.0,
            fit_slip_noise: true,
        }
    }
}

impl Tuned {
    /// Each channel's measurement variances (`R`'s diagonal), own sensor
    /// first.
    pub fn variances(&self) -> Vec<(Channel, Vec<f64>)> {
        self.r_std
            .iter()
            .map(|(c, s)| (*c, s.iter().map(|s| s * s).collect()))
            .collect()
    }

    /// `sc` with the fitted noise: `estimator.q`, `r_scale = 1`, the
    /// channels' noise (in `pose_std`/`velocity_std`, or the streams'
    /// `std` of a multi-rate scenario), no adaptation or gate changes.
    pub fn apply(&self, sc: &Scenario) -> Scenario {
        let mut out = sc.clone();
        out.estimator.q = self.q;
        out.estimator.r_scale = 1.0;
        for (c, std) in &self.r_std {
            let std = std.clone();
            match out.sensors.kind {
                SensorKind::MultiRate => {
                    for st in &mut out.sensors.stream {
                        if Channel::of_stream(st.kind) == *c {
                            st.std.clone_from(&std);
                        }
                    }
                }
                _ => {
                    let slot = match c {
                        Channel::Pose => Some(&mut out.sensors.pose_std),
                        Channel::Velocity => Some(&mut out.sensors.velocity_std),
                        _ => None,
                    };
                    if let Some(slot) = slot {
                        for (d, s) in slot.iter_mut().zip(&std) {
                            *d = *s;
                        }
                    }
                }
            }
        }
        out
    }

    /// The fitted noise as a TOML fragment for a scenario file: replace
    /// these keys in it.
    pub fn toml_fragment(&self, sc: &Scenario) -> String {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let tuned = self.apply(sc);
        let mut s = format!(
            "# wmr tune: innovation log-likelihood {:.3} with the scenario's noise, {:.3} fitted ({} filter passes)\n\n[estimator]\nq = [{}]\nr_scale = 1.0\n\n[sensors]\n",
            self.before,
            self.after,
            self.evaluations,
            list(&self.q)
        );
        match tuned.sensors.kind {
            SensorKind::MultiRate => {
                s.push_str("kind = \"multi_rate\"\n");
                for st in &tuned.sensors.stream {
                    s.push_str(&format!(
                        "\n[[sensors.stream]]\nkind = \"{}\"\nstd = [{}]\n",
                        stream_kind_name(Channel::of_stream(st.kind)),
                        list(&st.std)
                    ));
                    if let Some(rate) = st.rate {
                        s.push_str(&format!("rate = {rate:?}\n"));
                    }
                    if st.latency != 0.0 {
                        s.push_str(&format!("latency = {:?}\n", st.latency));
                    }
                }
            }
            _ => {
                for (c, _) in &self.r_std {
                    match c {
                        Channel::Pose => {
                            s.push_str(&format!("pose_std = [{}]\n", list(&tuned.sensors.pose_std)))
                        }
                        Channel::Velocity => s.push_str(&format!(
                            "velocity_std = [{}]\n",
                            list(&tuned.sensors.velocity_std)
                        )),
                        _ => {}
                    }
                }
            }
        }
        s
    }
}

/// The standard deviation of a log-variance (one place, so that the fit's
/// filter and [`Tuned::apply`] install the same bits).
fn std_of(log_variance: f64) -> f64 {
    (0.5 * log_variance).exp()
}

/// The cost argmin minimises: the negative log-likelihood of the fixed-noise
/// filter with `Q = diag(e^θ[..6])` and the channels' variances `e^θ[6..]`.
struct Cost<'a, 'p> {
    sc: &'a Scenario,
    /// The entries of `Q`'s diagonal that `θ` starts with.
    free_q: &'a [usize],
    log: &'a RobotLog,
    channels: &'a [Channel],
    evaluations: &'a Cell<usize>,
    progress: &'a RefCell<&'p mut dyn FnMut(usize)>,
}

impl Cost<'_, '_> {
    fn scenario(&self, theta: &[f64]) -> Scenario {
        let mut sc = self.sc.clone();
        for (&i, t) in self.free_q.iter().zip(theta) {
            sc.estimator.q[i] = t.exp();
        }
        sc.estimator.r_scale = 1.0;
        let mut at = self.free_q.len();
        for (st, c) in sc.sensors.stream.iter_mut().zip(self.channels) {
            st.std = theta[at..at + c.dim()].iter().map(|&t| std_of(t)).collect();
            at += c.dim();
        }
        sc
    }

    fn evaluate(&self, theta: &[f64]) -> f64 {
        self.evaluations.set(self.evaluations.get() + 1);
        if let Ok(mut p) = self.progress.try_borrow_mut() {
            (*p)(self.evaluations.get());
        }
        let sc = self.scenario(theta);
        match forward(
            Estimator::Ukf,
            &sc,
            self.log,
            self.channels,
            false,
            &mut |_| {},
        ) {
            Ok(f) if f.log_likelihood.is_finite() => -f.log_likelihood,
            // A setting the filter cannot run with is as bad as can be.
            _ => f64::MAX,
        }
    }
}

impl argmin::core::CostFunction for Cost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, theta: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.evaluate(theta))
    }
}

/// Fit diagonal `Q` and `R` to a log by maximising the innovation
/// log-likelihood of the scenario's filter form (fixed noise: no
/// adaptation and no gate while fitting), over the logarithms of the
/// variances, with argmin's Nelder–Mead from the scenario's own noise.
///
/// `progress` is called with the number of filter passes so far.
///
/// # Errors
///
/// As [`estimate`]; [`LogError::Unfit`] if the optimiser fails.
///
/// # Example
///
/// ```
/// use wmr_logs::estimate::{log_likelihood, tune, TuneOptions};
/// use wmr_logs::simulate_with_log;
/// use wmr_scenario::{Estimator, Scenario};
/// let sc = Scenario::builtin("paper-line")?;
/// let (_, mut log) = simulate_with_log(&sc, Estimator::Ukf, 0)?;
/// log.samples.truncate(100);
/// let opts = TuneOptions { max_iterations: 30, ..TuneOptions::default() };
/// let t = tune(&sc, &log, opts, &mut |_| {})?;
/// assert!(t.after >= t.before);
/// // The fitted noise, installed in the scenario, gives the fitted likelihood.
/// assert_eq!(log_likelihood(&t.apply(&sc), Estimator::Ukf, &log)?, t.after);
/// assert!(t.toml_fragment(&sc).contains("pose_std = ["));
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
///
/// # References
///
/// - R. K. Mehra, "Approaches to adaptive filtering", IEEE TAC 17(5), 1972
///   (noise identification by maximum likelihood of the innovations).
/// - J. A. Nelder, R. Mead, "A simplex method for function minimization",
///   The Computer Journal 7(4), 1965.
pub fn tune(
    sc: &Scenario,
    log: &RobotLog,
    options: TuneOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<Tuned, LogError> {
    let log = &*log.in_wheel_speeds(&sc.robot);
    let (mut sc2, channels) = log_scenario(sc, log)?;
    sc2.estimator.gate = None;
    let free_q: Vec<usize> = (0..6)
        .filter(|&i| options.fit_slip_noise || i < 3)
        .collect();
    let theta0 = log_variances(&sc2, &free_q);
    let evaluations = Cell::new(0);
    let progress = RefCell::new(progress);
    let cost = Cost {
        sc: &sc2,
        free_q: &free_q,
        log,
        channels: &channels,
        evaluations: &evaluations,
        progress: &progress,
    };
    // The likelihood with the scenario's own noise, exactly as `log_likelihood`
    // computes it (the start's log-variances round-trip it only to rounding).
    let before = forward(Estimator::Ukf, &sc2, log, &channels, false, &mut |_| {})?.log_likelihood;
    let mut simplex = vec![theta0.clone()];
    for i in 0..theta0.len() {
        let mut v = theta0.clone();
        v[i] += options.step;
        simplex.push(v);
    }
    let bad = |_: argmin::core::Error| LogError::Unfit(Unfit::Optimiser);
    let solver = argmin::solver::neldermead::NelderMead::new(simplex)
        .with_sd_tolerance(options.tolerance)
        .map_err(bad)?;
    let result = argmin::core::Executor::new(cost, solver)
        .configure(|s| s.max_iters(options.max_iterations))
        .run()
        .map_err(bad)?;
    let state = result.state();
    let found = state
        .best_param
        .clone()
        .filter(|_| -state.best_cost > before);
    let Some(theta) = found else {
        // Nothing better than the start: the scenario's own noise, exactly.
        return Ok(Tuned {
            q: sc2.estimator.q,
            r_std: own_std(&sc2, &channels),
            before,
            after: before,
            evaluations: evaluations.get(),
        });
    };
    let mut r_std = Vec::with_capacity(channels.len());
    let mut at = free_q.len();
    for &c in &channels {
        let std: Vec<f64> = theta[at..at + c.dim()].iter().map(|&t| std_of(t)).collect();
        r_std.push((c, std));
        at += c.dim();
    }
    let mut q = sc2.estimator.q;
    for (&i, t) in free_q.iter().zip(&theta) {
        q[i] = t.exp();
    }
    Ok(Tuned {
        q,
        r_std,
        before,
        after: -state.best_cost,
        evaluations: evaluations.get(),
    })
}

/// The scenario's own noise as log-variances: Q's diagonal entries
/// `free_q`, then each stream's `(r_scale · std)²`.
fn log_variances(sc: &Scenario, free_q: &[usize]) -> Vec<f64> {
    let mut theta0: Vec<f64> = free_q
        .iter()
        .map(|&i| sc.estimator.q[i].max(1e-300).ln())
        .collect();
    for st in &sc.sensors.stream {
        theta0.extend(
            st.std
                .iter()
                .map(|s| (s * sc.estimator.r_scale).powi(2).max(1e-300).ln()),
        );
    }
    theta0
}

/// The scenario's own standard deviations per channel (`r_scale · std`).
fn own_std(sc: &Scenario, channels: &[Channel]) -> Vec<(Channel, Vec<f64>)> {
    channels
        .iter()
        .zip(&sc.sensors.stream)
        .map(|(&c, st)| (c, st.std.iter().map(|s| s * sc.estimator.r_scale).collect()))
        .collect()
}
