//! The simulated robot of the closed loop on its own ([`Plant`]): the true
//! plant of eq 9 with the scenario's slip, actuator, drive limit, encoders
//! and sensors, stepped by whoever holds the estimator and the controller
//! (the closed loop of [`simulate`](crate::simulate), or a user's loop in
//! Python).

use core::borrow::Borrow;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use wmr_slip::{Pose, SlipParams, WheelSpeeds, body_velocity, pose_rate};

use crate::config::{Scenario, SensorKind};
use crate::error::{ScenarioError, StepFailure};
use crate::sensing::{Arrival, Exact, Measurement, StreamState, encoders};

/// Seed of the slip-noise stream for a run seed (independent of the sensor
/// stream).
fn slip_seed(seed: u64) -> u64 {
    seed ^ 0x5EED_511B_u64.rotate_left(17)
}

/// What the plant's sensors gave at one step ([`Plant::sense`]).
#[derive(Clone, Copy, Debug)]
pub struct Sensed {
    /// The step.
    pub k: usize,
    /// Its time (s).
    pub t: f64,
    /// The true slip of this step.
    pub slip: SlipParams,
    /// Its noise-free value.
    pub nominal: SlipParams,
    /// What the encoders report over the last step (zero at the first
    /// step): the filter's input.
    pub encoders: WheelSpeeds,
    pub(crate) m: Measurement,
    kind: SensorKind,
}

impl Sensed {
    /// The pose reading of the single-sensor kinds (`pose`,
    /// `pose_velocity`); none for the others.
    pub fn pose(&self) -> Option<[f64; 3]> {
        matches!(self.kind, SensorKind::Pose | SensorKind::PoseVelocity).then_some(self.m.pose)
    }

    /// The velocity reading of the single-sensor kinds (`velocity`,
    /// `pose_velocity`) over the last step; none for the others.
    pub fn velocity(&self) -> Option<[f64; 3]> {
        matches!(self.kind, SensorKind::Velocity | SensorKind::PoseVelocity)
            .then_some(self.m.velocity)
    }
}

/// The scenario's robot: the plant of eq 9 under the scenario's slip
/// (terrain patches included), its actuator and drive limit, its encoders
/// (with their faults) and its sensors (the single sensor, or the
/// multi-rate streams with their rates and latencies), all seeded.
///
/// One step is [`sense`](Plant::sense), then [`apply`](Plant::apply) with
/// the wheel command. The closed loop of [`simulate`](crate::simulate) is
/// this plant, the scenario's estimator and its [`Controller`](crate::Controller).
/// `S` is the scenario, owned or borrowed.
///
/// # Example
///
/// ```
/// use wmr_scenario::{Plant, Scenario};
/// use wmr_slip::WheelSpeeds;
/// let sc = Scenario::builtin("paper-line")?;
/// let mut plant = Plant::new(&sc, 0)?;
/// for _ in 0..50 {
///     let s = plant.sense()?;
///     assert!(s.pose().is_some());
///     plant.apply(&WheelSpeeds { left: 8.0, right: 8.0 })?;
/// }
/// assert!(plant.truth().x > sc.initial.x);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # References
///
/// - Cui et al., eqs 5–9 (the plant) and Fig. 3 (the loop).
#[derive(Debug)]
pub struct Plant<S: Borrow<Scenario>> {
    sc: S,
    sensor_rng: ChaCha8Rng,
    slip_rng: ChaCha8Rng,
    streams: Vec<StreamState>,
    arrivals: Vec<Arrival>,
    truth: Pose,
    /// The wheel-encoder odometry: the pose dead-reckoned without slip.
    odometry: Pose,
    /// The wheels' actual speed over the last step: what the encoders
    /// report, and where the actuator starts from.
    u_prev: WheelSpeeds,
    slip_prev: SlipParams,
    /// The slip of the step sensed last (what `apply` moves under).
    slip_now: SlipParams,
    /// Per fault: the speed a stuck encoder holds.
    stuck: Vec<Option<f64>>,
    k: usize,
}

impl<S: Borrow<Scenario>> Plant<S> {
    /// The plant of scenario `sc` with run seed `seed` (the streams of
    /// [`simulate`](crate::simulate) with that seed).
    ///
    /// # Errors
    ///
    /// None yet for a validated scenario; the `Result` leaves room for
    /// plant checks.
    pub fn new(sc: S, seed: u64) -> Result<Self, ScenarioError> {
        let s: &Scenario = sc.borrow();
        let streams: Vec<StreamState> = if s.sensors.kind == SensorKind::MultiRate {
            let st = s.sensors.stream.iter().enumerate();
            st.map(|(i, st)| StreamState::new(i, st, &s.faults, s.ts, seed))
                .collect()
        } else {
            Vec::new()
        };
        let slip0 = s.ground().nominal(0.0, s.initial.x, s.initial.y);
        let (initial, faults) = (s.initial, s.faults.len());
        Ok(Self {
            sc,
            sensor_rng: ChaCha8Rng::seed_from_u64(seed),
            slip_rng: ChaCha8Rng::seed_from_u64(slip_seed(seed)),
            arrivals: Vec::with_capacity(streams.len()),
            streams,
            truth: initial,
            odometry: initial,
            u_prev: WheelSpeeds::default(),
            slip_prev: slip0,
            slip_now: slip0,
            stuck: vec![None; faults],
            k: 0,
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        self.sc.borrow()
    }

    /// The true pose now.
    pub fn truth(&self) -> Pose {
        self.truth
    }

    /// The wheel-encoder odometry (dead-reckoned without slip).
    pub fn odometry(&self) -> Pose {
        self.odometry
    }

    /// The wheels' actual speeds over the last step.
    pub fn wheels(&self) -> WheelSpeeds {
        self.u_prev
    }

    /// The next step to sense.
    pub fn step_index(&self) -> usize {
        self.k
    }

    /// The multi-rate readings that reached the filter at the step sensed
    /// last, each with the step it was taken at.
    pub fn arrivals(&self) -> &[Arrival] {
        &self.arrivals
    }

    /// The sensors at this step: the true slip, the single sensor's reading
    /// (pose now, velocity over the last step), the encoders, the odometry,
    /// and the multi-rate readings that arrive now ([`arrivals`](Self::arrivals)).
    ///
    /// # Errors
    ///
    /// [`StepFailure::Plant`] if the odometry's integration fails.
    pub fn sense(&mut self) -> Result<Sensed, StepFailure> {
        let sc: &Scenario = self.sc.borrow();
        let (k, truth) = (self.k, self.truth);
        let t = k as f64 * sc.ts;
        let ground = sc.ground();
        let slip = ground.sample(t, truth.x, truth.y, &mut self.slip_rng);
        let nominal = ground.nominal(t, truth.x, truth.y);
        let body = body_velocity(&sc.robot, &self.slip_prev, &self.u_prev);
        let rate = pose_rate(&truth, &self.slip_prev, &body);
        let kind = sc.sensors.kind;
        let m = if kind == SensorKind::MultiRate {
            Measurement {
                pose: [0.0; 3],
                velocity: [0.0; 3],
            }
        } else {
            self.measurement(&rate)
        };
        let sc: &Scenario = self.sc.borrow();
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
        self.slip_now = slip;
        Ok(Sensed {
            k,
            t,
            slip,
            nominal,
            encoders: measured,
            m,
            kind,
        })
    }

    /// The single-sensor kinds' noisy pose and velocity (both are always
    /// drawn, so the random streams do not depend on the sensor kind).
    fn measurement(&mut self, rate: &wmr_slip::PoseRate) -> Measurement {
        let sc: &Scenario = self.sc.borrow();
        let mut g = || -> f64 { StandardNormal.sample(&mut self.sensor_rng) };
        let ps = sc.sensors.pose_std;
        let vs = sc.sensors.velocity_std;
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

    /// What the wheels do under `command` over the next step: the actuator
    /// from their last speeds, then the drive's limit.
    ///
    /// # Errors
    ///
    /// [`StepFailure::Actuator`] for a command the actuator refuses (not
    /// finite).
    pub fn actuate(&self, command: &WheelSpeeds) -> Result<WheelSpeeds, StepFailure> {
        let sc: &Scenario = self.sc.borrow();
        let wheels = sc.actuator.step(&self.u_prev, command, sc.ts);
        let wheels = wheels.map_err(StepFailure::Actuator)?;
        match &sc.drive {
            Some(d) => d.clamp(&wheels).map_err(StepFailure::Actuator),
            None => Ok(wheels),
        }
    }

    /// The plant (eq 9) over one step with the wheels' actual speeds and
    /// the slip sensed last; the next [`sense`](Self::sense) is the next
    /// step.
    ///
    /// # Errors
    ///
    /// [`StepFailure::Plant`] for a non-finite pose.
    pub fn advance(&mut self, wheels: &WheelSpeeds) -> Result<(), StepFailure> {
        let sc: &Scenario = self.sc.borrow();
        let slip = self.slip_now;
        let body = body_velocity(&sc.robot, &slip, wheels);
        let truth = sc.integrator.step(&self.truth, &slip, &body, sc.ts);
        self.truth = truth.map_err(StepFailure::Plant)?;
        self.truth.theta = wmr_slip::wrap_angle(self.truth.theta);
        self.u_prev = *wheels;
        self.slip_prev = slip;
        self.k += 1;
        Ok(())
    }

    /// [`actuate`](Self::actuate) the command, then
    /// [`advance`](Self::advance): returns what the wheels did.
    ///
    /// # Errors
    ///
    /// As [`actuate`](Self::actuate) and [`advance`](Self::advance).
    pub fn apply(&mut self, command: &WheelSpeeds) -> Result<WheelSpeeds, StepFailure> {
        let wheels = self.actuate(command)?;
        self.advance(&wheels)?;
        Ok(wheels)
    }
}
