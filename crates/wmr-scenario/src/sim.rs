//! The closed loop of the paper's Fig. 3 as a pipeline of named steps:
//! [`sense`](ClosedLoop::sense), [`estimate`](ClosedLoop::estimate),
//! [`control`](ClosedLoop::control), [`actuate`](ClosedLoop::actuate),
//! [`record`](ClosedLoop::record) and the plant's
//! [`advance`](ClosedLoop::advance). After each step the loop hands what
//! happened to an [`Observer`] (argmin's observers are the model).

use avoidance_potential::{Obstacle, Obstacles};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use unified_control::{
    ControlOutput, ControllerConfig, Reference, ReferenceGovernor, UnifiedController,
};
use wmr_slip::filter::idx;
use wmr_slip::{Pose, SlipParams, Terrain, WheelSpeeds, body_velocity, pose_rate};

use crate::config::{Scenario, SensorKind};
use crate::error::{Problem, ScenarioError, StepFailure};
use crate::estimator::{Estimate, StepEstimator, make_estimator};
use crate::kind::Estimator;
use crate::runlog::{LogRow, Region, RunLog};
use crate::sensing::{Arrival, Exact, Measurement, Readings, Sonar, StreamState, encoders};

/// What the closed loop hands its [`Observer`] after each step.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// The step.
    pub k: usize,
    /// Its time (s).
    pub t: f64,
    /// What the encoders reported over the step that ends now (none at
    /// the first step): `[omega_l, omega_r]`, the filter's input.
    pub encoders: Option<[f64; 2]>,
    /// The pose reading of the single-sensor kinds (`pose`,
    /// `pose_velocity`), if the scenario's sensor has one.
    pub pose: Option<[f64; 3]>,
    /// The velocity reading of the single-sensor kinds (`velocity`,
    /// `pose_velocity`), if the scenario's sensor has one.
    pub velocity: Option<[f64; 3]>,
    /// The multi-rate readings that reached the filter at this step, each
    /// with the step it was taken at.
    pub arrivals: &'a [Arrival],
    /// The step's logged row.
    pub row: &'a LogRow,
}

/// Watches a closed loop step by step (a recorder, a live display, a
/// robot-log writer).
///
/// # Example
///
/// ```
/// use wmr_scenario::{Estimator, Observer, Scenario, StepView, simulate_observed};
/// struct Peak(f64);
/// impl Observer for Peak {
///     fn observe(&mut self, s: &StepView<'_>) {
///         self.0 = self.0.max(s.row.omega_l.abs());
///     }
/// }
/// let sc = Scenario::builtin("paper-line")?;
/// let mut peak = Peak(0.0);
/// simulate_observed(&sc, Estimator::Ukf, 0, &mut peak)?;
/// assert!(peak.0 <= sc.controller.omega_max + 1e-9);
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub trait Observer {
    /// Called once per step, after the step's row is recorded.
    fn observe(&mut self, step: &StepView<'_>);
}

/// Observes nothing.
impl Observer for () {
    fn observe(&mut self, _: &StepView<'_>) {}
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
/// let log = wmr_scenario::simulate(&sc, wmr_scenario::Estimator::Aukf, 0)?;
/// assert_eq!(log.rows.len(), sc.steps());
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn simulate(sc: &Scenario, kind: Estimator, seed: u64) -> Result<RunLog, ScenarioError> {
    simulate_observed(sc, kind, seed, &mut ())
}

/// Run one closed loop and hand every step to `observer`.
///
/// # Errors
///
/// As [`simulate`].
///
/// # Example
///
/// See [`Observer`].
pub fn simulate_observed(
    sc: &Scenario,
    kind: Estimator,
    seed: u64,
    observer: &mut dyn Observer,
) -> Result<RunLog, ScenarioError> {
    let mut cl = ClosedLoop::new(sc, kind, seed)?;
    let steps = sc.steps();
    let mut rows = Vec::with_capacity(steps);
    for k in 0..steps {
        let row = cl
            .step(k, observer)
            .map_err(|cause| ScenarioError::Simulation {
                step: k,
                time: k as f64 * sc.ts,
                cause,
            })?;
        rows.push(row);
    }
    Ok(RunLog {
        filter: kind,
        seed,
        rows,
        estimate_collisions: cl.estimate_collisions,
    })
}

/// What the sensors gave at one step.
struct Sensed {
    t: f64,
    /// The true slip of this step and its nominal value.
    slip: SlipParams,
    nominal: SlipParams,
    /// The single-sensor kinds' measurement.
    m: Measurement,
    /// What the encoders report over the last step.
    measured: WheelSpeeds,
}

/// What the controller made of one step's estimate.
struct Control {
    reference: Reference,
    command: WheelSpeeds,
    out: Option<ControlOutput>,
    /// Eq 30's V on the true pose with the known obstacles.
    lyapunov: f64,
    known_obstacles: usize,
}

/// The closed loop's state between steps.
struct ClosedLoop<'a> {
    sc: &'a Scenario,
    cfg: ControllerConfig,
    ctl: UnifiedController,
    governor: ReferenceGovernor<unified_control::UnicycleReference>,
    estimator: Box<dyn StepEstimator>,
    obstacles: Vec<Obstacle>,
    ground: Terrain<'a>,
    sensor_rng: ChaCha8Rng,
    slip_rng: ChaCha8Rng,
    streams: Vec<StreamState>,
    arrivals: Vec<Arrival>,
    sonar: Option<Sonar>,
    truth: Pose,
    /// The wheel-encoder odometry: the pose dead-reckoned without slip.
    odometry: Pose,
    /// The wheels' actual speed over the last step: what the encoders
    /// report to the filter, and where the actuator starts from.
    u_prev: WheelSpeeds,
    slip_prev: SlipParams,
    /// Per fault: the speed a stuck encoder holds.
    stuck: Vec<Option<f64>>,
    estimate_collisions: usize,
}

impl<'a> ClosedLoop<'a> {
    fn new(sc: &'a Scenario, kind: Estimator, seed: u64) -> Result<Self, ScenarioError> {
        let obstacles: Vec<Obstacle> = sc.obstacles()?;
        let estimator = make_estimator(kind, sc)?;
        let cfg = sc.controller_config();
        let ctl = UnifiedController::new(cfg)
            .map_err(|e| ScenarioError::invalid("controller", Problem::Control(e)))?;
        let streams: Vec<StreamState> = if sc.sensors.kind == SensorKind::MultiRate {
            let st = sc.sensors.stream.iter().enumerate();
            st.map(|(i, st)| StreamState::new(i, st, &sc.faults, sc.ts, seed))
                .collect()
        } else {
            Vec::new()
        };
        let ground = sc.ground();
        Ok(Self {
            sc,
            cfg,
            ctl,
            governor: ReferenceGovernor::new(sc.reference, sc.controller.detection_policy),
            estimator,
            sonar: sc.ultrasonic.map(|u| Sonar::new(u, seed, obstacles.len())),
            obstacles,
            sensor_rng: ChaCha8Rng::seed_from_u64(seed),
            slip_rng: ChaCha8Rng::seed_from_u64(slip_seed(seed)),
            arrivals: Vec::with_capacity(streams.len()),
            streams,
            truth: sc.initial,
            odometry: sc.initial,
            u_prev: WheelSpeeds::default(),
            slip_prev: ground.nominal(0.0, sc.initial.x, sc.initial.y),
            ground,
            stuck: vec![None; sc.faults.len()],
            estimate_collisions: 0,
        })
    }

    fn multi(&self) -> bool {
        self.sc.sensors.kind == SensorKind::MultiRate
    }

    /// One step of the pipeline.
    fn step(&mut self, k: usize, observer: &mut dyn Observer) -> Result<LogRow, StepFailure> {
        let s = self.sense(k)?;
        let est = self.estimate(k, &s)?;
        let c = self.control(s.t, &est)?;
        let wheels = self.actuate(&c.command)?;
        let row = self.record(&s, &est, &c, &wheels);
        observer.observe(&self.view(k, &s, &row));
        self.advance(&s.slip, &wheels)?;
        Ok(row)
    }

    /// The sensors at step `k`: the true slip, the single sensor's reading
    /// (pose now, velocity over the last step), the encoders, the
    /// odometry, and the multi-rate readings that arrive now.
    fn sense(&mut self, k: usize) -> Result<Sensed, StepFailure> {
        let sc = self.sc;
        let t = k as f64 * sc.ts;
        let truth = self.truth;
        let slip = self.ground.sample(t, truth.x, truth.y, &mut self.slip_rng);
        let nominal = self.ground.nominal(t, truth.x, truth.y);
        let body = body_velocity(&sc.robot, &self.slip_prev, &self.u_prev);
        let rate = pose_rate(&truth, &self.slip_prev, &body);
        let m = if self.multi() {
            Measurement {
                pose: [0.0; 3],
                velocity: [0.0; 3],
            }
        } else {
            self.measurement(&rate)
        };
        // What the encoders report over the last step: the filter's input,
        // and what the odometry integrates (without slip).
        let measured = encoders(&sc.faults, t, &self.u_prev, &mut self.stuck);
        if k > 0 {
            let none = SlipParams::NONE;
            let body = body_velocity(&sc.robot, &none, &measured);
            let odometry = sc.integrator.step(&self.odometry, &none, &body, sc.ts);
            self.odometry = odometry.map_err(StepFailure::Plant)?;
            self.odometry.theta = wmr_slip::wrap_angle(self.odometry.theta);
        }
        self.arrivals.clear();
        let now = Exact {
            pose: truth,
            odometry: self.odometry,
            rate: [rate.x, rate.y, rate.theta],
        };
        for st in &mut self.streams {
            st.tick(k, t, &now, &mut self.arrivals);
        }
        Ok(Sensed {
            t,
            slip,
            nominal,
            m,
            measured,
        })
    }

    /// The single-sensor kinds' noisy pose and velocity (both are always
    /// drawn, so the random streams do not depend on the sensor kind).
    fn measurement(&mut self, rate: &wmr_slip::PoseRate) -> Measurement {
        let mut g = || -> f64 { StandardNormal.sample(&mut self.sensor_rng) };
        let ps = self.sc.sensors.pose_std;
        let vs = self.sc.sensors.velocity_std;
        let truth = &self.truth;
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
    }

    /// The estimator's step on this step's readings.
    fn estimate(&mut self, k: usize, s: &Sensed) -> Result<Estimate, StepFailure> {
        let u = nalgebra::SVector::<f64, 2>::new(s.measured.left, s.measured.right);
        let readings = Readings {
            single: &s.m,
            arrivals: &self.arrivals,
        };
        self.estimator
            .step(k, &readings, &u, (&self.truth, &s.slip))
    }

    /// The obstacles the controller knows, the reference, and the
    /// controller's command (stopped wheels where the estimate is inside an
    /// avoidance region).
    fn control(&mut self, t: f64, est: &Estimate) -> Result<Control, StepFailure> {
        let known: &[Obstacle] = match self.sonar.as_mut() {
            Some(s) => s.observe(&self.truth, &est.pose, &self.sc.obstacles, &self.obstacles)?,
            None => &self.obstacles,
        };
        let region_est = Obstacles(known).region(est.pose.x, est.pose.y);
        let reference = self.governor.reference(t, region_est, known);
        let (command, out) = match self.ctl.step(&est.pose, &est.slip, &reference, known) {
            Ok(out) => (out.wheels, Some(out)),
            Err(unified_control::ControlError::Collision { .. }) => {
                self.estimate_collisions += 1;
                (WheelSpeeds::default(), None)
            }
            Err(e) => return Err(StepFailure::Controller(e)),
        };
        let lyapunov = unified_control::lyapunov::lyapunov(
            &self.truth,
            &est.slip,
            &reference,
            known,
            &self.cfg,
        );
        Ok(Control {
            reference,
            command,
            out,
            lyapunov,
            known_obstacles: known.len(),
        })
    }

    /// The wheels follow the command through the actuator (and within the
    /// drive's limit); what they do is what the encoders report next.
    fn actuate(&self, command: &WheelSpeeds) -> Result<WheelSpeeds, StepFailure> {
        let sc = self.sc;
        let wheels = sc.actuator.step(&self.u_prev, command, sc.ts);
        let wheels = wheels.map_err(StepFailure::Actuator)?;
        match &sc.drive {
            Some(d) => d.clamp(&wheels).map_err(StepFailure::Actuator),
            None => Ok(wheels),
        }
    }

    /// The step's logged row.
    fn record(&self, s: &Sensed, est: &Estimate, c: &Control, wheels: &WheelSpeeds) -> LogRow {
        let (truth, slip, nominal, r) = (&self.truth, &s.slip, &s.nominal, &c.reference);
        let field = Obstacles(&self.obstacles);
        let theta_r = c.out.map_or(truth.theta, |o| o.theta_r);
        let d_ro = self.obstacles.iter().map(|o| o.distance(truth.x, truth.y));
        LogRow {
            t: s.t,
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
            ref_x: r.x,
            ref_y: r.y,
            e1: truth.x - r.x,
            e2: truth.y - r.y,
            e3: wmr_slip::wrap_angle(truth.theta - theta_r),
            d_ro: d_ro.fold(f64::INFINITY, f64::min),
            lyapunov: c.lyapunov,
            v_ob: field.value(truth.x, truth.y),
            v: c.out.map_or(0.0, |o| o.command.v),
            omega: c.out.map_or(0.0, |o| o.command.omega),
            omega_l: wheels.left,
            omega_r: wheels.right,
            cmd_omega_l: c.command.left,
            cmd_omega_r: c.command.right,
            nis: est.nis,
            saturated: c.out.is_some_and(|o| o.saturated),
            guard_scale: c.out.map_or(0.0, |o| o.barrier_scale),
            region: Region::of(field.region(truth.x, truth.y)),
            frozen: self.governor.is_frozen(),
            on_patch: self.ground.patch_at(truth.x, truth.y).is_some(),
            known_obstacles: c.known_obstacles,
            fused: if self.multi() {
                est.fused
            } else {
                1 - est.gated
            },
            gated: est.gated,
        }
    }

    /// What the observer sees of step `k`.
    fn view<'v>(&'v self, k: usize, s: &'v Sensed, row: &'v LogRow) -> StepView<'v> {
        let kind = self.sc.sensors.kind;
        let pose = matches!(kind, SensorKind::Pose | SensorKind::PoseVelocity);
        let velocity = matches!(kind, SensorKind::Velocity | SensorKind::PoseVelocity);
        StepView {
            k,
            t: s.t,
            encoders: (k > 0).then_some([s.measured.left, s.measured.right]),
            pose: pose.then_some(s.m.pose),
            velocity: velocity.then_some(s.m.velocity),
            arrivals: &self.arrivals,
            row,
        }
    }

    /// The plant (eq 9) over one step with the wheels' actual speeds.
    fn advance(&mut self, slip: &SlipParams, wheels: &WheelSpeeds) -> Result<(), StepFailure> {
        let sc = self.sc;
        let body = body_velocity(&sc.robot, slip, wheels);
        let truth = sc.integrator.step(&self.truth, slip, &body, sc.ts);
        self.truth = truth.map_err(StepFailure::Plant)?;
        self.truth.theta = wmr_slip::wrap_angle(self.truth.theta);
        self.u_prev = *wheels;
        self.slip_prev = *slip;
        Ok(())
    }
}
