//! The closed loop of the paper's Fig. 3 as a pipeline of named steps:
//! [`sense`](ClosedLoop::sense), [`estimate`](ClosedLoop::estimate),
//! [`control`](ClosedLoop::control), [`actuate`](ClosedLoop::actuate),
//! [`record`](ClosedLoop::record) and the plant's
//! [`advance`](ClosedLoop::advance). After each step the loop hands what
//! happened to an [`Observer`] (argmin's observers are the model).

use avoidance_potential::{Obstacle, Obstacles};
use unified_control::Reference;
use wmr_slip::WheelSpeeds;
use wmr_slip::filter::idx;

use crate::config::{Scenario, SensorKind, StreamKind};
use crate::control::{Command, Controller, ScenarioReference};
use crate::error::{ScenarioError, StepFailure};
use crate::estimator::{Estimate, StepEstimator, make_estimator};
use crate::kind::Estimator;
use crate::plant::{Plant, Sensed};
use crate::runlog::{LogRow, Region, RunLog};
use crate::sensing::{Arrival, Readings, Sonar};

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
        cl.step(k, observer, &mut rows)
            .map_err(|cause| ScenarioError::Simulation {
                step: k,
                time: k as f64 * sc.ts,
                cause,
            })?;
    }
    Ok(RunLog {
        filter: kind,
        seed,
        rows,
        estimate_collisions: cl.estimate_collisions,
    })
}

/// What the controller made of one step's estimate.
struct Control {
    reference: Reference,
    command: Command,
    /// Eq 30's V on the true pose with the known obstacles.
    lyapunov: f64,
    known_obstacles: usize,
}

/// The closed loop's state between steps: the scenario's [`Plant`], its
/// estimator, ultrasonic sensing, [`ScenarioReference`] and
/// [`Controller`].
struct ClosedLoop<'a> {
    sc: &'a Scenario,
    plant: Plant<&'a Scenario>,
    reference: ScenarioReference,
    ctl: Controller,
    /// The scenario's obstacles (the controller's, kept apart so the
    /// known ones can be borrowed while the controller steps).
    obstacles: Vec<Obstacle>,
    estimator: Box<dyn StepEstimator>,
    sonar: Option<Sonar>,
    estimate_collisions: usize,
}

impl<'a> ClosedLoop<'a> {
    fn new(sc: &'a Scenario, kind: Estimator, seed: u64) -> Result<Self, ScenarioError> {
        let estimator = make_estimator(kind, sc)?;
        let ctl = Controller::new(sc)?;
        Ok(Self {
            sc,
            plant: Plant::new(sc, seed)?,
            reference: ScenarioReference::new(sc),
            sonar: sc
                .ultrasonic
                .map(|u| Sonar::new(u, seed, ctl.obstacles().len())),
            obstacles: ctl.obstacles().to_vec(),
            ctl,
            estimator,
            estimate_collisions: 0,
        })
    }

    fn multi(&self) -> bool {
        self.sc.sensors.kind == SensorKind::MultiRate
    }

    /// One step of the pipeline, its row pushed onto `rows` (there, not
    /// returned: a returned row was moved twice more on its way into the
    /// log).
    fn step(
        &mut self,
        k: usize,
        observer: &mut dyn Observer,
        rows: &mut Vec<LogRow>,
    ) -> Result<(), StepFailure> {
        let s = self.plant.sense()?;
        let est = self.estimate(k, &s)?;
        let c = self.control(s.t, &est)?;
        let wheels = self.plant.actuate(&c.command.wheels)?;
        rows.push(self.record(&s, &est, &c, &wheels));
        let row = &rows[rows.len() - 1];
        observer.observe(&self.view(k, &s, row));
        self.plant.advance(&wheels)
    }

    /// The estimator's step on this step's readings.
    fn estimate(&mut self, k: usize, s: &Sensed) -> Result<Estimate, StepFailure> {
        let u = nalgebra::SVector::<f64, 2>::new(s.encoders.left, s.encoders.right);
        let readings = Readings {
            single: &s.m,
            arrivals: self.plant.arrivals(),
        };
        let truth = self.plant.truth();
        self.estimator.step(k, &readings, &u, (&truth, &s.slip))
    }

    /// The obstacles the controller knows, the reference, and the
    /// controller's command (stopped wheels where the estimate is inside an
    /// avoidance region).
    fn control(&mut self, t: f64, est: &Estimate) -> Result<Control, StepFailure> {
        let truth = self.plant.truth();
        let known: &[Obstacle] = match self.sonar.as_mut() {
            Some(s) => s.observe(&truth, &est.pose, &self.sc.obstacles, &self.obstacles)?,
            None => &self.obstacles,
        };
        let reference = self.reference.at(t, &est.pose, known);
        let command = self
            .ctl
            .command(&est.pose, &est.slip, &est.var, &reference, known)?;
        if command.out.is_none() {
            self.estimate_collisions += 1;
        }
        let lyapunov = unified_control::lyapunov::lyapunov(
            &truth,
            &est.slip,
            &reference,
            known,
            self.ctl.config(),
        );
        Ok(Control {
            reference,
            command,
            lyapunov,
            known_obstacles: known.len(),
        })
    }

    /// The step's logged row.
    fn record(&self, s: &Sensed, est: &Estimate, c: &Control, wheels: &WheelSpeeds) -> LogRow {
        let truth = self.plant.truth();
        let (truth, slip, nominal, r) = (&truth, &s.slip, &s.nominal, &c.reference);
        let obstacles = &self.obstacles;
        let field = Obstacles(obstacles);
        let out = c.command.out;
        let theta_r = out.map_or(truth.theta, |o| o.theta_r);
        let d_ro = obstacles.iter().map(|o| o.distance(truth.x, truth.y));
        let meas = self.measured_position(s);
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
            meas_x: meas.map(|m| m[0]),
            meas_y: meas.map(|m| m[1]),
            e1: truth.x - r.x,
            e2: truth.y - r.y,
            e3: wmr_slip::wrap_angle(truth.theta - theta_r),
            d_ro: d_ro.fold(f64::INFINITY, f64::min),
            lyapunov: c.lyapunov,
            v_ob: field.value(truth.x, truth.y),
            v: out.map_or(0.0, |o| o.command.v),
            omega: out.map_or(0.0, |o| o.command.omega),
            omega_l: wheels.left,
            omega_r: wheels.right,
            cmd_omega_l: c.command.wheels.left,
            cmd_omega_r: c.command.wheels.right,
            nis: est.nis,
            saturated: out.is_some_and(|o| o.saturated),
            guard_scale: out.map_or(0.0, |o| o.barrier_scale),
            region: Region::of(field.region(truth.x, truth.y)),
            frozen: self.reference.is_frozen(),
            on_patch: self.sc.ground().patch_at(truth.x, truth.y).is_some(),
            known_obstacles: c.known_obstacles,
            fused: if self.multi() {
                est.fused
            } else {
                1 - est.gated
            },
            gated: est.gated,
        }
    }

    /// The position reading that arrived at this step: the single sensor's
    /// pose, or the first camera pose among the multi-rate arrivals.
    fn measured_position(&self, s: &Sensed) -> Option<[f64; 2]> {
        if self.multi() {
            let streams = &self.sc.sensors.stream;
            self.plant
                .arrivals()
                .iter()
                .find(|a| streams[a.stream].kind == StreamKind::CameraPose)
                .map(|a| [a.z[0], a.z[1]])
        } else {
            s.pose().map(|p| [p[0], p[1]])
        }
    }

    /// What the observer sees of step `k`.
    fn view<'v>(&'v self, k: usize, s: &'v Sensed, row: &'v LogRow) -> StepView<'v> {
        StepView {
            k,
            t: s.t,
            encoders: (k > 0).then_some([s.encoders.left, s.encoders.right]),
            pose: s.pose(),
            velocity: s.velocity(),
            arrivals: self.plant.arrivals(),
            row,
        }
    }
}
