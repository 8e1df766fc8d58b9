//! The estimators that feed the controller: any `ukf-core` filter form on
//! the joint pose/slip state (eqs 10–18), optionally adaptive (eqs 19–20
//! and the other `ukf-adaptive` schemes), with a single sensor or with
//! several streams at their own rates and latencies; the oracle; and the
//! pass of a robot log through the same filter.

use nalgebra::{SMatrix, SVector};
use ukf_adaptive::{
    AdaptOptions, Bounded, Bounds, CovarianceMatching, ForgettingFactor, InnovationMatching,
    NoiseAdapter, ResidualMatching, SageHusa,
};
use ukf_core::dynamic::{Fixed, StaticModel};
use ukf_core::{
    AugmentedUkf, Manifold, MeasurementModel, Sensor, SigmaFilter, SquareRootUkf, Ukf, UkfError,
};
use wmr_slip::filter::{
    HeadingSensor, Kinematics, PoseSensor, PoseVelocitySensor, SlipStateSpace, VelocitySensor,
    split_state,
};
use wmr_slip::{Pose, SlipBounds, SlipParams};

use crate::config::{FilterForm, MAX_WINDOW, Scenario, SensorKind, SlipModel, StreamKind};
use crate::error::{Problem, ScenarioError, StepFailure};
use crate::kind::Estimator;
use crate::sensing::{Arrival, Measurement, Readings, latency_steps};

/// What an estimator gives the controller, plus diagnostics.
pub(crate) struct Estimate {
    pub(crate) pose: Pose,
    pub(crate) slip: SlipParams,
    pub(crate) var: [f64; 6],
    pub(crate) nis: f64,
    /// Readings fused at this step.
    pub(crate) fused: usize,
    /// Readings the gate rejected at this step.
    pub(crate) gated: usize,
}

pub(crate) trait StepEstimator: Send {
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
    process: Kinematics,
    bounds: Option<SlipBounds>,
    h: H,
    pick: fn(&Measurement) -> SVector<f64, M>,
    adapter: Option<Box<dyn NoiseAdapter<6, M> + Send>>,
    gate: Option<Gate>,
    ts: f64,
    blind: bool,
}

impl<F, const M: usize, H> StepEstimator for FilterEstimator<F, M, H>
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
        keep_bounds(&mut self.filter, &self.bounds)?;
        let z = (self.pick)(m.single);
        let h = &self.h;
        let (nis, _, rejected) = gated(&mut self.filter, self.gate.as_mut(), 0, M, |f| {
            f.update(h, &z, u_prev).map(scores)
        })?;
        if !rejected {
            adapt(&mut self.filter, self.adapter.as_mut(), &self.h, u_prev)?;
        }
        keep_bounds(&mut self.filter, &self.bounds)?;
        let mut e = estimate_of(&self.filter, self.blind, nis, usize::from(!rejected));
        e.gated = usize::from(rejected);
        Ok(e)
    }
}

/// The prediction into step `k` (none into the first step).
fn predict_into<F: SigmaFilter<6, M, 2>, const M: usize>(
    filter: &mut F,
    process: &Kinematics,
    u: &SVector<f64, 2>,
    ts: f64,
    k: usize,
) -> Result<(), StepFailure> {
    if k > 0 {
        predict_slip(filter, process, (u, ts), None)?;
    }
    Ok(())
}

/// One prediction over `dt` with the slip noise of the process's
/// dynamics: the paper's random walk uses the filter's `Q` as it is; the
/// travel-driven dynamics scale the slip block of `Q` by the step's
/// [`SlipDynamics::noise_factor`](wmr_slip::SlipDynamics::noise_factor)
/// for this prediction only (`S Q S`, `S = diag(1, 1, 1, √f, √f, √f)`), so
/// an adaptive scheme keeps adapting the nominal `Q`. The `Q` the
/// prediction used (what the smoother needs) goes into `used` when it is
/// asked for.
fn predict_slip<F: SigmaFilter<6, M, 2>, const M: usize>(
    filter: &mut F,
    process: &Kinematics,
    (u, dt): (&SVector<f64, 2>, f64),
    used: Option<&mut SMatrix<f64, 6, 6>>,
) -> Result<(), StepFailure> {
    let dynamics = process.dynamics();
    if dynamics.is_random_walk() {
        if let Some(used) = used {
            *used = filter.process_noise();
        }
        filter
            .predict(process, u, dt)
            .map_err(StepFailure::Predict)?;
        return Ok(());
    }
    let base = filter.process_noise();
    let travel = wmr_slip::wheel_travel(&process.robot(), [u[0], u[1]], dt);
    let f = dynamics.noise_factor(travel);
    let scale = SVector::<f64, 6>::from([1.0, 1.0, 1.0, f.sqrt(), f.sqrt(), f.sqrt()]);
    let q = SMatrix::<f64, 6, 6>::from_fn(|i, j| base[(i, j)] * scale[i] * scale[j]);
    filter.set_process_noise(q).map_err(StepFailure::Predict)?;
    let predicted = filter
        .predict(process, u, dt)
        .map(|_| ())
        .map_err(StepFailure::Predict);
    filter
        .set_process_noise(base)
        .map_err(StepFailure::Predict)?;
    predicted?;
    if let Some(used) = used {
        *used = q;
    }
    Ok(())
}

/// The scenario's slip bounds (none for the ICR model, whose states are
/// lengths, not ratios).
fn bounds_of(sc: &Scenario) -> Option<SlipBounds> {
    (sc.estimator.slip.model == SlipModel::SlipRatios).then_some(sc.estimator.slip.bounds)
}

/// Keep the slip estimate inside `bounds` (estimate projection,
/// [`SlipBounds::project`]); nothing changes while it is inside.
fn keep_bounds<F: SigmaFilter<6, M, 2>, const M: usize>(
    filter: &mut F,
    bounds: &Option<SlipBounds>,
) -> Result<(), StepFailure> {
    let Some(bounds) = bounds else {
        return Ok(());
    };
    let mut x = filter.state();
    if bounds.contains(&x) {
        return Ok(());
    }
    let p = filter.covariance();
    bounds.project(&mut x, &p);
    filter.set_state(x, p).map_err(StepFailure::Update)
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
            let chi = ChiSquared::new(k as f64)
                .map_err(|_| ScenarioError::invalid("estimator.gate", Problem::NotInOpenUnit(p)))?;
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

/// The three-quantity models a multi-rate filter's own sensor can be: a
/// pose (camera, odometry) or the velocities `[ẋ, ẏ, θ̇]`.
#[derive(Clone, Copy, Debug)]
enum ThreeQuantitySensor {
    Pose(PoseSensor),
    Velocity(VelocitySensor),
}

impl Manifold<3> for ThreeQuantitySensor {
    fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
        match self {
            ThreeQuantitySensor::Pose(h) => h.residual(a, b),
            ThreeQuantitySensor::Velocity(h) => h.residual(a, b),
        }
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 3, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 3> {
        match self {
            ThreeQuantitySensor::Pose(h) => h.mean(p, w, n),
            ThreeQuantitySensor::Velocity(h) => h.mean(p, w, n),
        }
    }
}

impl MeasurementModel<6, 3, 2> for ThreeQuantitySensor {
    fn measure(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, 3> {
        match self {
            ThreeQuantitySensor::Pose(h) => h.measure(x, u),
            ThreeQuantitySensor::Velocity(h) => h.measure(x, u),
        }
    }
}

/// How one stream is fused.
enum Fuse {
    /// The filter's own sensor (R in the filter, adapted).
    Own,
    /// Another three-quantity sensor.
    ThreeQuantitySensor(ThreeQuantitySensor, Box<Sensor<6, 3>>),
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
    process: Kinematics,
    bounds: Option<SlipBounds>,
    own: ThreeQuantitySensor,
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
            // Each model by its own type, so a pose's update takes its
            // closed form (`MeasurementModel::SELECTS`).
            Fuse::Own => gated(&mut self.filter, gate, i, 3, |f| match own {
                ThreeQuantitySensor::Pose(h) => f.update(h, &three, u).map(scores),
                ThreeQuantitySensor::Velocity(h) => f.update(h, &three, u).map(scores),
            }),
            Fuse::ThreeQuantitySensor(h, sensor) => gated(&mut self.filter, gate, i, 3, |f| {
                let (sensor, z) = (sensor.as_mut(), Some(&three));
                match h {
                    ThreeQuantitySensor::Pose(h) => f.update_sensor(sensor, h, z, u).map(scores),
                    ThreeQuantitySensor::Velocity(h) => {
                        f.update_sensor(sensor, h, z, u).map(scores)
                    }
                }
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

/// What a multi-rate step's fusions add up to.
#[derive(Default)]
struct Tally {
    /// The last reading's NIS.
    nis: f64,
    /// Readings the gate rejected.
    rejected: usize,
    /// Whether the filter's own sensor was fused live (the adaptation's
    /// cue).
    own_fused: bool,
}

impl Tally {
    fn count(&mut self, a: &Arrival, (n, _, r): (f64, f64, bool), own_stream: usize) {
        self.nis = n;
        if r {
            self.rejected += 1;
        } else if a.stream == own_stream {
            self.own_fused = true;
        }
    }
}

impl<F: SigmaFilter<6, 3, 2>> MultiRateEstimator<F> {
    /// File this step's readings under the steps they were taken at: the
    /// oldest such step and how many were filed.
    fn file(&mut self, k: usize, u_prev: &SVector<f64, 2>, arrivals: &[Arrival]) -> (usize, usize) {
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
        // A reading older than the buffer cannot occur: latency ≤ keep
        // steps.
        let (mut oldest, mut filed) = (k, 0);
        for a in arrivals {
            if let Some(slot) = self.history.iter_mut().find(|s| s.k == a.taken) {
                slot.fused.push(*a);
                oldest = oldest.min(a.taken);
                filed += 1;
            }
        }
        (oldest, filed)
    }

    /// Rewind to the step of the oldest late reading and re-run from there,
    /// fusing every filed reading at its step; the live ones are counted.
    fn replay(
        &mut self,
        k: usize,
        oldest: usize,
        arrivals: &[Arrival],
        tally: &mut Tally,
    ) -> Result<(), StepFailure> {
        let start = self.history.iter().position(|s| s.k == oldest).unwrap_or(0);
        let (x, p) = (self.history[start].x, self.history[start].p);
        self.filter.set_state(x, p).map_err(StepFailure::Update)?;
        for i in start..self.history.len() {
            if i > start {
                let u_in = self.history[i].u_in;
                predict_slip(&mut self.filter, &self.process, (&u_in, self.ts), None)?;
                keep_bounds(&mut self.filter, &self.bounds)?;
                self.history[i].x = self.filter.state();
                self.history[i].p = self.filter.covariance();
            }
            let u_in = self.history[i].u_in;
            let live = self.history[i].k == k;
            for j in 0..self.history[i].fused.len() {
                let a = self.history[i].fused[j];
                let arrived_now = arrivals
                    .iter()
                    .any(|b| b.stream == a.stream && b.taken == a.taken);
                let r = self.fuse(&a, &u_in)?;
                if arrived_now || live {
                    tally.count(&a, r, self.own_stream);
                }
            }
            if !live {
                // As the step did when it was live (its end-of-step bound).
                keep_bounds(&mut self.filter, &self.bounds)?;
            }
        }
        Ok(())
    }
}

impl<F: SigmaFilter<6, 3, 2> + Send> StepEstimator for MultiRateEstimator<F> {
    fn step(
        &mut self,
        k: usize,
        m: &Readings<'_>,
        u_prev: &SVector<f64, 2>,
        _truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure> {
        predict_into(&mut self.filter, &self.process, u_prev, self.ts, k)?;
        keep_bounds(&mut self.filter, &self.bounds)?;
        let mut tally = Tally::default();
        let own_stream = self.own_stream;
        let fused = if self.keep == 0 {
            for a in m.arrivals {
                let r = self.fuse(a, u_prev)?;
                tally.count(a, r, own_stream);
            }
            m.arrivals.len()
        } else {
            let (oldest, filed) = self.file(k, u_prev, m.arrivals);
            if oldest == k {
                // Nothing late: fuse this step's readings in place.
                for a in m.arrivals {
                    let r = self.fuse(a, u_prev)?;
                    tally.count(a, r, own_stream);
                }
            } else {
                self.replay(k, oldest, m.arrivals, &mut tally)?;
            }
            filed
        };
        if tally.own_fused {
            adapt(&mut self.filter, self.adapter.as_mut(), &self.own, u_prev)?;
        }
        keep_bounds(&mut self.filter, &self.bounds)?;
        let rejected = tally.rejected;
        let mut e = estimate_of(&self.filter, self.blind, tally.nis, fused - rejected);
        e.gated = rejected;
        Ok(e)
    }
}

/// The scores of one row of a robot log's pass: the innovation
/// log-likelihood and NIS of its fused readings, and how many were fused
/// and gated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassScores {
    /// The innovation log-likelihood of the row's fused readings.
    pub log_likelihood: f64,
    /// The sum of the fused readings' NIS: χ² with [`nis_dim`](Self::nis_dim)
    /// degrees of freedom for a consistent filter.
    pub nis: f64,
    /// The total dimension of the fused readings.
    pub nis_dim: usize,
    /// Readings fused.
    pub fused: usize,
    /// Readings the gate rejected.
    pub gated: usize,
}

/// What one row of a robot log's pass leaves: the posterior after every
/// reading of the row, the process noise of the prediction into it, and
/// the row's scores.
#[derive(Clone, Copy, Debug)]
pub struct PassStep {
    /// The posterior mean.
    pub x: SVector<f64, 6>,
    /// The posterior covariance.
    pub p: SMatrix<f64, 6, 6>,
    /// The process noise of the prediction into the row.
    pub q: SMatrix<f64, 6, 6>,
    /// The row's log-likelihood, NIS and counts.
    pub scores: PassScores,
}

/// A filter driven by a robot log: a prediction over the row's own time
/// step (none into the first row), then the row's readings, each a stream
/// index and its values.
pub trait LogPass {
    /// One row: predict over `dt` (none into the first row) with input
    /// `u`, then fuse each `(stream, values)` reading.
    ///
    /// # Errors
    ///
    /// The filter's failure.
    fn step(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
    ) -> Result<PassStep, StepFailure>;

    /// [`step`](Self::step) with only the row's scores returned (what a
    /// likelihood needs): the same filter, left in the same state, without
    /// copying out its posterior and `Q`.
    ///
    /// # Errors
    ///
    /// The filter's failure.
    fn score(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
    ) -> Result<PassScores, StepFailure> {
        self.step(dt, readings, u).map(|s| s.scores)
    }
}

impl<F: SigmaFilter<6, 3, 2>> MultiRateEstimator<F> {
    /// One row of a log's pass ([`LogPass::step`]), with the prediction's
    /// `Q` written into `q` when it is asked for (the filter's own `Q` at
    /// the first row, which has no prediction).
    fn row(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
        q: Option<&mut SMatrix<f64, 6, 6>>,
    ) -> Result<PassScores, StepFailure> {
        match dt {
            Some(dt) => {
                predict_slip(&mut self.filter, &self.process, (u, dt), q)?;
                keep_bounds(&mut self.filter, &self.bounds)?;
            }
            None => {
                if let Some(q) = q {
                    *q = self.filter.process_noise();
                }
            }
        }
        let mut out = PassScores::default();
        let mut own_fused = false;
        for &(stream, z) in readings {
            let a = Arrival {
                stream,
                taken: 0,
                z,
            };
            let (nis, ll, rejected) = self.fuse(&a, u)?;
            if rejected {
                out.gated += 1;
            } else {
                out.fused += 1;
                out.log_likelihood += ll;
                out.nis += nis;
                out.nis_dim += match self.fuse[stream] {
                    Fuse::Heading(_) => 1,
                    _ => 3,
                };
                own_fused |= stream == self.own_stream;
            }
        }
        if own_fused {
            adapt(&mut self.filter, self.adapter.as_mut(), &self.own, u)?;
        }
        keep_bounds(&mut self.filter, &self.bounds)?;
        Ok(out)
    }
}

impl<F: SigmaFilter<6, 3, 2>> LogPass for MultiRateEstimator<F> {
    fn step(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
    ) -> Result<PassStep, StepFailure> {
        let mut q = SMatrix::zeros();
        let scores = self.row(dt, readings, u, Some(&mut q))?;
        Ok(PassStep {
            x: self.filter.state(),
            p: self.filter.covariance(),
            q,
            scores,
        })
    }

    fn score(
        &mut self,
        dt: Option<f64>,
        readings: &[(usize, [f64; 3])],
        u: &SVector<f64, 2>,
    ) -> Result<PassScores, StepFailure> {
        self.row(dt, readings, u, None)
    }
}

/// The controller sees the truth.
struct OracleEstimator;

impl StepEstimator for OracleEstimator {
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
    kind: Estimator,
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
    let bad = |e| ScenarioError::invalid("estimator.adaptive", Problem::Adapt(e));
    let ratio = (a.ratio_max, a.consistency_window);
    Ok(Some(
        match kind {
            Estimator::Aukf => guarded(
                CovarianceMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts)
                    .map_err(bad)?
                    .with_signal(a.signal)
                    .with_normalisation(a.normalisation),
                ratio,
            ),
            Estimator::Innovation => guarded(
                InnovationMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts).map_err(bad)?,
                ratio,
            ),
            Estimator::Residual => guarded(
                ResidualMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts).map_err(bad)?,
                ratio,
            ),
            Estimator::Forgetting => guarded(
                ForgettingFactor::<6, M>::new(a.forgetting, q, r, opts).map_err(bad)?,
                ratio,
            ),
            Estimator::SageHusa => guarded(
                SageHusa::<6, M>::new(a.fading, q, r, opts).map_err(bad)?,
                ratio,
            ),
            _ => return Ok(None),
        }
        .map_err(bad)?,
    ))
}

/// The z of the guard's NIS test (95 %, two-sided).
const CONSISTENCY_Z: f64 = 1.959_963_984_540_054;

/// A scheme behind the [`Bounded`] guard with `(ratio, consistency
/// window)` (none for an infinite ratio and no window: the scheme as
/// printed).
fn guarded<A: NoiseAdapter<6, M> + Send + 'static, const M: usize>(
    a: A,
    (ratio, window): (f64, usize),
) -> Result<Adapter<M>, ukf_adaptive::AdaptError> {
    if ratio.is_infinite() && window == 0 {
        return Ok(Box::new(a));
    }
    let b = Bounded::new(a, ratio)?;
    Ok(Box::new(if window == 0 {
        b
    } else {
        b.with_consistency(window, CONSISTENCY_Z)?
    }))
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
        x0: sc.initial_state(),
        p0: diag::<6>(&e.p0),
        q: diag::<6>(&e.q),
        r: diag::<M>(&rv),
    }
}

fn bad_estimator(err: UkfError) -> ScenarioError {
    ScenarioError::invalid("estimator", Problem::Ukf(err))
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
    kind: Estimator,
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

/// [`filter_estimator`] for a three-quantity sensor (the augmented form's
/// `NA = 12 + 3 = 15` dimensions and `2 NA + 1 = 31` points).
fn filter_estimator_3<W: Wrap<3>>(
    kind: Estimator,
    sc: &Scenario,
    r_std: &[f64],
    w: W,
) -> Result<W::Out, ScenarioError> {
    filter_estimator::<3, 15, 31, W>(kind, sc, r_std, w)
}

fn process_of(sc: &Scenario) -> Kinematics {
    sc.process()
}

/// The single-sensor kinds: one measurement model `h` fused every step.
struct Single<'a, const M: usize, H> {
    sc: &'a Scenario,
    kind: Estimator,
    h: H,
    pick: fn(&Measurement) -> SVector<f64, M>,
}

impl<const M: usize, H: MeasurementModel<6, M, 2> + Send + 'static> Wrap<M> for Single<'_, M, H> {
    type Out = Box<dyn StepEstimator>;
    fn wrap<F: SigmaFilter<6, M, 2> + Send + 'static>(
        self,
        filter: F,
        adapter: Option<Adapter<M>>,
        gate: Option<Gate>,
    ) -> Box<dyn StepEstimator> {
        Box::new(FilterEstimator {
            gate,
            filter,
            process: process_of(self.sc),
            bounds: bounds_of(self.sc),
            h: self.h,
            pick: self.pick,
            adapter,
            ts: self.sc.ts,
            blind: self.kind == Estimator::SlipBlind,
        })
    }
}

/// The multi-rate streams: the first three-quantity stream is the filter's
/// own sensor; the others are [`Sensor`]s.
struct Multi<'a> {
    sc: &'a Scenario,
    kind: Estimator,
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
            bounds: bounds_of(sc),
            own: three_quantity_sensor(sc, sc.sensors.stream[self.own_stream].kind),
            own_stream: self.own_stream,
            fuse: self.fuse,
            adapter,
            ts: sc.ts,
            blind: self.kind == Estimator::SlipBlind,
            keep,
            history: std::collections::VecDeque::with_capacity(keep + 1),
        }
    }
}

impl Wrap<3> for Multi<'_> {
    type Out = Box<dyn StepEstimator>;
    fn wrap<F: SigmaFilter<6, 3, 2> + Send + 'static>(
        self,
        filter: F,
        adapter: Option<Adapter<3>>,
        gate: Option<Gate>,
    ) -> Box<dyn StepEstimator> {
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

fn three_quantity_sensor(sc: &Scenario, kind: StreamKind) -> ThreeQuantitySensor {
    match kind {
        StreamKind::Velocity => ThreeQuantitySensor::Velocity(VelocitySensor { robot: sc.robot }),
        StreamKind::Odometry | StreamKind::CameraPose | StreamKind::CameraHeading => {
            ThreeQuantitySensor::Pose(PoseSensor)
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

fn multi_estimator(
    kind: Estimator,
    sc: &Scenario,
) -> Result<Box<dyn StepEstimator>, ScenarioError> {
    let w = multi_parts(kind, sc)?;
    let std = &sc.sensors.stream[w.own_stream].std;
    filter_estimator_3(kind, sc, std, w)
}

/// The pass of a robot log through the filter of `sc`, whose streams are
/// the log's channels (every reading on time).
///
/// # Errors
///
/// [`ScenarioError::Invalid`] for a filter the scenario cannot build.
///
/// # Example
///
/// ```
/// use wmr_scenario::{Estimator, Scenario, log_pass};
/// let sc = Scenario::builtin("exp-line")?;
/// let mut pass = log_pass(Estimator::Ukf, &sc)?;
/// let u = nalgebra::SVector::<f64, 2>::new(8.0, 8.0);
/// let step = pass.step(None, &[(0, [0.0, 0.0, 0.0])], &u).unwrap();
/// assert_eq!(step.scores.fused, 1);
/// // A row's scores alone (what a likelihood sums).
/// let scores = pass.score(Some(0.05), &[(0, [0.1, 0.0, 0.0])], &u).unwrap();
/// assert!(scores.log_likelihood.is_finite());
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn log_pass(kind: Estimator, sc: &Scenario) -> Result<Box<dyn LogPass>, ScenarioError> {
    let w = multi_parts(kind, sc)?;
    let std = &sc.sensors.stream[w.own_stream].std;
    filter_estimator_3(kind, sc, std, ForLog(w))
}

/// The streams of a multi-rate scenario: which is the filter's own, and
/// how each other one is fused.
fn multi_parts(kind: Estimator, sc: &Scenario) -> Result<Multi<'_>, ScenarioError> {
    let streams = &sc.sensors.stream;
    let own_stream = streams
        .iter()
        .position(|s| s.kind.dim() == 3)
        .ok_or_else(|| ScenarioError::invalid("sensors.stream", Problem::NoThreeQuantityStream))?;
    if sc.estimator.slip.model == SlipModel::Icr
        && let Some(i) = streams.iter().position(|s| s.kind == StreamKind::Velocity)
    {
        let field = format!("sensors.stream[{i}].kind");
        return Err(ScenarioError::invalid(field, Problem::IcrOnlyForLogs));
    }
    let bad =
        |i: usize, e| ScenarioError::invalid(format!("sensors.stream[{i}].std"), Problem::Ukf(e));
    let mut fuse = Vec::with_capacity(streams.len());
    for (i, st) in streams.iter().enumerate() {
        fuse.push(if i == own_stream {
            Fuse::Own
        } else if st.kind.dim() == 3 {
            Fuse::ThreeQuantitySensor(
                three_quantity_sensor(sc, st.kind),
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

pub(crate) fn make_estimator(
    kind: Estimator,
    sc: &Scenario,
) -> Result<Box<dyn StepEstimator>, ScenarioError> {
    if kind == Estimator::Oracle {
        return Ok(Box::new(OracleEstimator));
    }
    if sc.estimator.slip.model == SlipModel::Icr {
        return Err(ScenarioError::invalid(
            "estimator.slip.model",
            Problem::IcrOnlyForLogs,
        ));
    }
    let s = &sc.sensors;
    match s.kind {
        SensorKind::Pose => {
            let (h, pick) = (PoseSensor, pose_of);
            filter_estimator_3(kind, sc, &s.pose_std, Single { sc, kind, h, pick })
        }
        SensorKind::Velocity => {
            let (h, pick) = (VelocitySensor { robot: sc.robot }, velocity_of);
            filter_estimator_3(kind, sc, &s.velocity_std, Single { sc, kind, h, pick })
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use wmr_slip::filter::join_state;

    fn exp(latency: f64, form: FilterForm) -> Scenario {
        let mut sc = Scenario::builtin("exp-line").unwrap();
        sc.sensors.stream[0].latency = latency;
        sc.estimator.filter = form;
        sc.validate().unwrap();
        sc
    }

    fn run(sc: &Scenario, arrivals: &[(usize, Arrival)], steps: usize) -> Vec<[f64; 6]> {
        let mut est = make_estimator(Estimator::Ukf, sc).unwrap();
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
}
