//! Scenario files (TOML) and their validation.

use serde::{Deserialize, Serialize};
use ukf_adaptive::{
    AdaptOptions, AdaptTarget, ForgettingFactor, MatchSignal, Normalisation, QStructure, SageHusa,
};
use ukf_core::{CholeskyPolicy, FactorOrder, FilterOptions, SigmaFamily, SigmaRedraw};
use unified_control::{
    ControllerConfig, DetectionPolicy, DiscreteBarrier, Gains, KanayamaGains, Law, Parking,
    SafetyMargins, SignConvention, Stop, ThetaRate, TimeScaled, UnicycleReference,
};
use wmr_slip::{
    Actuator, Gearmotor, Integrator, Patch, Pose, Robot, Saturation, SlipBounds, SlipDynamics,
    SlipParams, SlipProfile, Terrain, WheelLimits,
};

use crate::error::{Problem, Quantity, ScenarioError};

/// One obstacle as written in a scenario file (`alpha_c`, `beta_c` default
/// to 1, a circle; the radii are required).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// x_o (m).
    pub x: f64,
    /// y_o (m).
    pub y: f64,
    /// Avoidance radius l (m).
    pub l: f64,
    /// Detection radius L (m).
    pub big_l: f64,
    /// Ellipse coefficient α_c.
    #[serde(default = "one")]
    pub alpha_c: f64,
    /// Ellipse coefficient β_c.
    #[serde(default = "one")]
    pub beta_c: f64,
}

fn one() -> f64 {
    1.0
}

/// Which quantities the sensors measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// Pose `[x, y, θ]`.
    Pose,
    /// The paper's "observed output" `[ẋ, ẏ, θ̇]`.
    Velocity,
    /// Both (default for the paper studies; see `docs/reproduction.md`).
    PoseVelocity,
    /// Several sensors, each at its own rate: the `[[sensors.stream]]`
    /// list (section 5.2's encoders and camera).
    MultiRate,
}

/// What one sensor stream measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StreamKind {
    /// Wheel-encoder odometry: the pose dead-reckoned from the wheels'
    /// actual speeds with the no-slip kinematics, from the true initial
    /// pose, so it drifts under slip; `std` is white noise on each reading
    /// `[x, y, θ]`.
    Odometry,
    /// A camera's pose `[x, y, θ]` of the true robot.
    CameraPose,
    /// A camera's heading `[θ]` only.
    CameraHeading,
    /// Velocities `[ẋ, ẏ, θ̇]` over the last step (the paper's observed
    /// output).
    Velocity,
}

impl StreamKind {
    /// How many quantities a reading has.
    pub fn dim(self) -> usize {
        match self {
            StreamKind::CameraHeading => 1,
            StreamKind::Odometry | StreamKind::CameraPose | StreamKind::Velocity => 3,
        }
    }
}

/// One sensor of a multi-rate scenario (`[[sensors.stream]]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorStream {
    /// What it measures.
    pub kind: StreamKind,
    /// Standard deviation of each quantity of a reading (3 values; 1 for
    /// `camera_heading`). The filter's R is `(r_scale · std)²`.
    pub std: Vec<f64>,
    /// Readings per second (Hz); omitted: one per control step. At most
    /// `1 / ts`. A reading is taken at the first step at or after each
    /// multiple of `1 / rate`.
    #[serde(default)]
    pub rate: Option<f64>,
    /// Time from taking a reading to its arrival at the filter (s), rounded
    /// to whole steps; the filter fuses it at the time it was taken and
    /// re-runs the steps since. Omitted: 0.
    #[serde(default)]
    pub latency: f64,
}

/// A wheel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wheel {
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
}

/// A sensor fault injected into a run (`[[faults]]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// No readings from `sensors.stream[stream]` for `from ≤ t < to`.
    Outage {
        /// Index into `sensors.stream`.
        stream: usize,
        /// Start (s).
        from: f64,
        /// End (s).
        to: f64,
    },
    /// Each reading of `sensors.stream[stream]` is, with probability
    /// `fraction`, off by `magnitude` (m in a uniformly random direction for
    /// poses, m/s for velocities, rad for a heading), drawn from a stream
    /// of its own (the clean noise is unchanged).
    Outliers {
        /// Index into `sensors.stream`.
        stream: usize,
        /// Probability of an outlier per reading.
        fraction: f64,
        /// Size of the offset.
        magnitude: f64,
    },
    /// The `wheel`'s encoder reports the speed it had at `from` until `to`
    /// (the filter's input and the odometry see it; the wheel does not).
    StuckEncoder {
        /// Which wheel.
        wheel: Wheel,
        /// Start (s).
        from: f64,
        /// End (s).
        to: f64,
    },
}

/// The most steps a reading may be late (the filter's replay buffer).
pub const MAX_LATENCY_STEPS: usize = 100;

/// The largest adaptive window the runner supports (the window's const
/// capacity).
pub const MAX_WINDOW: usize = 200;

/// The most steps a run may have (2 h at T_s = 0.02 s; the log of one step
/// is about 350 bytes, so 126 MB).
pub const MAX_STEPS: usize = 360_000;
/// The most obstacles, terrain patches, sensor streams, and vertices of one
/// polygon a scenario may have.
pub const MAX_ITEMS: usize = 64;
/// The most vertices of one terrain polygon.
pub const MAX_VERTICES: usize = 1024;
/// The largest scenario file read (bytes).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Sensor model: Gaussian noise with these standard deviations. Omitted
/// fields get [`Sensors::default`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    /// What is measured.
    pub kind: SensorKind,
    /// Std of the pose measurement `[x (m), y (m), θ (rad)]`.
    pub pose_std: [f64; 3],
    /// Std of the velocity measurement `[ẋ (m/s), ẏ (m/s), θ̇ (rad/s)]`.
    pub velocity_std: [f64; 3],
    /// The sensors of `kind = "multi_rate"`, fused by one filter, each at
    /// its own rate (ignored otherwise, and then must be empty).
    pub stream: Vec<SensorStream>,
}

/// Obstacle sensing by ultrasonic range finders (section 5.2): the
/// controller knows an obstacle only once it is within `range`, located at
/// the measured range along the true bearing from the *estimated* pose, and
/// averaged over the readings so far.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UltrasonicSpec {
    /// Sensing range (m) to an obstacle's centre; omitted: each obstacle's
    /// detection radius L.
    pub range: Option<f64>,
    /// Standard deviation of each range reading (m).
    pub range_std: f64,
}

impl Default for UltrasonicSpec {
    /// Range L, range noise 2 cm (ours: the paper gives none).
    fn default() -> Self {
        Self {
            range: None,
            range_std: 0.02,
        }
    }
}

impl Default for Sensors {
    /// Pose and velocity, std `[0.02 m, 0.02 m, 0.01 rad]` and
    /// `[0.05 m/s, 0.05 m/s, 0.02 rad/s]` (ours: the paper gives none).
    fn default() -> Self {
        Self {
            kind: SensorKind::PoseVelocity,
            pose_std: [0.02, 0.02, 0.01],
            velocity_std: [0.05, 0.05, 0.02],
            stream: Vec::new(),
        }
    }
}

/// The reference's clock (`unified_control::TimeScaled`, R29): its rate,
/// and where it slows to a stop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceTiming {
    /// The clock's rate in (0, 1], or `"auto"` (default): slowed to the
    /// speed the `[actuator]` can follow
    /// (`ControllerConfig::drive_speed`; 1 for the ideal drive).
    pub rate: RateSpec,
    /// Slow to a standstill from `at` over `over` seconds; omitted: never.
    pub stop: Option<Stop>,
}

impl Default for ReferenceTiming {
    fn default() -> Self {
        Self {
            rate: RateSpec::Auto(Auto::Auto),
            stop: None,
        }
    }
}

/// A clock rate, or `"auto"`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RateSpec {
    /// `rate = 0.5`.
    Fixed(f64),
    /// `rate = "auto"`.
    Auto(Auto),
}

/// The word `"auto"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Auto {
    /// Chosen from the drive.
    Auto,
}

/// The discrete barrier of a scenario: its γ, or `"none"`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BarrierSpec {
    /// `barrier_gamma = 0.5`.
    Gamma(f64),
    /// `barrier_gamma = "none"`: no barrier.
    Off(NoBarrier),
}

/// The word `"none"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoBarrier {
    /// No barrier.
    None,
}

impl BarrierSpec {
    fn to_config(self) -> Option<DiscreteBarrier> {
        match self {
            BarrierSpec::Gamma(gamma) => Some(DiscreteBarrier { gamma }),
            BarrierSpec::Off(NoBarrier::None) => None,
        }
    }
    fn from_config(b: Option<DiscreteBarrier>) -> Self {
        b.map_or(BarrierSpec::Off(NoBarrier::None), |b| {
            BarrierSpec::Gamma(b.gamma)
        })
    }
}

/// Controller settings (`unified-control`). A field that a scenario file
/// omits gets the library's default ([`ControllerConfig::default`], and
/// [`DetectionPolicy::default`] for the reference governor).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// The tracking law: `"feed_forward"` (the repaired default, R23),
    /// `"printed"` (eq 33) or `"kanayama"` (the baseline).
    pub law: Law,
    /// k₁.
    pub k1: f64,
    /// k₂.
    pub k2: f64,
    /// The feed-forward law's bound on the feedback speed (m/s); `inf`
    /// for none.
    pub feedback_limit: f64,
    /// Gains of the Kanayama baseline.
    pub kanayama: KanayamaGains,
    /// Per-wheel limit ω_max (rad/s).
    pub omega_max: f64,
    /// Saturation policy.
    pub saturation: Saturation,
    /// Sign convention.
    pub convention: SignConvention,
    /// θ̇_r estimator.
    pub theta_rate: ThetaRate,
    /// Reference policy inside the detection region.
    pub detection_policy: DetectionPolicy,
    /// Discrete barrier γ, or `"none"`.
    pub barrier_gamma: BarrierSpec,
    /// Lyapunov step guard with a frozen reference.
    pub lyapunov_guard: bool,
    /// Schedule the feed-forward law's gains to the `[actuator]` (R29).
    pub schedule: bool,
    /// The safety filter behind the law (R29).
    pub safety: SafetySpec,
    /// The goal tolerance at a standing reference (R29).
    pub parking: ParkingSpec,
}

/// The goal tolerance at a standing reference (`unified_control::Parking`,
/// R29). Omitted fields get the library's [`Parking::DEFAULT`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParkingSpec {
    /// Whether the robot parks (default: on).
    pub enabled: bool,
    /// `‖E‖` within which the heading is held (m).
    pub radius: f64,
    /// `‖E‖` at which it tracks again (m).
    pub release: f64,
    /// The along-track dead band (m).
    pub tolerance: f64,
}

impl Default for ParkingSpec {
    fn default() -> Self {
        let p = ControllerConfig::default()
            .parking
            .unwrap_or(Parking::DEFAULT);
        Self {
            enabled: ControllerConfig::default().parking.is_some(),
            radius: p.radius,
            release: p.release,
            tolerance: p.tolerance,
        }
    }
}

/// The safety filter behind the law (`unified_control::SafetyFilter`,
/// R29): it knows the scenario's `[actuator]` (lag and acceleration limit),
/// `controller.omega_max` and `ts`. Omitted fields get the library's
/// [`SafetyMargins::default`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySpec {
    /// Whether the filter runs (default: on).
    pub enabled: bool,
    /// Clearance kept beyond the braking distance (m).
    pub margin: f64,
    /// Position and slip uncertainty, in standard deviations of the
    /// estimate.
    pub sigmas: f64,
}

impl Default for SafetySpec {
    fn default() -> Self {
        let m = SafetyMargins::default();
        Self {
            enabled: true,
            margin: m.margin,
            sigmas: m.sigmas,
        }
    }
}

impl SafetySpec {
    /// The library's margins with these values.
    pub fn margins(&self) -> SafetyMargins {
        SafetyMargins {
            margin: self.margin,
            sigmas: self.sigmas,
        }
    }
}

impl Default for ControllerSpec {
    fn default() -> Self {
        let c = ControllerConfig::default();
        Self {
            law: c.law,
            k1: c.gains.k1,
            k2: c.gains.k2,
            feedback_limit: c.feedback_limit.unwrap_or(f64::INFINITY),
            kanayama: c.kanayama,
            omega_max: c.limits.left,
            saturation: c.saturation,
            convention: c.convention,
            theta_rate: c.theta_rate,
            detection_policy: DetectionPolicy::default(),
            barrier_gamma: BarrierSpec::from_config(c.barrier),
            lyapunov_guard: c.lyapunov_guard,
            schedule: c.schedule,
            safety: SafetySpec::default(),
            parking: ParkingSpec::default(),
        }
    }
}

/// Settings of the adaptive schemes. Omitted fields get the library's
/// defaults ([`AdaptOptions::default`], the schemes' constants) and the
/// paper's window L̄ = 100.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveSpec {
    /// Window L̄ of the matching schemes (the paper: 100).
    pub window: usize,
    /// Signal E of eq 20.
    pub signal: MatchSignal,
    /// Sum or mean in eq 20.
    pub normalisation: Normalisation,
    /// Adapt Q, R or both.
    pub target: AdaptTarget,
    /// Part of Q that is adapted.
    pub q_structure: QStructure,
    /// Eigenvalue floor of Q.
    pub q_floor: f64,
    /// Eigenvalue ceiling of Q.
    pub q_ceiling: f64,
    /// Eigenvalue floor of R.
    pub r_floor: f64,
    /// Eigenvalue ceiling of R.
    pub r_ceiling: f64,
    /// Forgetting factor α of the forgetting-factor scheme.
    pub forgetting: f64,
    /// Fading factor b of Sage–Husa.
    pub fading: f64,
    /// The adapted `Q` and `R` stay within this factor of the nominal ones
    /// in every direction ([`ukf_adaptive::Bounded`]): the guard that keeps
    /// an adaptive scheme from running away on data its model does not fit.
    /// `inf`: no guard (the paper's schemes as printed). Default 2.
    pub ratio_max: f64,
    /// The NIS-consistency fallback of the guard
    /// ([`ukf_adaptive::Bounded::with_consistency`], z = 1.96): while the
    /// NIS under the nominal noise, averaged over this many updates, is
    /// consistent, the filter keeps the nominal noise. 0: off (the paper's
    /// schemes). Default 100.
    pub consistency_window: usize,
}

impl Default for AdaptiveSpec {
    fn default() -> Self {
        let o = AdaptOptions::default();
        Self {
            window: 100,
            signal: MatchSignal::default(),
            normalisation: Normalisation::default(),
            target: o.target,
            q_structure: o.q_structure,
            q_floor: o.q_bounds.floor,
            q_ceiling: o.q_bounds.ceiling,
            r_floor: o.r_bounds.floor,
            r_ceiling: o.r_bounds.ceiling,
            forgetting: ForgettingFactor::<1, 1>::DEFAULT_FACTOR,
            fading: SageHusa::<1, 1>::DEFAULT_FACTOR,
            ratio_max: 2.0,
            consistency_window: 100,
        }
    }
}

/// Which `ukf-core` filter estimates the joint pose/slip state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterForm {
    /// [`ukf_core::Ukf`], additive noise (eq 15). The default.
    #[default]
    Additive,
    /// [`ukf_core::SquareRootUkf`].
    SquareRoot,
    /// [`ukf_core::AugmentedUkf`], noise in the sigma points (eq 13).
    Augmented,
    /// `ukf_core::dynamic::DynUkf` (faer, run-time sizes) through
    /// `dynamic::Fixed`.
    Dynamic,
}

impl FilterForm {
    /// Every form.
    pub const ALL: [FilterForm; 4] = [
        FilterForm::Additive,
        FilterForm::SquareRoot,
        FilterForm::Augmented,
        FilterForm::Dynamic,
    ];
    /// The name used in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FilterForm::Additive => "additive",
            FilterForm::SquareRoot => "square_root",
            FilterForm::Augmented => "augmented",
            FilterForm::Dynamic => "dynamic",
        }
    }
    /// Parse a name.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming `estimator.filter`.
    pub fn parse(s: &str) -> Result<Self, ScenarioError> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                ScenarioError::invalid(
                    "estimator.filter",
                    Problem::UnknownName("additive, square_root, augmented, dynamic"),
                )
            })
    }
}

/// Estimator settings (`ukf-core`, `ukf-adaptive`). Omitted fields get
/// [`EstimatorSpec::default`] (the filter options from
/// [`FilterOptions::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSpec {
    /// Which filter.
    pub filter: FilterForm,
    /// Sigma-point family (the paper: α = 1, β = 2, κ = 0).
    pub sigma: SigmaFamily,
    /// Whether the update redraws its sigma points.
    pub redraw: SigmaRedraw,
    /// What a failed Cholesky does.
    pub cholesky: CholeskyPolicy,
    /// The order of the additive and augmented filters' Cholesky
    /// arithmetic ([`FactorOrder`]: `pipelined`, the default and the
    /// committed results' bits, or `sequential`, slower in other last bits);
    /// the square-root and dynamic filters ignore it.
    pub factor: FactorOrder,
    /// Diagonal of P₀ on `[x, y, θ, i_R, i_L, δ]`.
    pub p0: [f64; 6],
    /// Diagonal of Q on `[x, y, θ, i_R, i_L, δ]` (the UKF's fixed Q and the
    /// adaptive schemes' nominal one).
    pub q: [f64; 6],
    /// The filter's R is `r_scale² ×` the true sensor covariance.
    pub r_scale: f64,
    /// Initial slip estimate (the paper: zero).
    pub initial_slip: SlipParams,
    /// Innovation gating: a reading whose NIS exceeds the χ² quantile of
    /// this probability (for its dimension) is rejected and reported, like
    /// robot_localization's Mahalanobis threshold; omitted: no gating (the
    /// paper's filter).
    pub gate: Option<f64>,
    /// After this many rejections in a row of one sensor the gate lets its
    /// next reading through: a filter that has drifted off would otherwise
    /// reject every good reading from then on (lock-out).
    pub gate_streak: usize,
    /// Adaptive-scheme settings.
    pub adaptive: AdaptiveSpec,
    /// How the estimated slip evolves and the bounds that keep it
    /// physical (`[estimator.slip]`).
    pub slip: SlipModelSpec,
}

/// The filter's slip model (`[estimator.slip]`): its dynamics and bounds.
/// Omitted fields get [`SlipModelSpec::default`].
///
/// # Example
///
/// ```
/// use wmr_scenario::SlipModelSpec;
/// use wmr_slip::SlipDynamics;
/// let s: SlipModelSpec = toml::from_str("dynamics = { kind = \"random_walk\" }").unwrap();
/// assert_eq!(s.dynamics, SlipDynamics::RandomWalk);
/// assert_eq!(s.bounds, SlipModelSpec::default().bounds);
/// ```
///
/// # References
///
/// Cui et al., eq 10; `docs/reproduction.md` R27.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlipModelSpec {
    /// What the three parameter states are: the paper's slip ratios or a
    /// skid-steer robot's ICRs.
    pub model: SlipModel,
    /// How the slip states evolve; `q`'s slip entries are a variance per
    /// step for the paper's random walk and per metre of wheel travel
    /// otherwise.
    pub dynamics: SlipDynamics,
    /// The bounds kept by estimate projection.
    pub bounds: SlipBounds,
    /// A robot log's wheel speeds whose mean surface speed is below this
    /// (m/s) are taken as a standstill, zero
    /// ([`wmr_slip::standstill`]); 0 (the default): none.
    pub standstill: f64,
}

/// What the filter's three parameter states are (`estimator.slip.model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum SlipModel {
    /// The paper's slip ratios `i_R, i_L` and lateral slip δ (eqs 1–9):
    /// a differential drive whose wheels slip. The default.
    #[default]
    SlipRatios,
    /// A skid-steer robot's instantaneous centres of rotation `y_L, y_R,
    /// x_v` ([`wmr_slip::IcrProcess`]), starting at the robot's geometry
    /// (`±b/2`, 0) and reverting to it. For robot logs with pose, odometry
    /// or heading readings (`wmr estimate`, `wmr tune`, `wmr evaluate`);
    /// the closed loop's plant and controller are the slip-ratio model's.
    Icr,
}

impl Default for EstimatorSpec {
    /// The additive UKF with [`FilterOptions::default`] (the paper's sigma
    /// points), P₀ = diag(1e-4 × 3, 1e-2 × 3), Q = diag(2e-6 × 3, 1e-4 × 3)
    /// (ours: the paper gives neither), R equal to the sensors' covariance,
    /// zero initial slip, no gating (a streak of 5 when gating is on, ours).
    fn default() -> Self {
        let o = FilterOptions::default();
        Self {
            filter: FilterForm::default(),
            sigma: o.family,
            redraw: o.redraw,
            cholesky: o.cholesky,
            factor: o.factor,
            p0: [1e-4, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2],
            q: [2e-6, 2e-6, 2e-6, 1e-4, 1e-4, 1e-4],
            r_scale: 1.0,
            initial_slip: SlipParams::NONE,
            gate: None,
            gate_streak: 5,
            adaptive: AdaptiveSpec::default(),
            slip: SlipModelSpec::default(),
        }
    }
}

impl Scenario {
    /// The filter's process model: the scenario's robot, integrator and
    /// slip dynamics, reverting (if at all) to `estimator.initial_slip` (or,
    /// for the ICR model, to the robot's nominal ICRs).
    pub fn process(&self) -> wmr_slip::filter::Kinematics {
        use wmr_slip::filter::{Kinematics, SlipProcess};
        match self.estimator.slip.model {
            SlipModel::SlipRatios => Kinematics::SlipRatios(SlipProcess {
                robot: self.robot,
                integrator: self.integrator,
                dynamics: self.estimator.slip.dynamics,
                mean: self.estimator.initial_slip,
            }),
            SlipModel::Icr => Kinematics::Icr(wmr_slip::IcrProcess {
                robot: self.robot,
                dynamics: self.estimator.slip.dynamics,
                mean: wmr_slip::IcrParams::of_robot(&self.robot),
            }),
        }
    }

    /// The filter's initial state: the `[initial]` pose, then the initial
    /// slip (`estimator.initial_slip`) or the robot's nominal ICRs.
    pub fn initial_state(&self) -> nalgebra::SVector<f64, 6> {
        let p = &self.initial;
        let s = &self.estimator.initial_slip;
        let rest = match self.estimator.slip.model {
            SlipModel::SlipRatios => [s.i_r, s.i_l, s.delta],
            SlipModel::Icr => {
                let icr = wmr_slip::IcrParams::of_robot(&self.robot);
                [icr.y_l, icr.y_r, icr.x_v]
            }
        };
        nalgebra::SVector::<f64, 6>::from([p.x, p.y, p.theta, rest[0], rest[1], rest[2]])
    }
}

impl EstimatorSpec {
    /// The `ukf-core` options these settings name.
    pub fn filter_options(&self) -> FilterOptions {
        FilterOptions {
            family: self.sigma,
            redraw: self.redraw,
            cholesky: self.cholesky,
            factor: self.factor,
        }
    }
}

/// What the relative settling band is a fraction of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettleReference {
    /// The position error at t = 0 (the default).
    #[default]
    InitialError,
    /// The largest position error before the robot first enters a
    /// detection region, with settling measured over that part of the run
    /// only: the settling from the start and the slip, apart from the
    /// obstacle (for runs that start on the reference, as the paper's
    /// Fig. 8; R25).
    BeforeObstacle,
}

/// Settings of the metrics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSpec {
    /// Settling band as a fraction of the initial (or peak) position error
    /// (the paper's experiments quote 0.5 %).
    pub settle_fraction: f64,
    /// What `settle_fraction` is a fraction of.
    pub settle_reference: SettleReference,
    /// A second, absolute settling band (m).
    pub settle_abs: f64,
    /// A finer absolute band (m), read beside `settle_abs` in the settling
    /// readings ([`Metrics::settling`](crate::Metrics)).
    pub settle_abs_fine: f64,
    /// How long (s) the error must stay inside a band for the run to count
    /// as settled: a run that enters the band less than this before the end
    /// of the part of the run measured has not settled.
    pub settle_dwell: f64,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            settle_fraction: 0.005,
            settle_reference: SettleReference::default(),
            settle_abs: 0.1,
            settle_abs_fine: 0.05,
            settle_dwell: 1.0,
        }
    }
}

/// A complete scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What it reproduces.
    #[serde(default)]
    pub description: String,
    /// Simulated time (s).
    pub duration: f64,
    /// Sampling period T_s (s); omitted: the controller library's.
    #[serde(default = "default_ts")]
    pub ts: f64,
    /// Plant integrator (the paper: Euler).
    #[serde(default)]
    pub integrator: Integrator,
    /// Robot geometry; omitted: the paper's ([`Robot::PAPER`]).
    #[serde(default = "paper_robot")]
    pub robot: Robot,
    /// Each wheel's actuator (the plant's; the controller knows its
    /// acceleration limit and lag: R24, R29). Omitted: ideal.
    #[serde(default)]
    pub actuator: Actuator,
    /// True initial pose.
    pub initial: Pose,
    /// Reference robot (eq 25).
    pub reference: UnicycleReference,
    /// The reference's clock: slowed to the drive, and a stop (R29).
    /// Omitted: `rate = "auto"`, no stop.
    #[serde(default)]
    pub reference_timing: ReferenceTiming,
    /// The drive motors and their gear (the plant clamps the wheels to its
    /// limit; `controller.omega_max` may not exceed it). Omitted: none.
    #[serde(default)]
    pub drive: Option<Gearmotor>,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Injected sensor faults; omitted: none.
    #[serde(default)]
    pub faults: Vec<Fault>,
    /// Obstacle sensing; omitted: the controller knows every obstacle from
    /// the start (section 5.1).
    #[serde(default)]
    pub ultrasonic: Option<UltrasonicSpec>,
    /// True slip over time, outside every terrain patch.
    pub slip: SlipProfile,
    /// Terrain patches with their own slip (`[[terrain]]`); the first
    /// containing the robot wins.
    #[serde(default)]
    pub terrain: Vec<Patch>,
    /// Sensors.
    #[serde(default)]
    pub sensors: Sensors,
    /// Controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// Estimator.
    #[serde(default)]
    pub estimator: EstimatorSpec,
    /// Metrics.
    #[serde(default)]
    pub metrics: MetricsSpec,
}

fn default_ts() -> f64 {
    ControllerConfig::default().ts
}

fn paper_robot() -> Robot {
    Robot::PAPER
}

/// The paper's straight-line study (section 5.1 (1)), as shipped in
/// `scenarios/paper-line.toml`.
pub const PAPER_LINE: &str = include_str!("../scenarios/paper-line.toml");
/// The paper's circle study (section 5.1 (2)), `scenarios/paper-circle.toml`.
pub const PAPER_CIRCLE: &str = include_str!("../scenarios/paper-circle.toml");

/// The experiment on a straight line (section 5.2, Fig. 8) as a simulated
/// testbed, `scenarios/exp-line.toml`.
pub const EXP_LINE: &str = include_str!("../scenarios/exp-line.toml");
/// The experiment on a circle (section 5.2, Fig. 9), `scenarios/exp-circle.toml`.
pub const EXP_CIRCLE: &str = include_str!("../scenarios/exp-circle.toml");

/// The built-in scenarios: `(name, TOML)`.
pub const BUILTINS: &[(&str, &str)] = &[
    ("paper-line", PAPER_LINE),
    ("paper-circle", PAPER_CIRCLE),
    ("exp-line", EXP_LINE),
    ("exp-circle", EXP_CIRCLE),
];

impl Scenario {
    /// Parse and validate TOML.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Parse`] (unknown key, wrong type, missing field — the
    /// message names it and its line), [`ScenarioError::Invalid`] naming the
    /// field and the problem.
    ///
    /// # Example
    ///
    /// ```
    /// let s = wmr_scenario::Scenario::builtin("paper-line")?;
    /// assert_eq!(s.ts, 0.02);
    /// let bad = wmr_scenario::PAPER_LINE.replace("ts = 0.02", "ts = -1.0");
    /// let e = wmr_scenario::Scenario::from_toml(&bad).unwrap_err().to_string();
    /// assert!(e.contains("ts"), "{e}");
    /// # Ok::<(), wmr_scenario::ScenarioError>(())
    /// ```
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(ScenarioError::Parse)?;
        s.validate()?;
        Ok(s)
    }

    /// A built-in scenario by name.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::UnknownScenario`].
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let (_, text) = BUILTINS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            ScenarioError::UnknownScenario {
                path: name.to_string(),
            }
        })?;
        Self::from_toml(text)
    }

    /// Load a built-in by name, or else a TOML file by path.
    ///
    /// # Errors
    ///
    /// As [`from_toml`](Self::from_toml), or [`ScenarioError::Io`].
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if BUILTINS.iter().any(|(n, _)| *n == name_or_path) {
            return Self::builtin(name_or_path);
        }
        let io = |e: std::io::Error| ScenarioError::io(std::path::Path::new(name_or_path), e);
        let len = std::fs::metadata(name_or_path).map_err(io)?.len();
        if len > MAX_FILE_BYTES {
            return Err(ScenarioError::TooLarge {
                what: Quantity::FileBytes,
                requested: u128::from(len),
                limit: u128::from(MAX_FILE_BYTES),
            });
        }
        let text = std::fs::read_to_string(name_or_path).map_err(io)?;
        Self::from_toml(&text)
    }

    /// Number of steps.
    pub fn steps(&self) -> usize {
        (self.duration / self.ts).round() as usize
    }

    /// The obstacles as validated `avoidance-potential` values.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming the obstacle.
    pub fn obstacles(&self) -> Result<Vec<avoidance_potential::Obstacle>, ScenarioError> {
        self.obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                avoidance_potential::Obstacle::new(o.x, o.y, o.l, o.big_l, o.alpha_c, o.beta_c)
                    .map_err(|e| {
                        ScenarioError::invalid(format!("obstacles[{i}]"), Problem::Potential(e))
                    })
            })
            .collect()
    }

    /// The slip everywhere: the base profile and the terrain patches.
    pub fn ground(&self) -> Terrain<'_> {
        Terrain {
            base: &self.slip,
            patches: &self.terrain,
        }
    }

    /// The reference on its clock: the rate (`"auto"`: 1, or the drive's
    /// speed over the reference's, [`ControllerConfig::drive_speed`]) and
    /// the stop.
    pub fn timed_reference(&self) -> TimeScaled<UnicycleReference> {
        let rate = match self.reference_timing.rate {
            RateSpec::Fixed(r) => r,
            RateSpec::Auto(Auto::Auto) => {
                let speed = self.controller_config().drive_speed();
                (speed / self.reference.v.abs()).min(1.0)
            }
        };
        TimeScaled {
            base: self.reference,
            rate,
            stop: self.reference_timing.stop,
        }
    }

    /// The controller configuration.
    pub fn controller_config(&self) -> ControllerConfig {
        let c = &self.controller;
        ControllerConfig {
            law: c.law,
            gains: Gains { k1: c.k1, k2: c.k2 },
            // +inf is "no bound"; anything else (−inf, ≤ 0) is left for the
            // controller's validation to reject.
            feedback_limit: (c.feedback_limit != f64::INFINITY).then_some(c.feedback_limit),
            kanayama: c.kanayama,
            robot: self.robot,
            limits: WheelLimits {
                left: c.omega_max,
                right: c.omega_max,
            },
            // The controller knows its motors' acceleration limit, as it
            // knows ω_max (the lag it does not model).
            wheel_accel_limit: self.actuator.accel_limit,
            // And, for the safety filter and the gain schedule, its lag (R29).
            wheel_time_constant: self.actuator.time_constant,
            schedule: c.schedule,
            saturation: c.saturation,
            ts: self.ts,
            convention: c.convention,
            theta_rate: c.theta_rate,
            barrier: c.barrier_gamma.to_config(),
            lyapunov_guard: c.lyapunov_guard,
            parking: c.parking.enabled.then_some(Parking {
                radius: c.parking.radius,
                release: c.parking.release,
                tolerance: c.parking.tolerance,
            }),
            ..ControllerConfig::default()
        }
    }
}
