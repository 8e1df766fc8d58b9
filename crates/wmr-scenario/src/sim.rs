//! The closed loop of the paper's Fig. 3: plant, sensors, estimator,
//! controller.

use avoidance_potential::{Obstacle, Obstacles, Region};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use ukf_adaptive::{
    AdaptOptions, Bounds, CovarianceMatching, ForgettingFactor, InnovationMatching, NoiseAdapter,
    ResidualMatching, SageHusa,
};
use ukf_core::dynamic::{Fixed, StaticModel};
use ukf_core::{
    AugmentedUkf, Manifold, MeasurementModel, Sensor, SigmaFilter, SquareRootUkf, Ukf, UkfError,
};
use unified_control::{ReferenceGovernor, UnifiedController};
use wmr_slip::filter::{
    HeadingSensor, PoseSensor, PoseVelocitySensor, SlipProcess, SlipStateSpace, VelocitySensor,
    idx, join_state, split_state,
};
use wmr_slip::{Pose, SlipParams, WheelSpeeds, body_velocity, pose_rate};

use crate::config::{Fault, FilterForm, Scenario, SensorKind, StreamKind, UltrasonicSpec, Wheel};
use crate::error::{ScenarioError, StepFailure};
use crate::robotlog::{Channel, RobotLog, Sample};

/// The largest adaptive window the runner supports (the window's const
/// capacity).
pub const MAX_WINDOW: usize = 200;

/// Which estimator feeds the controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterKind {
    /// Standard UKF with fixed Q, R (section 3(i)).
    Ukf,
    /// The paper's AUKF: covariance matching of eqs 19–20.
    Aukf,
    /// Innovation-based matching (Mohamed & Schwarz).
    Innovation,
    /// Residual-based matching (Mohamed & Schwarz).
    Residual,
    /// Forgetting factor (Akhlaghi et al.).
    Forgetting,
    /// Sage–Husa.
    SageHusa,
    /// The controller is given the true pose and the true slip.
    Oracle,
    /// The UKF's pose, but the controller assumes no slip.
    SlipBlind,
}

impl FilterKind {
    /// Every kind.
    pub const ALL: [FilterKind; 8] = [
        FilterKind::Ukf,
        FilterKind::Aukf,
        FilterKind::Innovation,
        FilterKind::Residual,
        FilterKind::Forgetting,
        FilterKind::SageHusa,
        FilterKind::Oracle,
        FilterKind::SlipBlind,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Ukf => "ukf",
            FilterKind::Aukf => "aukf",
            FilterKind::Innovation => "innovation",
            FilterKind::Residual => "residual",
            FilterKind::Forgetting => "forgetting",
            FilterKind::SageHusa => "sage-husa",
            FilterKind::Oracle => "oracle",
            FilterKind::SlipBlind => "slip-blind",
        }
    }

    /// Parse a command-line name.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::UnknownFilter`].
    pub fn parse(s: &str) -> Result<Self, ScenarioError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ScenarioError::UnknownFilter(s.to_string()))
    }
}

/// One logged step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LogRow {
    /// Time (s).
    pub t: f64,
    /// True pose.
    pub x: f64,
    /// True pose.
    pub y: f64,
    /// True heading.
    pub theta: f64,
    /// True (noisy) slip i_L.
    pub i_l: f64,
    /// True (noisy) slip i_R.
    pub i_r: f64,
    /// True (noisy) slip δ.
    pub delta: f64,
    /// Noise-free nominal i_L.
    pub nominal_i_l: f64,
    /// Noise-free nominal i_R.
    pub nominal_i_r: f64,
    /// Noise-free nominal δ.
    pub nominal_delta: f64,
    /// Estimated x.
    pub est_x: f64,
    /// Estimated y.
    pub est_y: f64,
    /// Estimated θ.
    pub est_theta: f64,
    /// Estimated i_L.
    pub est_i_l: f64,
    /// Estimated i_R.
    pub est_i_r: f64,
    /// Estimated δ.
    pub est_delta: f64,
    /// Posterior variance of x.
    pub var_x: f64,
    /// Posterior variance of y.
    pub var_y: f64,
    /// Posterior variance of θ.
    pub var_theta: f64,
    /// Posterior variance of i_R.
    pub var_i_r: f64,
    /// Posterior variance of i_L.
    pub var_i_l: f64,
    /// Posterior variance of δ.
    pub var_delta: f64,
    /// Reference x_r (after the detection policy).
    pub ref_x: f64,
    /// Reference y_r.
    pub ref_y: f64,
    /// True e₁ = x − x_r.
    pub e1: f64,
    /// True e₂ = y − y_r.
    pub e2: f64,
    /// True e₃ = θ − θ_r (θ_r of the controller).
    pub e3: f64,
    /// Elliptical distance of the true robot to the nearest obstacle.
    pub d_ro: f64,
    /// V (eq 40) at the true pose.
    pub lyapunov: f64,
    /// V_ob at the true pose.
    pub v_ob: f64,
    /// Commanded v.
    pub v: f64,
    /// Commanded ω.
    pub omega: f64,
    /// The left wheel's actual speed over the step (the command through the
    /// actuator; equal to `cmd_omega_l` with the ideal actuator).
    pub omega_l: f64,
    /// The right wheel's actual speed over the step.
    pub omega_r: f64,
    /// The controller's left wheel command (after saturation and guards).
    pub cmd_omega_l: f64,
    /// The controller's right wheel command.
    pub cmd_omega_r: f64,
    /// NIS of the update (0 without a filter).
    pub nis: f64,
    /// Whether a wheel command saturated.
    pub saturated: bool,
    /// The factor the discrete guards applied to `v` (1: inactive).
    pub guard_scale: f64,
    /// 0 outside, 1 detection, 2 avoidance (true pose).
    pub region: u8,
    /// Whether the reference was frozen.
    pub frozen: bool,
    /// Whether the true robot was on a terrain patch.
    pub on_patch: bool,
    /// Obstacles the controller knew of (all of them without ultrasonic
    /// sensing).
    pub known_obstacles: usize,
    /// Readings fused at this step (1 per step for the single-sensor
    /// kinds).
    pub fused: usize,
    /// Readings rejected by the innovation gate at this step.
    pub gated: usize,
}

/// A complete run.
#[derive(Clone, Debug)]
pub struct RunLog {
    /// The estimator used.
    pub filter: FilterKind,
    /// The seed.
    pub seed: u64,
    /// One row per step.
    pub rows: Vec<LogRow>,
    /// Steps at which the *estimated* pose was inside an avoidance region
    /// (the controller then stops the wheels).
    pub estimate_collisions: usize,
}

/// What an estimator gives the controller, plus diagnostics.
struct Estimate {
    pose: Pose,
    slip: SlipParams,
    var: [f64; 6],
    nis: f64,
    /// Readings fused at this step.
    fused: usize,
    /// Readings the gate rejected at this step.
    gated: usize,
}

/// The measurement available at one step (both kinds are always drawn, so
/// the random streams do not depend on the sensor configuration).
struct Measurement {
    pose: [f64; 3],
    velocity: [f64; 3],
}

/// A reading of a multi-rate stream that reaches the filter at this step.
#[derive(Clone, Copy, Debug)]
struct Arrival {
    /// Index of the stream in `sensors.stream`.
    stream: usize,
    /// The step at which the reading was taken.
    taken: usize,
    /// The reading (the first `dim` entries).
    z: [f64; 3],
}

/// What the sensors give the estimator at one step.
struct Readings<'a> {
    /// The single-sensor kinds' measurement.
    single: &'a Measurement,
    /// The multi-rate readings arriving now.
    arrivals: &'a [Arrival],
}

trait Estimator: Send {
    fn step(
        &mut self,
        k: usize,
        m: &Readings<'_>,
        u_prev: &SVector<f64, 2>,
        truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure>;
}

/// Any `ukf-core` filter (optionally adaptive) on the joint state with
/// measurement size M.
struct FilterEstimator<F, const M: usize, H> {
    filter: F,
    process: SlipProcess,
    h: H,
    pick: fn(&Measurement) -> SVector<f64, M>,
    adapter: Option<Box<dyn NoiseAdapter<6, M> + Send>>,
    gate: Option<Gate>,
    ts: f64,
    blind: bool,
}

impl<F, const M: usize, H> Estimator for FilterEstimator<F, M, H>
where
    F: SigmaFilter<6, M, 2> + Send,
    H: MeasurementModel<6, M, 2> + Send,
{
    fn step(
        &mut self,
        k: usize,
        m: &Readings<'_>,
        u_prev: &SVector<f64, 2>,
        _truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure> {
        predict_into(&mut self.filter, &self.process, u_prev, self.ts, k)?;
        let z = (self.pick)(m.single);
        let h = &self.h;
        let (nis, _, rejected) = gated(&mut self.filter, self.gate.as_mut(), 0, M, |f| {
            f.update(h, &z, u_prev).map(scores)
        })?;
        if !rejected {
            adapt(&mut self.filter, self.adapter.as_mut(), &self.h, u_prev)?;
        }
        let mut e = estimate_of(&self.filter, self.blind, nis, usize::from(!rejected));
        e.gated = usize::from(rejected);
        Ok(e)
    }
}

/// The prediction into step `k` (none into the first step).
fn predict_into<F: SigmaFilter<6, M, 2>, const M: usize>(
    filter: &mut F,
    process: &SlipProcess,
    u: &SVector<f64, 2>,
    ts: f64,
    k: usize,
) -> Result<(), StepFailure> {
    if k > 0 {
        filter
            .predict(process, u, ts)
            .map_err(StepFailure::Predict)?;
    }
    Ok(())
}

/// Innovation gating: the χ² quantile of a probability for each
/// measurement dimension 1..=6.
#[derive(Clone, Debug)]
struct Gate {
    thresholds: [f64; 7],
    /// The most rejections in a row of one sensor.
    streak: usize,
    /// Rejections in a row, per sensor.
    run: Vec<usize>,
}

impl Gate {
    fn new(
        probability: Option<f64>,
        streak: usize,
        sensors: usize,
    ) -> Result<Option<Self>, ScenarioError> {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        let Some(p) = probability else {
            return Ok(None);
        };
        let mut thresholds = [f64::INFINITY; 7];
        for (k, t) in thresholds.iter_mut().enumerate().skip(1) {
            let chi = ChiSquared::new(k as f64).map_err(|e| ScenarioError::Invalid {
                field: "estimator.gate".into(),
                problem: e.to_string(),
            })?;
            *t = chi.inverse_cdf(p);
        }
        Ok(Some(Self {
            thresholds,
            streak,
            run: vec![0; sensors.max(1)],
        }))
    }

    /// Whether sensor `i`'s reading of dimension `dim` with this NIS is
    /// rejected (and count it).
    fn rejects(&mut self, i: usize, dim: usize, nis: f64) -> bool {
        let reject = nis > self.thresholds[dim.min(6)] && self.run[i] < self.streak;
        self.run[i] = if reject { self.run[i] + 1 } else { 0 };
        reject
    }
}

/// The NIS and the log-likelihood of an update.
fn scores<const N: usize, const K: usize>(r: &ukf_core::StepRecord<N, K>) -> (f64, f64) {
    (r.nis, r.log_likelihood)
}

/// Run `update` on `filter`; with a gate, undo it (restore the prior) when
/// its NIS is above the threshold of dimension `dim`. Returns the NIS, the
/// log-likelihood of the reading and whether it was rejected.
fn gated<F: SigmaFilter<6, M, 2>, const M: usize>(
    filter: &mut F,
    gate: Option<&mut Gate>,
    sensor: usize,
    dim: usize,
    update: impl FnOnce(&mut F) -> Result<(f64, f64), UkfError>,
) -> Result<(f64, f64, bool), StepFailure> {
    let Some(g) = gate else {
        let (nis, ll) = update(filter).map_err(StepFailure::Update)?;
        return Ok((nis, ll, false));
    };
    let (x, p) = (filter.state(), filter.covariance());
    let (nis, ll) = update(filter).map_err(StepFailure::Update)?;
    if g.rejects(sensor, dim, nis) {
        filter.set_state(x, p).map_err(StepFailure::Update)?;
        return Ok((nis, ll, true));
    }
    Ok((nis, ll, false))
}

type Adapter<const M: usize> = Box<dyn NoiseAdapter<6, M> + Send>;

/// One adaptation step after an update of the filter's own sensor `h`.
fn adapt<F, const M: usize, H>(
    filter: &mut F,
    adapter: Option<&mut Adapter<M>>,
    h: &H,
    u: &SVector<f64, 2>,
) -> Result<(), StepFailure>
where
    F: SigmaFilter<6, M, 2>,
    H: MeasurementModel<6, M, 2>,
{
    let Some(a) = adapter else {
        return Ok(());
    };
    let spread = if a.needs_posterior_spread() {
        Some(
            filter
                .measurement_spread(h, u)
                .map_err(StepFailure::PosteriorSpread)?,
        )
    } else {
        None
    };
    ukf_adaptive::adapt_step(filter, a.as_mut(), spread.as_ref()).map_err(StepFailure::Adaptation)
}

fn estimate_of<F: SigmaFilter<6, M, 2>, const M: usize>(
    filter: &F,
    blind: bool,
    nis: f64,
    fused: usize,
) -> Estimate {
    let (pose, slip) = split_state(&filter.state());
    let p = filter.covariance();
    Estimate {
        pose,
        slip: if blind { SlipParams::NONE } else { slip },
        var: core::array::from_fn(|i| p[(i, i)]),
        nis,
        fused,
        gated: 0,
    }
}

/// The three-quantity models a multi-rate filter's own sensor can be.
#[derive(Clone, Copy, Debug)]
enum Three {
    Pose(PoseSensor),
    Velocity(VelocitySensor),
}

impl Manifold<3> for Three {
    fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
        match self {
            Three::Pose(h) => h.residual(a, b),
            Three::Velocity(h) => h.residual(a, b),
        }
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 3, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 3> {
        match self {
            Three::Pose(h) => h.mean(p, w, n),
            Three::Velocity(h) => h.mean(p, w, n),
        }
    }
}

impl MeasurementModel<6, 3, 2> for Three {
    fn measure(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, 3> {
        match self {
            Three::Pose(h) => h.measure(x, u),
            Three::Velocity(h) => h.measure(x, u),
        }
    }
}

/// How one stream is fused.
enum Fuse {
    /// The filter's own sensor (R in the filter, adapted).
    Own,
    /// Another three-quantity sensor.
    Three(Three, Box<Sensor<6, 3>>),
    /// A heading.
    Heading(Box<Sensor<6, 1>>),
}

/// One step of the replay buffer: the prior at step `k` (before its
/// updates), the input that predicted into it, and the readings taken at
/// `k` (fused at `k`).
struct Slot {
    k: usize,
    x: SVector<f64, 6>,
    p: SMatrix<f64, 6, 6>,
    u_in: SVector<f64, 2>,
    fused: Vec<Arrival>,
}

/// One filter fusing every stream of a multi-rate scenario, each reading
/// at the step it was taken: a late reading rewinds the filter to that
/// step and re-runs the steps since (as robot_localization does with its
/// history).
struct MultiRateEstimator<F> {
    filter: F,
    process: SlipProcess,
    own: Three,
    own_stream: usize,
    fuse: Vec<Fuse>,
    adapter: Option<Adapter<3>>,
    gate: Option<Gate>,
    ts: f64,
    blind: bool,
    /// The most steps any stream is late (0: no replay).
    keep: usize,
    history: std::collections::VecDeque<Slot>,
}

impl<F: SigmaFilter<6, 3, 2>> MultiRateEstimator<F> {
    /// Fuse one reading (through the gate): its NIS, its log-likelihood and
    /// whether it was rejected.
    fn fuse(&mut self, a: &Arrival, u: &SVector<f64, 2>) -> Result<(f64, f64, bool), StepFailure> {
        let three = SVector::<f64, 3>::from(a.z);
        let own = &self.own;
        let gate = self.gate.as_mut();
        let i = a.stream;
        match &mut self.fuse[a.stream] {
            Fuse::Own => gated(&mut self.filter, gate, i, 3, |f| {
                f.update(own, &three, u).map(scores)
            }),
            Fuse::Three(h, sensor) => gated(&mut self.filter, gate, i, 3, |f| {
                f.update_sensor(sensor.as_mut(), &*h, Some(&three), u)
                    .map(scores)
            }),
            Fuse::Heading(sensor) => {
                let z = SVector::<f64, 1>::new(a.z[0]);
                gated(&mut self.filter, gate, i, 1, |f| {
                    f.update_sensor(sensor.as_mut(), &HeadingSensor, Some(&z), u)
                        .map(scores)
                })
            }
        }
    }
}

impl<F: SigmaFilter<6, 3, 2> + Send> Estimator for MultiRateEstimator<F> {
    fn step(
        &mut self,
        k: usize,
        m: &Readings<'_>,
        u_prev: &SVector<f64, 2>,
        _truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure> {
        predict_into(&mut self.filter, &self.process, u_prev, self.ts, k)?;
        let mut nis = 0.0;
        let mut fused = 0;
        let mut rejected = 0;
        let mut own_fused = false;
        let own_stream = self.own_stream;
        let mut count = |a: &Arrival, (n, _, r): (f64, f64, bool), live: bool| {
            nis = n;
            if r {
                rejected += 1;
            } else if live && a.stream == own_stream {
                own_fused = true;
            }
        };
        if self.keep == 0 {
            for a in m.arrivals {
                count(a, self.fuse(a, u_prev)?, true);
                fused += 1;
            }
        } else {
            self.history.push_back(Slot {
                k,
                x: self.filter.state(),
                p: self.filter.covariance(),
                u_in: *u_prev,
                fused: Vec::new(),
            });
            while self.history.len() > self.keep + 1 {
                self.history.pop_front();
            }
            // File every reading under the step it was taken at (a reading
            // older than the buffer cannot occur: latency ≤ keep steps).
            let mut oldest = k;
            for a in m.arrivals {
                if let Some(slot) = self.history.iter_mut().find(|s| s.k == a.taken) {
                    slot.fused.push(*a);
                    oldest = oldest.min(a.taken);
                    fused += 1;
                }
            }
            if oldest == k {
                // Nothing late: fuse this step's readings in place.
                for a in m.arrivals {
                    count(a, self.fuse(a, u_prev)?, true);
                }
            } else {
                // Rewind to the oldest reading's step and re-run from there.
                let start = self.history.iter().position(|s| s.k == oldest).unwrap_or(0);
                let (x, p) = (self.history[start].x, self.history[start].p);
                self.filter.set_state(x, p).map_err(StepFailure::Update)?;
                for i in start..self.history.len() {
                    if i > start {
                        let u_in = self.history[i].u_in;
                        self.filter
                            .predict(&self.process, &u_in, self.ts)
                            .map_err(StepFailure::Predict)?;
                        self.history[i].x = self.filter.state();
                        self.history[i].p = self.filter.covariance();
                    }
                    let u_in = self.history[i].u_in;
                    let live = self.history[i].k == k;
                    for j in 0..self.history[i].fused.len() {
                        let a = self.history[i].fused[j];
                        let arrived_now = m
                            .arrivals
                            .iter()
                            .any(|b| b.stream == a.stream && b.taken == a.taken);
                        let r = self.fuse(&a, &u_in)?;
                        if arrived_now || live {
                            count(&a, r, true);
                        }
                    }
                }
            }
        }
        if own_fused {
            adapt(&mut self.filter, self.adapter.as_mut(), &self.own, u_prev)?;
        }
        let mut e = estimate_of(&self.filter, self.blind, nis, fused - rejected);
        e.gated = rejected;
        Ok(e)
    }
}

/// What one row of a robot log's pass leaves: the posterior after every
/// reading of the row, the process noise of the prediction into it, and
/// the innovation log-likelihood of its readings.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PassStep {
    pub(crate) x: SVector<f64, 6>,
    pub(crate) p: SMatrix<f64, 6, 6>,
    pub(crate) q: SMatrix<f64, 6, 6>,
    pub(crate) log_likelihood: f64,
    pub(crate) fused: usize,
    pub(crate) gated: usize,
}

/// A filter driven by a robot log: a prediction over the row's own time
/// step (none into the first row), then the row's readings, each a stream
/// index and its values.
pub(crate) trait LogPass {
    fn step(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
    ) -> Result<PassStep, StepFailure>;
}

impl<F: SigmaFilter<6, 3, 2>> LogPass for MultiRateEstimator<F> {
    fn step(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
    ) -> Result<PassStep, StepFailure> {
        let q = self.filter.process_noise();
        if let Some(dt) = dt {
            self.filter
                .predict(&self.process, u, dt)
                .map_err(StepFailure::Predict)?;
        }
        let mut out = PassStep {
            x: SVector::zeros(),
            p: SMatrix::zeros(),
            q,
            log_likelihood: 0.0,
            fused: 0,
            gated: 0,
        };
        let mut own_fused = false;
        for &(stream, z) in readings {
            let a = Arrival {
                stream,
                taken: 0,
                z,
            };
            let (_, ll, rejected) = self.fuse(&a, u)?;
            if rejected {
                out.gated += 1;
            } else {
                out.fused += 1;
                out.log_likelihood += ll;
                own_fused |= stream == self.own_stream;
            }
        }
        if own_fused {
            adapt(&mut self.filter, self.adapter.as_mut(), &self.own, u)?;
        }
        out.x = self.filter.state();
        out.p = self.filter.covariance();
        Ok(out)
    }
}

/// The controller sees the truth.
struct OracleEstimator;

impl Estimator for OracleEstimator {
    fn step(
        &mut self,
        _k: usize,
        _m: &Readings<'_>,
        _u: &SVector<f64, 2>,
        truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure> {
        Ok(Estimate {
            pose: *truth.0,
            slip: *truth.1,
            var: [0.0; 6],
            nis: 0.0,
            fused: 0,
            gated: 0,
        })
    }
}

fn diag<const D: usize>(v: &[f64]) -> SMatrix<f64, D, D> {
    SMatrix::<f64, D, D>::from_diagonal(&SVector::<f64, D>::from_iterator(v.iter().copied()))
}

fn adapter<const M: usize>(
    kind: FilterKind,
    sc: &Scenario,
    q: SMatrix<f64, 6, 6>,
    r: SMatrix<f64, M, M>,
) -> Result<Option<Box<dyn NoiseAdapter<6, M> + Send>>, ScenarioError> {
    let a = &sc.estimator.adaptive;
    let opts = AdaptOptions {
        target: a.target,
        q_structure: a.q_structure,
        q_bounds: Bounds {
            floor: a.q_floor,
            ceiling: a.q_ceiling,
        },
        r_bounds: Bounds {
            floor: a.r_floor,
            ceiling: a.r_ceiling,
        },
        ..AdaptOptions::default()
    };
    let bad = |e: ukf_adaptive::AdaptError| ScenarioError::Invalid {
        field: "estimator.adaptive".into(),
        problem: e.to_string(),
    };
    Ok(match kind {
        FilterKind::Aukf => Some(Box::new(
            CovarianceMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts)
                .map_err(bad)?
                .with_signal(a.signal)
                .with_normalisation(a.normalisation),
        )),
        FilterKind::Innovation => Some(Box::new(
            InnovationMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts).map_err(bad)?,
        )),
        FilterKind::Residual => Some(Box::new(
            ResidualMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts).map_err(bad)?,
        )),
        FilterKind::Forgetting => Some(Box::new(
            ForgettingFactor::<6, M>::new(a.forgetting, q, r, opts).map_err(bad)?,
        )),
        FilterKind::SageHusa => Some(Box::new(
            SageHusa::<6, M>::new(a.fading, q, r, opts).map_err(bad)?,
        )),
        _ => None,
    })
}

/// The initial state and the noise of a scenario's filter with sensor
/// standard deviations `r_std`.
struct Init<const M: usize> {
    x0: SVector<f64, 6>,
    p0: SMatrix<f64, 6, 6>,
    q: SMatrix<f64, 6, 6>,
    r: SMatrix<f64, M, M>,
}

fn init<const M: usize>(sc: &Scenario, r_std: &[f64]) -> Init<M> {
    let e = &sc.estimator;
    let rv: Vec<f64> = r_std.iter().map(|s| (s * e.r_scale).powi(2)).collect();
    Init {
        x0: join_state(&sc.initial, &e.initial_slip),
        p0: diag::<6>(&e.p0),
        q: diag::<6>(&e.q),
        r: diag::<M>(&rv),
    }
}

fn bad_estimator(err: UkfError) -> ScenarioError {
    ScenarioError::Invalid {
        field: "estimator".into(),
        problem: err.to_string(),
    }
}

/// The dynamic filter through `Fixed`, with the slip state's hooks.
type DynSlip<const M: usize> = Fixed<6, M, 2, StaticModel<SlipStateSpace, 6, 6, 2>>;

/// Turns a built filter into the run's estimator (the legacy single
/// sensor, or the multi-rate streams).
trait Wrap<const M: usize> {
    /// What the built filter becomes.
    type Out;
    fn wrap<F: SigmaFilter<6, M, 2> + Send + 'static>(
        self,
        filter: F,
        adapter: Option<Adapter<M>>,
        gate: Option<Gate>,
    ) -> Self::Out;
}

/// The scenario's filter form for measurement size `M` (the augmented form
/// has `NA = 12 + M` dimensions and `S = 2 NA + 1` points), with its
/// adapter, wrapped by `w`.
fn filter_estimator<const M: usize, const NA: usize, const S: usize, W: Wrap<M>>(
    kind: FilterKind,
    sc: &Scenario,
    r_std: &[f64],
    w: W,
) -> Result<W::Out, ScenarioError> {
    let i = init::<M>(sc, r_std);
    let opts = sc.estimator.filter_options();
    let (x, p, q, r, sp) = (i.x0, i.p0, i.q, i.r, SlipStateSpace);
    let a = adapter::<M>(kind, sc, i.q, i.r)?;
    let g = Gate::new(
        sc.estimator.gate,
        sc.estimator.gate_streak,
        sc.sensors.stream.len(),
    )?;
    Ok(match sc.estimator.filter {
        FilterForm::Additive => {
            let f = Ukf::<6, M, 2, 13, _>::with_space(sp, x, p, q, r, opts);
            w.wrap(f.map_err(bad_estimator)?, a, g)
        }
        FilterForm::SquareRoot => {
            let f = SquareRootUkf::<6, M, 2, 13, _>::with_space(sp, x, p, q, r, opts);
            w.wrap(f.map_err(bad_estimator)?, a, g)
        }
        FilterForm::Augmented => {
            let f = AugmentedUkf::<6, M, 2, 6, M, NA, S, _>::with_space(sp, x, p, q, r, opts);
            w.wrap(f.map_err(bad_estimator)?, a, g)
        }
        FilterForm::Dynamic => {
            let f = DynSlip::<M>::from_static(StaticModel(sp), x, p, q, r, opts);
            w.wrap(f.map_err(bad_estimator)?, a, g)
        }
    })
}

fn process_of(sc: &Scenario) -> SlipProcess {
    SlipProcess {
        robot: sc.robot,
        integrator: sc.integrator,
    }
}

/// The single-sensor kinds: one measurement model `h` fused every step.
struct Single<'a, const M: usize, H> {
    sc: &'a Scenario,
    kind: FilterKind,
    h: H,
    pick: fn(&Measurement) -> SVector<f64, M>,
}

impl<const M: usize, H: MeasurementModel<6, M, 2> + Send + 'static> Wrap<M> for Single<'_, M, H> {
    type Out = Box<dyn Estimator>;
    fn wrap<F: SigmaFilter<6, M, 2> + Send + 'static>(
        self,
        filter: F,
        adapter: Option<Adapter<M>>,
        gate: Option<Gate>,
    ) -> Box<dyn Estimator> {
        Box::new(FilterEstimator {
            gate,
            filter,
            process: process_of(self.sc),
            h: self.h,
            pick: self.pick,
            adapter,
            ts: self.sc.ts,
            blind: self.kind == FilterKind::SlipBlind,
        })
    }
}

/// The multi-rate streams: the first three-quantity stream is the filter's
/// own sensor; the others are [`Sensor`]s.
struct Multi<'a> {
    sc: &'a Scenario,
    kind: FilterKind,
    own_stream: usize,
    fuse: Vec<Fuse>,
}

impl Multi<'_> {
    fn build<F: SigmaFilter<6, 3, 2>>(
        self,
        filter: F,
        adapter: Option<Adapter<3>>,
        gate: Option<Gate>,
    ) -> MultiRateEstimator<F> {
        let sc = self.sc;
        let keep = sc
            .sensors
            .stream
            .iter()
            .map(|s| latency_steps(s.latency, sc.ts))
            .max()
            .unwrap_or(0);
        MultiRateEstimator {
            gate,
            filter,
            process: process_of(sc),
            own: three_model(sc, sc.sensors.stream[self.own_stream].kind),
            own_stream: self.own_stream,
            fuse: self.fuse,
            adapter,
            ts: sc.ts,
            blind: self.kind == FilterKind::SlipBlind,
            keep,
            history: std::collections::VecDeque::with_capacity(keep + 1),
        }
    }
}

impl Wrap<3> for Multi<'_> {
    type Out = Box<dyn Estimator>;
    fn wrap<F: SigmaFilter<6, 3, 2> + Send + 'static>(
        self,
        filter: F,
        adapter: Option<Adapter<3>>,
        gate: Option<Gate>,
    ) -> Box<dyn Estimator> {
        Box::new(self.build(filter, adapter, gate))
    }
}

/// The multi-rate streams of a robot log's pass.
struct ForLog<'a>(Multi<'a>);

impl Wrap<3> for ForLog<'_> {
    type Out = Box<dyn LogPass>;
    fn wrap<F: SigmaFilter<6, 3, 2> + Send + 'static>(
        self,
        filter: F,
        adapter: Option<Adapter<3>>,
        gate: Option<Gate>,
    ) -> Box<dyn LogPass> {
        Box::new(self.0.build(filter, adapter, gate))
    }
}

/// A latency in whole control steps.
fn latency_steps(latency: f64, ts: f64) -> usize {
    (latency / ts).round() as usize
}

fn three_model(sc: &Scenario, kind: StreamKind) -> Three {
    match kind {
        StreamKind::Velocity => Three::Velocity(VelocitySensor { robot: sc.robot }),
        StreamKind::Odometry | StreamKind::CameraPose | StreamKind::CameraHeading => {
            Three::Pose(PoseSensor)
        }
    }
}

/// The sensor noise covariance `(r_scale · std)²` of a stream.
fn stream_r<const K: usize>(sc: &Scenario, std: &[f64]) -> SMatrix<f64, K, K> {
    let v: Vec<f64> = std
        .iter()
        .map(|s| (s * sc.estimator.r_scale).powi(2))
        .collect();
    diag::<K>(&v)
}

fn multi_estimator(kind: FilterKind, sc: &Scenario) -> Result<Box<dyn Estimator>, ScenarioError> {
    let w = multi_parts(kind, sc)?;
    let std = &sc.sensors.stream[w.own_stream].std;
    filter_estimator::<3, 15, 31, _>(kind, sc, std, w)
}

/// The pass of a robot log through the filter of `sc`, whose streams are
/// the log's channels (every reading on time).
pub(crate) fn log_pass(kind: FilterKind, sc: &Scenario) -> Result<Box<dyn LogPass>, ScenarioError> {
    let w = multi_parts(kind, sc)?;
    let std = &sc.sensors.stream[w.own_stream].std;
    filter_estimator::<3, 15, 31, _>(kind, sc, std, ForLog(w))
}

/// The streams of a multi-rate scenario: which is the filter's own, and
/// how each other one is fused.
fn multi_parts(kind: FilterKind, sc: &Scenario) -> Result<Multi<'_>, ScenarioError> {
    let streams = &sc.sensors.stream;
    let own_stream = streams
        .iter()
        .position(|s| s.kind.dim() == 3)
        .ok_or_else(|| ScenarioError::Invalid {
            field: "sensors.stream".into(),
            problem: "no stream measures three quantities".into(),
        })?;
    let bad = |i: usize, e: UkfError| ScenarioError::Invalid {
        field: format!("sensors.stream[{i}].std"),
        problem: e.to_string(),
    };
    let mut fuse = Vec::with_capacity(streams.len());
    for (i, st) in streams.iter().enumerate() {
        fuse.push(if i == own_stream {
            Fuse::Own
        } else if st.kind.dim() == 3 {
            Fuse::Three(
                three_model(sc, st.kind),
                Box::new(Sensor::new(stream_r::<3>(sc, &st.std)).map_err(|e| bad(i, e))?),
            )
        } else {
            Fuse::Heading(Box::new(
                Sensor::new(stream_r::<1>(sc, &st.std)).map_err(|e| bad(i, e))?,
            ))
        });
    }
    Ok(Multi {
        sc,
        kind,
        own_stream,
        fuse,
    })
}

fn pose_of(m: &Measurement) -> SVector<f64, 3> {
    SVector::<f64, 3>::from(m.pose)
}

fn velocity_of(m: &Measurement) -> SVector<f64, 3> {
    SVector::<f64, 3>::from(m.velocity)
}

fn both_of(m: &Measurement) -> SVector<f64, 6> {
    SVector::<f64, 6>::from([
        m.pose[0],
        m.pose[1],
        m.pose[2],
        m.velocity[0],
        m.velocity[1],
        m.velocity[2],
    ])
}

fn make_estimator(kind: FilterKind, sc: &Scenario) -> Result<Box<dyn Estimator>, ScenarioError> {
    if kind == FilterKind::Oracle {
        return Ok(Box::new(OracleEstimator));
    }
    let s = &sc.sensors;
    let single = |h, pick| Single { sc, kind, h, pick };
    match s.kind {
        SensorKind::Pose => filter_estimator::<3, 15, 31, _>(
            kind,
            sc,
            &s.pose_std,
            single(Three::Pose(PoseSensor), pose_of),
        ),
        SensorKind::Velocity => filter_estimator::<3, 15, 31, _>(
            kind,
            sc,
            &s.velocity_std,
            single(
                Three::Velocity(VelocitySensor { robot: sc.robot }),
                velocity_of,
            ),
        ),
        SensorKind::PoseVelocity => {
            let std: Vec<f64> = s.pose_std.iter().chain(&s.velocity_std).copied().collect();
            let both = Single {
                sc,
                kind,
                h: PoseVelocitySensor { robot: sc.robot },
                pick: both_of,
            };
            filter_estimator::<6, 18, 37, _>(kind, sc, &std, both)
        }
        SensorKind::MultiRate => multi_estimator(kind, sc),
    }
}

/// Seed of the slip-noise stream for a run seed (independent of the sensor
/// stream).
fn slip_seed(seed: u64) -> u64 {
    seed ^ 0x5EED_511B_u64.rotate_left(17)
}

/// Run one closed loop.
///
/// # Errors
///
/// [`ScenarioError::Simulation`] naming the step and time at which the loop
/// failed (a filter error, a non-finite plant state); invalid scenario
/// errors.
///
/// # Example
///
/// ```
/// let sc = wmr_scenario::Scenario::builtin("paper-line")?;
/// let log = wmr_scenario::simulate(&sc, wmr_scenario::FilterKind::Aukf, 0)?;
/// assert_eq!(log.rows.len(), sc.steps());
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn simulate(sc: &Scenario, kind: FilterKind, seed: u64) -> Result<RunLog, ScenarioError> {
    run(sc, kind, seed, None)
}

/// Run one closed loop and record what its robot's sensors gave, as a
/// robot log ([`RobotLog`]): the encoders' wheel speeds at every step, and
/// every measurement at the step it was taken (a late reading under the
/// step it was taken at, as a robot timestamps it).
///
/// # Errors
///
/// As [`simulate`]; [`ScenarioError::Invalid`] for a multi-rate scenario
/// with two streams of one kind (a log has one column group per kind).
///
/// # Example
///
/// ```
/// use wmr_scenario::robotlog::Channel;
/// let sc = wmr_scenario::Scenario::builtin("paper-line")?;
/// let (run, log) = wmr_scenario::simulate_with_log(&sc, wmr_scenario::FilterKind::Ukf, 0)?;
/// assert_eq!(log.samples.len(), run.rows.len());
/// assert_eq!(log.channels, vec![Channel::Pose, Channel::Velocity]);
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn simulate_with_log(
    sc: &Scenario,
    kind: FilterKind,
    seed: u64,
) -> Result<(RunLog, RobotLog), ScenarioError> {
    let channels: Vec<Channel> = match sc.sensors.kind {
        SensorKind::Pose => vec![Channel::Pose],
        SensorKind::Velocity => vec![Channel::Velocity],
        SensorKind::PoseVelocity => vec![Channel::Pose, Channel::Velocity],
        SensorKind::MultiRate => {
            let mut c: Vec<Channel> = Vec::new();
            for st in &sc.sensors.stream {
                let ch = Channel::of_stream(st.kind);
                if c.contains(&ch) {
                    return Err(ScenarioError::Invalid {
                        field: "sensors.stream".into(),
                        problem: format!(
                            "two streams of kind {:?}: a robot log has one column group ({}) per kind",
                            st.kind,
                            ch.columns().join(", ")
                        ),
                    });
                }
                c.push(ch);
            }
            c.sort();
            c
        }
    };
    let mut samples = Vec::with_capacity(sc.steps());
    let run = run(sc, kind, seed, Some(&mut samples))?;
    Ok((run, RobotLog { channels, samples }))
}

fn run(
    sc: &Scenario,
    kind: FilterKind,
    seed: u64,
    mut export: Option<&mut Vec<Sample>>,
) -> Result<RunLog, ScenarioError> {
    let obstacles: Vec<Obstacle> = sc.obstacles()?;
    let mut estimator = make_estimator(kind, sc)?;
    let cfg = sc.controller_config();
    let mut ctl = UnifiedController::new(cfg).map_err(|e| ScenarioError::Invalid {
        field: "controller".into(),
        problem: e.to_string(),
    })?;
    let mut governor = ReferenceGovernor::new(sc.reference, sc.controller.detection_policy);
    let mut sensor_rng = ChaCha8Rng::seed_from_u64(seed);
    let mut slip_rng = ChaCha8Rng::seed_from_u64(slip_seed(seed));
    let multi = sc.sensors.kind == SensorKind::MultiRate;
    let mut streams: Vec<StreamState> = if multi {
        sc.sensors
            .stream
            .iter()
            .enumerate()
            .map(|(i, st)| StreamState::new(i, st, &sc.faults, sc.ts, seed))
            .collect()
    } else {
        Vec::new()
    };
    let mut arrivals: Vec<Arrival> = Vec::with_capacity(streams.len());
    let mut sonar = sc.ultrasonic.map(|u| Sonar::new(u, seed, obstacles.len()));
    let ground = sc.ground();
    let steps = sc.steps();
    let mut rows = Vec::with_capacity(steps);
    let mut truth = sc.initial;
    // The wheel-encoder odometry: the pose dead-reckoned without slip.
    let mut odometry = sc.initial;
    // The wheels' actual speed over the last step: what the encoders report
    // to the filter, and where the actuator starts from.
    let mut u_prev = WheelSpeeds::default();
    let mut slip_prev = ground.nominal(0.0, truth.x, truth.y);
    let mut estimate_collisions = 0;
    // Per fault: the speed a stuck encoder holds.
    let mut stuck: Vec<Option<f64>> = vec![None; sc.faults.len()];
    let fail = |step: usize, cause: StepFailure| ScenarioError::Simulation {
        step,
        time: step as f64 * sc.ts,
        cause,
    };
    for k in 0..steps {
        let t = k as f64 * sc.ts;
        let slip = ground.sample(t, truth.x, truth.y, &mut slip_rng);
        let nominal = ground.nominal(t, truth.x, truth.y);
        // Sensors: pose now, velocity over the last step.
        let rate = pose_rate(
            &truth,
            &slip_prev,
            &body_velocity(&sc.robot, &slip_prev, &u_prev),
        );
        let m = if multi {
            Measurement {
                pose: [0.0; 3],
                velocity: [0.0; 3],
            }
        } else {
            let mut g = || -> f64 { StandardNormal.sample(&mut sensor_rng) };
            let ps = sc.sensors.pose_std;
            let vs = sc.sensors.velocity_std;
            Measurement {
                pose: [
                    truth.x + ps[0] * g(),
                    truth.y + ps[1] * g(),
                    wmr_slip::wrap_angle(truth.theta + ps[2] * g()),
                ],
                velocity: [
                    rate.x + vs[0] * g(),
                    rate.y + vs[1] * g(),
                    rate.theta + vs[2] * g(),
                ],
            }
        };
        // What the encoders report over the last step: the filter's input,
        // and what the odometry integrates (without slip).
        let measured = encoders(&sc.faults, t, &u_prev, &mut stuck);
        if k > 0 {
            let none = SlipParams::NONE;
            odometry = sc
                .integrator
                .step(
                    &odometry,
                    &none,
                    &body_velocity(&sc.robot, &none, &measured),
                    sc.ts,
                )
                .map_err(|e| fail(k, StepFailure::Plant(e)))?;
            odometry.theta = wmr_slip::wrap_angle(odometry.theta);
        }
        arrivals.clear();
        let now = Exact {
            pose: truth,
            odometry,
            rate: [rate.x, rate.y, rate.theta],
        };
        for st in &mut streams {
            st.tick(k, t, &now, &mut arrivals);
        }
        let u_vec = SVector::<f64, 2>::new(measured.left, measured.right);
        if let Some(out) = export.as_deref_mut() {
            let mut sample = Sample {
                t,
                wheels: (k > 0).then_some([measured.left, measured.right]),
                readings: [None; 4],
            };
            match sc.sensors.kind {
                SensorKind::Pose => sample.set_reading(Channel::Pose, m.pose),
                SensorKind::Velocity => sample.set_reading(Channel::Velocity, m.velocity),
                SensorKind::PoseVelocity => {
                    sample.set_reading(Channel::Pose, m.pose);
                    sample.set_reading(Channel::Velocity, m.velocity);
                }
                SensorKind::MultiRate => {}
            }
            out.push(sample);
            for a in &arrivals {
                let ch = Channel::of_stream(sc.sensors.stream[a.stream].kind);
                if let Some(row) = out.get_mut(a.taken) {
                    row.set_reading(ch, a.z);
                }
            }
        }
        let readings = Readings {
            single: &m,
            arrivals: &arrivals,
        };
        let est = estimator
            .step(k, &readings, &u_vec, (&truth, &slip))
            .map_err(|c| fail(k, c))?;
        let known: &[Obstacle] = match sonar.as_mut() {
            Some(s) => s
                .observe(&truth, &est.pose, &sc.obstacles, &obstacles)
                .map_err(|c| fail(k, c))?,
            None => &obstacles,
        };
        let region_est = Obstacles(known).region(est.pose.x, est.pose.y);
        let reference = governor.reference(t, region_est, known);
        let (command, out) = match ctl.step(&est.pose, &est.slip, &reference, known) {
            Ok(out) => (out.wheels, Some(out)),
            Err(unified_control::ControlError::Collision { .. }) => {
                estimate_collisions += 1;
                (WheelSpeeds::default(), None)
            }
            Err(e) => return Err(fail(k, StepFailure::Controller(e))),
        };
        // The wheels follow the command through the actuator (and within
        // the drive's limit); what they do is what the encoders report to
        // the filter (u_prev).
        let mut wheels = sc
            .actuator
            .step(&u_prev, &command, sc.ts)
            .map_err(|e| fail(k, StepFailure::Actuator(e)))?;
        if let Some(d) = &sc.drive {
            wheels = d
                .clamp(&wheels)
                .map_err(|e| fail(k, StepFailure::Actuator(e)))?;
        }
        let theta_r = out.map_or(truth.theta, |o| o.theta_r);
        let field = Obstacles(&obstacles);
        let region = field.region(truth.x, truth.y);
        let d_ro = obstacles
            .iter()
            .map(|o| o.distance(truth.x, truth.y))
            .fold(f64::INFINITY, f64::min);
        rows.push(LogRow {
            t,
            x: truth.x,
            y: truth.y,
            theta: truth.theta,
            i_l: slip.i_l,
            i_r: slip.i_r,
            delta: slip.delta,
            nominal_i_l: nominal.i_l,
            nominal_i_r: nominal.i_r,
            nominal_delta: nominal.delta,
            est_x: est.pose.x,
            est_y: est.pose.y,
            est_theta: est.pose.theta,
            est_i_l: est.slip.i_l,
            est_i_r: est.slip.i_r,
            est_delta: est.slip.delta,
            var_x: est.var[idx::X],
            var_y: est.var[idx::Y],
            var_theta: est.var[idx::THETA],
            var_i_r: est.var[idx::I_R],
            var_i_l: est.var[idx::I_L],
            var_delta: est.var[idx::DELTA],
            ref_x: reference.x,
            ref_y: reference.y,
            e1: truth.x - reference.x,
            e2: truth.y - reference.y,
            e3: wmr_slip::wrap_angle(truth.theta - theta_r),
            d_ro,
            lyapunov: unified_control::lyapunov::lyapunov(
                &truth, &est.slip, &reference, known, &cfg,
            ),
            v_ob: field.value(truth.x, truth.y),
            v: out.map_or(0.0, |o| o.command.v),
            omega: out.map_or(0.0, |o| o.command.omega),
            omega_l: wheels.left,
            omega_r: wheels.right,
            cmd_omega_l: command.left,
            cmd_omega_r: command.right,
            nis: est.nis,
            saturated: out.is_some_and(|o| o.saturated),
            guard_scale: out.map_or(0.0, |o| o.barrier_scale),
            region: match region {
                Region::Outside => 0,
                Region::Detection => 1,
                Region::Avoidance => 2,
            },
            frozen: governor.is_frozen(),
            on_patch: ground.patch_at(truth.x, truth.y).is_some(),
            known_obstacles: known.len(),
            fused: if multi { est.fused } else { 1 - est.gated },
            gated: est.gated,
        });
        let body = body_velocity(&sc.robot, &slip, &wheels);
        truth = sc
            .integrator
            .step(&truth, &slip, &body, sc.ts)
            .map_err(|e| fail(k, StepFailure::Plant(e)))?;
        truth.theta = wmr_slip::wrap_angle(truth.theta);
        u_prev = wheels;
        slip_prev = slip;
    }
    Ok(RunLog {
        filter: kind,
        seed,
        rows,
        estimate_collisions,
    })
}

/// What the encoders report at time `t`: the wheels' actual speeds, but a
/// stuck encoder holds the speed it had when its fault began.
fn encoders(
    faults: &[Fault],
    t: f64,
    actual: &WheelSpeeds,
    stuck: &mut [Option<f64>],
) -> WheelSpeeds {
    let mut w = *actual;
    for (f, held) in faults.iter().zip(stuck.iter_mut()) {
        if let Fault::StuckEncoder { wheel, from, to } = *f {
            if from <= t && t < to {
                let slot = match wheel {
                    Wheel::Left => &mut w.left,
                    Wheel::Right => &mut w.right,
                };
                *slot = *held.get_or_insert(*slot);
            } else {
                *held = None;
            }
        }
    }
    w
}

/// The exact quantities the streams read at one step.
struct Exact {
    pose: Pose,
    odometry: Pose,
    rate: [f64; 3],
}

/// One multi-rate stream at run time: its schedule, its noise, its own
/// random stream and its readings in flight.
struct StreamState {
    index: usize,
    kind: StreamKind,
    std: [f64; 3],
    /// Seconds between readings; `None`: every step.
    period: Option<f64>,
    next: f64,
    delay: usize,
    rng: ChaCha8Rng,
    in_flight: std::collections::VecDeque<(usize, Arrival)>,
    /// `[from, to)` intervals without readings.
    outages: Vec<(f64, f64)>,
    /// `(fraction, magnitude)` of outliers, with their own stream.
    outliers: Option<(f64, f64)>,
    outlier_rng: ChaCha8Rng,
}

impl StreamState {
    fn new(
        index: usize,
        st: &crate::config::SensorStream,
        faults: &[Fault],
        ts: f64,
        seed: u64,
    ) -> Self {
        let outages = faults
            .iter()
            .filter_map(|f| match *f {
                Fault::Outage { stream, from, to } if stream == index => Some((from, to)),
                _ => None,
            })
            .collect();
        let outliers = faults.iter().find_map(|f| match *f {
            Fault::Outliers {
                stream,
                fraction,
                magnitude,
            } if stream == index => Some((fraction, magnitude)),
            _ => None,
        });
        let mut std = [0.0; 3];
        for (d, s) in std.iter_mut().zip(&st.std) {
            *d = *s;
        }
        let delay = latency_steps(st.latency, ts);
        let per_step = st.rate.map_or(1.0, |r| r * ts).min(1.0);
        Self {
            index,
            kind: st.kind,
            std,
            period: st.rate.map(|r| 1.0 / r),
            next: 0.0,
            delay,
            rng: ChaCha8Rng::seed_from_u64(stream_seed(seed, index)),
            in_flight: std::collections::VecDeque::with_capacity(
                (delay as f64 * per_step).ceil() as usize + 1,
            ),
            outages,
            outliers,
            outlier_rng: ChaCha8Rng::seed_from_u64(
                stream_seed(seed, index).rotate_left(7) ^ 0x0D71_1E25_u64,
            ),
        }
    }

    /// Take a reading if one is due at step `k` (time `t`), and move every
    /// reading that arrives now into `out`.
    fn tick(&mut self, k: usize, t: f64, now: &Exact, out: &mut Vec<Arrival>) {
        let due = match self.period {
            None => true,
            Some(period) => {
                // Half a microsecond of slack against rounding in k · ts.
                let due = t + 5e-7 >= self.next;
                if due {
                    while self.next <= t + 5e-7 {
                        self.next += period;
                    }
                }
                due
            }
        };
        let dark = self.outages.iter().any(|&(from, to)| from <= t && t < to);
        if due && !dark {
            let mut g = || -> f64 { StandardNormal.sample(&mut self.rng) };
            let s = self.std;
            let pose = |p: &Pose, g: &mut dyn FnMut() -> f64| {
                [
                    p.x + s[0] * g(),
                    p.y + s[1] * g(),
                    wmr_slip::wrap_angle(p.theta + s[2] * g()),
                ]
            };
            let z = match self.kind {
                StreamKind::Odometry => pose(&now.odometry, &mut g),
                StreamKind::CameraPose => pose(&now.pose, &mut g),
                StreamKind::CameraHeading => {
                    [wmr_slip::wrap_angle(now.pose.theta + s[0] * g()), 0.0, 0.0]
                }
                StreamKind::Velocity => [
                    now.rate[0] + s[0] * g(),
                    now.rate[1] + s[1] * g(),
                    now.rate[2] + s[2] * g(),
                ],
            };
            let mut z = z;
            if let Some((fraction, magnitude)) = self.outliers {
                // Two draws per reading whatever happens: the stream does
                // not depend on the outcomes.
                let hit: f64 = rand::distr::StandardUniform.sample(&mut self.outlier_rng);
                let turn: f64 = rand::distr::StandardUniform.sample(&mut self.outlier_rng);
                let angle = turn * core::f64::consts::TAU;
                if hit < fraction {
                    if self.kind == StreamKind::CameraHeading {
                        z[0] = wmr_slip::wrap_angle(z[0] + magnitude);
                    } else {
                        z[0] += magnitude * angle.cos();
                        z[1] += magnitude * angle.sin();
                    }
                }
            }
            self.in_flight.push_back((
                k + self.delay,
                Arrival {
                    stream: self.index,
                    taken: k,
                    z,
                },
            ));
        }
        while let Some((arrive, a)) = self.in_flight.front() {
            if *arrive > k {
                break;
            }
            out.push(*a);
            self.in_flight.pop_front();
        }
    }
}

/// Seed of stream `i`'s noise (independent of the other streams, of the
/// single-sensor stream and of the slip noise).
fn stream_seed(seed: u64, i: usize) -> u64 {
    seed ^ 0x57AE_A115_u64.wrapping_mul(i as u64 + 1).rotate_left(29)
}

/// Obstacle sensing (`[ultrasonic]`): which obstacles the controller knows,
/// where it believes they are.
struct Sonar {
    spec: UltrasonicSpec,
    rng: ChaCha8Rng,
    /// Per true obstacle: the sum of the located positions and their
    /// count, and its index in `known` once found.
    seen: Vec<([f64; 2], usize, Option<usize>)>,
    known: Vec<Obstacle>,
}

impl Sonar {
    fn new(spec: UltrasonicSpec, seed: u64, n: usize) -> Self {
        Self {
            spec,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0B57_AC1E_u64.rotate_left(41)),
            seen: vec![([0.0; 2], 0, None); n],
            known: Vec::with_capacity(n),
        }
    }

    /// One scan: every obstacle within range of the true robot gives a
    /// noisy range along its true bearing, located from the estimated pose
    /// and averaged with the earlier readings.
    fn observe(
        &mut self,
        truth: &Pose,
        est: &Pose,
        specs: &[crate::config::ObstacleSpec],
        obstacles: &[Obstacle],
    ) -> Result<&[Obstacle], StepFailure> {
        for (i, (o, spec)) in obstacles.iter().zip(specs).enumerate() {
            let (dx, dy) = (spec.x - truth.x, spec.y - truth.y);
            let rho = dx.hypot(dy);
            if rho > self.spec.range.unwrap_or(spec.big_l) {
                continue;
            }
            let g: f64 = StandardNormal.sample(&mut self.rng);
            let measured = (rho + self.spec.range_std * g).max(0.0);
            let bearing = dy.atan2(dx) - truth.theta + est.theta;
            let (sin, cos) = bearing.sin_cos();
            let seen = &mut self.seen[i];
            seen.0[0] += est.x + measured * cos;
            seen.0[1] += est.y + measured * sin;
            seen.1 += 1;
            let n = seen.1 as f64;
            let located = Obstacle::new(
                seen.0[0] / n,
                seen.0[1] / n,
                o.l,
                o.big_l,
                spec.alpha_c,
                spec.beta_c,
            )
            .map_err(StepFailure::Obstacle)?;
            match seen.2 {
                Some(j) => self.known[j] = located,
                None => {
                    seen.2 = Some(self.known.len());
                    self.known.push(located);
                }
            }
        }
        Ok(&self.known)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(latency: f64, form: FilterForm) -> Scenario {
        let mut sc = Scenario::builtin("exp-line").unwrap();
        sc.sensors.stream[0].latency = latency;
        sc.estimator.filter = form;
        sc.validate().unwrap();
        sc
    }

    fn run(sc: &Scenario, arrivals: &[(usize, Arrival)], steps: usize) -> Vec<[f64; 6]> {
        let mut est = make_estimator(FilterKind::Ukf, sc).unwrap();
        let m = Measurement {
            pose: [0.0; 3],
            velocity: [0.0; 3],
        };
        let u = SVector::<f64, 2>::new(8.0, 9.0);
        let truth = (Pose::default(), SlipParams::NONE);
        (0..steps)
            .map(|k| {
                let now: Vec<Arrival> = arrivals
                    .iter()
                    .filter(|(at, _)| *at == k)
                    .map(|(_, a)| *a)
                    .collect();
                let r = Readings {
                    single: &m,
                    arrivals: &now,
                };
                let e = est.step(k, &r, &u, (&truth.0, &truth.1)).unwrap();
                let s = join_state(&e.pose, &e.slip);
                core::array::from_fn(|i| s[i])
            })
            .collect()
    }

    #[test]
    fn a_late_reading_is_fused_at_the_step_it_was_taken() {
        // Two camera readings taken at steps 5 and 6, arriving 3 steps late;
        // from step 9 on the late filter must equal the filter that had them
        // on time (the replay re-runs the same predictions and updates).
        let reading = |taken: usize, x: f64| Arrival {
            stream: 0,
            taken,
            z: [x, 0.3, 0.1],
        };
        let on_time = [(5, reading(5, 0.9)), (6, reading(6, 1.1))];
        let late = [(8, reading(5, 0.9)), (9, reading(6, 1.1))];
        for form in FilterForm::ALL {
            let a = run(&exp(0.0, form), &on_time, 14);
            let b = run(&exp(0.06, form), &late, 14);
            let c = run(&exp(0.06, form), &[], 14);
            for k in 0..14 {
                let d = a[k]
                    .iter()
                    .zip(&b[k])
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                if k < 5 {
                    assert_eq!(a[k], b[k], "{form:?} step {k}");
                } else if k < 8 {
                    // Not arrived yet: the late filter has only predicted.
                    assert_eq!(b[k], c[k], "{form:?} step {k}");
                    assert!(d > 1e-3, "{form:?} step {k}");
                } else if k >= 9 {
                    assert!(d < 1e-9, "{form:?} step {k}: {d}");
                }
            }
        }
    }

    #[test]
    fn the_streams_keep_their_rates_and_latencies() {
        let mut sc = exp(0.1, FilterForm::Additive);
        sc.sensors.stream[0].rate = Some(20.0);
        let mut st = StreamState::new(0, &sc.sensors.stream[0], &[], sc.ts, 7);
        let now = Exact {
            pose: Pose::default(),
            odometry: Pose::default(),
            rate: [0.0; 3],
        };
        let mut out = Vec::new();
        let mut arrivals = Vec::new();
        for k in 0..100 {
            out.clear();
            st.tick(k, k as f64 * sc.ts, &now, &mut out);
            arrivals.extend(out.iter().map(|a| (k, a.taken)));
        }
        // 2 s at 20 Hz = 40 readings taken; those of the last 0.1 s (5
        // steps) are still in flight.
        assert!(arrivals.iter().all(|(at, taken)| at - taken == 5));
        let taken: Vec<usize> = arrivals.iter().map(|a| a.1).collect();
        assert_eq!(taken.len() + st.in_flight.len(), 40);
        assert_eq!(&taken[..5], &[0, 3, 5, 8, 10]);
    }
}
