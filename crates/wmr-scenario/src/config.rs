//! Scenario files (TOML) and their validation.

use serde::{Deserialize, Serialize};
use ukf_adaptive::{
    AdaptOptions, AdaptTarget, ForgettingFactor, MatchSignal, Normalisation, QStructure, SageHusa,
};
use ukf_core::{CholeskyPolicy, FilterOptions, SigmaFamily, SigmaRedraw};
use unified_control::{
    ControllerConfig, DetectionPolicy, DiscreteBarrier, Gains, KanayamaGains, Law, SignConvention,
    ThetaRate, UnicycleReference,
};
use wmr_slip::{
    Actuator, Gearmotor, Integrator, Patch, Pose, Robot, Saturation, SlipParams, SlipProfile,
    Terrain, WheelLimits,
};

use crate::error::ScenarioError;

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
        Self::ALL.into_iter().find(|f| f.name() == s).ok_or_else(|| {
            invalid(
                "estimator.filter",
                format!("unknown filter form `{s}`; one of: additive, square_root, augmented, dynamic"),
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
            p0: [1e-4, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2],
            q: [2e-6, 2e-6, 2e-6, 1e-4, 1e-4, 1e-4],
            r_scale: 1.0,
            initial_slip: SlipParams::NONE,
            gate: None,
            gate_streak: 5,
            adaptive: AdaptiveSpec::default(),
        }
    }
}

impl EstimatorSpec {
    /// The `ukf-core` options these settings name.
    pub fn filter_options(&self) -> FilterOptions {
        FilterOptions {
            family: self.sigma,
            redraw: self.redraw,
            cholesky: self.cholesky,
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
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            settle_fraction: 0.005,
            settle_reference: SettleReference::default(),
            settle_abs: 0.1,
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
    /// Each wheel's actuator (the plant's; the controller does not know
    /// it). Omitted: ideal.
    #[serde(default)]
    pub actuator: Actuator,
    /// True initial pose.
    pub initial: Pose,
    /// Reference robot (eq 25).
    pub reference: UnicycleReference,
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

fn invalid(field: &str, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.to_string(),
        problem: problem.into(),
    }
}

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
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// A built-in scenario by name.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::UnknownBuiltin`].
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let (_, text) = BUILTINS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| ScenarioError::UnknownBuiltin(name.to_string()))?;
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
        let io = |e: std::io::Error| ScenarioError::Io {
            path: name_or_path.to_string(),
            message: e.to_string(),
        };
        let len = std::fs::metadata(name_or_path).map_err(io)?.len();
        if len > MAX_FILE_BYTES {
            return Err(ScenarioError::TooLarge {
                what: format!("the size of `{name_or_path}` in bytes"),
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
                    .map_err(|e| invalid(&format!("obstacles[{i}]"), e.to_string()))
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
            saturation: c.saturation,
            ts: self.ts,
            convention: c.convention,
            theta_rate: c.theta_rate,
            barrier: c.barrier_gamma.to_config(),
            lyapunov_guard: c.lyapunov_guard,
            ..ControllerConfig::default()
        }
    }

    /// The start's sanity (part of [`validate`](Self::validate)): neither
    /// the robot nor the reference may start inside an avoidance region,
    /// and the avoidance regions may not enclose the robot's start.
    fn check_start(&self) -> Result<(), ScenarioError> {
        use avoidance_potential::{Obstacles, Region};
        let obstacles = self.obstacles()?;
        let field = Obstacles(&obstacles);
        let r0 = unified_control::Trajectory::sample(&self.reference, 0.0);
        for (name, x, y) in [
            ("initial", self.initial.x, self.initial.y),
            ("reference", r0.x, r0.y),
        ] {
            if let Some(i) = obstacles
                .iter()
                .position(|o| o.region(x, y) == Region::Avoidance)
            {
                return Err(invalid(
                    name,
                    format!(
                        "starts at ({x}, {y}), inside the avoidance region of obstacles[{i}] \
                         (distance {:.3} m < l = {} m)",
                        obstacles[i].distance(x, y),
                        obstacles[i].l
                    ),
                ));
            }
        }
        if obstacles.len() < 2 {
            return Ok(()); // one disc cannot enclose a point outside it
        }
        // Flood-fill the free space from the start on a grid that covers
        // every avoidance region with a margin; enclosed if the fill never
        // reaches the grid's edge.
        let (x0, y0) = (self.initial.x, self.initial.y);
        let reach = obstacles
            .iter()
            .map(|o| (o.x - x0).abs().max((o.y - y0).abs()) + o.l * o.alpha_c.max(o.beta_c))
            .fold(0.0, f64::max)
            + 1.0;
        const CELLS: usize = 401;
        let l_min = obstacles.iter().map(|o| o.l).fold(f64::INFINITY, f64::min);
        let h = (2.0 * reach / (CELLS - 1) as f64).max(l_min / 8.0);
        let n = ((2.0 * reach / h).ceil() as usize + 1).min(CELLS);
        let c = n / 2;
        let at = |i: usize, j: usize| {
            (
                x0 + (i as f64 - c as f64) * h,
                y0 + (j as f64 - c as f64) * h,
            )
        };
        let mut seen = vec![false; n * n];
        let mut stack = vec![(c, c)];
        seen[c * n + c] = true;
        while let Some((i, j)) = stack.pop() {
            if i == 0 || j == 0 || i + 1 == n || j + 1 == n {
                return Ok(()); // out
            }
            for (a, b) in [(i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)] {
                let k = a * n + b;
                if !seen[k] {
                    seen[k] = true;
                    let (x, y) = at(a, b);
                    if field.region(x, y) != Region::Avoidance {
                        stack.push((a, b));
                    }
                }
            }
        }
        Err(invalid(
            "obstacles",
            format!(
                "their avoidance regions overlap around the robot's start ({x0}, {y0}): \
                 no path leads out (checked on a {h:.3} m grid)"
            ),
        ))
    }

    /// The faults' checks (part of [`validate`](Self::validate)).
    fn validate_faults(&self) -> Result<(), ScenarioError> {
        let streams = self.sensors.stream.len();
        for (i, f) in self.faults.iter().enumerate() {
            let field = |name: &str| format!("faults[{i}].{name}");
            let (stream, window) = match *f {
                Fault::Outage { stream, from, to } => (Some(stream), Some((from, to))),
                Fault::Outliers {
                    stream,
                    fraction,
                    magnitude,
                } => {
                    let twice = self.faults[..i]
                        .iter()
                        .any(|g| matches!(g, Fault::Outliers { stream: s, .. } if *s == stream));
                    if twice {
                        return Err(invalid(
                            &field("stream"),
                            "one outliers fault per stream (merge them)",
                        ));
                    }
                    if !(0.0..=1.0).contains(&fraction) {
                        return Err(invalid(&field("fraction"), "must be in [0, 1]"));
                    }
                    if !(magnitude.is_finite() && magnitude >= 0.0) {
                        return Err(invalid(&field("magnitude"), "must be finite and >= 0"));
                    }
                    (Some(stream), None)
                }
                Fault::StuckEncoder { from, to, .. } => (None, Some((from, to))),
            };
            if let Some(stream) = stream
                && stream >= streams
            {
                return Err(invalid(
                    &field("stream"),
                    format!(
                        "no sensors.stream[{stream}] ({streams} streams; faults of a stream need \
                         sensors.kind = \"multi_rate\")"
                    ),
                ));
            }
            if let Some((from, to)) = window
                && !(from.is_finite() && to.is_finite() && from < to)
            {
                return Err(invalid(
                    &field("to"),
                    format!("need finite from < to, got from = {from}, to = {to}"),
                ));
            }
        }
        Ok(())
    }

    /// The sensor streams' checks (part of [`validate`](Self::validate)).
    fn validate_sensors(&self) -> Result<(), ScenarioError> {
        let s = &self.sensors;
        if s.kind != SensorKind::MultiRate {
            if !s.stream.is_empty() {
                return Err(invalid(
                    "sensors.stream",
                    "streams need sensors.kind = \"multi_rate\"",
                ));
            }
            return Ok(());
        }
        if s.stream.is_empty() {
            return Err(invalid(
                "sensors.stream",
                "kind = \"multi_rate\" needs at least one [[sensors.stream]]",
            ));
        }
        if !s.stream.iter().any(|st| st.kind.dim() == 3) {
            return Err(invalid(
                "sensors.stream",
                "at least one stream must measure three quantities (odometry, camera_pose or \
                 velocity); the first such stream is the filter's own sensor, whose R the \
                 adaptive schemes adapt",
            ));
        }
        let max_rate = 1.0 / self.ts;
        for (i, st) in s.stream.iter().enumerate() {
            let f = |name: &str| format!("sensors.stream[{i}].{name}");
            if st.std.len() != st.kind.dim() {
                return Err(invalid(
                    &f("std"),
                    format!(
                        "a {:?} reading has {} quantities, got {} standard deviations",
                        st.kind,
                        st.kind.dim(),
                        st.std.len()
                    ),
                ));
            }
            if let Some(v) = st.std.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(invalid(
                    &f("std"),
                    format!("standard deviations must be > 0, got {v}"),
                ));
            }
            if let Some(rate) = st.rate {
                if !(rate.is_finite() && rate > 0.0) {
                    return Err(invalid(
                        &f("rate"),
                        format!("must be finite and > 0 (Hz), got {rate}"),
                    ));
                }
                if rate > max_rate * (1.0 + 1e-9) {
                    return Err(invalid(
                        &f("rate"),
                        format!(
                            "{rate} Hz is above one reading per control step (1 / ts = {max_rate} Hz)"
                        ),
                    ));
                }
            }
            if !(st.latency.is_finite() && st.latency >= 0.0) {
                return Err(invalid(
                    &f("latency"),
                    format!("must be finite and >= 0 (s), got {}", st.latency),
                ));
            }
            if (st.latency / self.ts).round() as usize > MAX_LATENCY_STEPS {
                return Err(invalid(
                    &f("latency"),
                    format!(
                        "at most {MAX_LATENCY_STEPS} control steps ({} s), got {} s",
                        MAX_LATENCY_STEPS as f64 * self.ts,
                        st.latency
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Check every field; errors name the field.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`].
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.ts) {
            return Err(invalid(
                "ts",
                format!("sampling period must be > 0, got {}", self.ts),
            ));
        }
        if !pos(self.duration) {
            return Err(invalid(
                "duration",
                format!("must be > 0, got {}", self.duration),
            ));
        }
        let steps = (self.duration / self.ts).round();
        if steps < 1.0 {
            return Err(invalid("duration", "shorter than one sampling period"));
        }
        if steps > MAX_STEPS as f64 {
            return Err(ScenarioError::TooLarge {
                what: "duration / ts (steps)".into(),
                requested: steps.min(u128::MAX as f64) as u128,
                limit: MAX_STEPS as u128,
            });
        }
        for (what, n) in [
            ("obstacles", self.obstacles.len()),
            ("terrain", self.terrain.len()),
            ("sensors.stream", self.sensors.stream.len()),
            ("faults", self.faults.len()),
        ] {
            if n > MAX_ITEMS {
                return Err(ScenarioError::TooLarge {
                    what: format!("the number of {what}"),
                    requested: n as u128,
                    limit: MAX_ITEMS as u128,
                });
            }
        }
        for (i, p) in self.terrain.iter().enumerate() {
            if let wmr_slip::Shape::Polygon { points } = &p.shape
                && points.len() > MAX_VERTICES
            {
                return Err(ScenarioError::TooLarge {
                    what: format!("the vertices of terrain[{i}].shape"),
                    requested: points.len() as u128,
                    limit: MAX_VERTICES as u128,
                });
            }
        }
        self.robot
            .validate()
            .map_err(|e| invalid("robot", e.to_string()))?;
        self.actuator
            .validate()
            .map_err(|e| invalid("actuator", e.to_string()))?;
        if self.controller.feedback_limit.is_nan() {
            return Err(invalid(
                "controller.feedback_limit",
                "must be > 0 (or inf for none)",
            ));
        }
        for (f, v) in [
            ("initial.x", self.initial.x),
            ("initial.y", self.initial.y),
            ("initial.theta", self.initial.theta),
        ] {
            if !v.is_finite() {
                return Err(invalid(f, "must be finite"));
            }
        }
        let r = &self.reference;
        for (f, v) in [
            ("reference.x0", r.x0),
            ("reference.y0", r.y0),
            ("reference.theta0", r.theta0),
            ("reference.v", r.v),
            ("reference.omega", r.omega),
        ] {
            if !v.is_finite() {
                return Err(invalid(f, "must be finite"));
            }
        }
        self.check_start()?;
        self.slip
            .validate()
            .map_err(|e| invalid("slip", e.to_string()))?;
        for (i, p) in self.terrain.iter().enumerate() {
            p.shape
                .validate()
                .map_err(|e| invalid(&format!("terrain[{i}].shape"), e.to_string()))?;
            p.slip
                .validate()
                .map_err(|e| invalid(&format!("terrain[{i}].slip"), e.to_string()))?;
        }
        // Assumptions 1–2 on the nominal slip along the whole run, outside
        // and inside every patch.
        let profiles = core::iter::once(("slip".to_string(), &self.slip)).chain(
            self.terrain
                .iter()
                .enumerate()
                .map(|(i, p)| (format!("terrain[{i}].slip"), &p.slip)),
        );
        for (field, profile) in profiles {
            for k in 0..=self.steps() {
                let t = k as f64 * self.ts;
                profile
                    .nominal(t)
                    .validate(0.05, 0.05)
                    .map_err(|e| invalid(&field, format!("at t = {t:.2} s: {e}")))?;
            }
        }
        self.validate_sensors()?;
        self.validate_faults()?;
        if let Some(p) = self.estimator.gate
            && !(p > 0.0 && p < 1.0)
        {
            return Err(invalid(
                "estimator.gate",
                format!("a probability in (0, 1), got {p}"),
            ));
        }
        if let Some(u) = &self.ultrasonic {
            if let Some(range) = u.range
                && !pos(range)
            {
                return Err(invalid(
                    "ultrasonic.range",
                    format!("must be finite and > 0, got {range}"),
                ));
            }
            if !(u.range_std.is_finite() && u.range_std >= 0.0) {
                return Err(invalid(
                    "ultrasonic.range_std",
                    format!("must be finite and >= 0, got {}", u.range_std),
                ));
            }
        }
        if let Some(d) = &self.drive {
            let limit = d
                .wheel_speed_limit()
                .map_err(|e| invalid("drive", e.to_string()))?;
            if self.controller.omega_max > limit {
                return Err(invalid(
                    "controller.omega_max",
                    format!(
                        "{} rad/s exceeds the drive's wheel-speed limit {limit:.4} rad/s \
                         ({} rpm through {}:1)",
                        self.controller.omega_max, d.max_motor_rpm, d.gear_ratio
                    ),
                ));
            }
        }
        for (i, v) in self
            .sensors
            .pose_std
            .iter()
            .chain(&self.sensors.velocity_std)
            .enumerate()
        {
            if !(v.is_finite() && *v > 0.0) {
                let f = if i < 3 {
                    "sensors.pose_std"
                } else {
                    "sensors.velocity_std"
                };
                return Err(invalid(
                    f,
                    format!("standard deviations must be > 0, got {v}"),
                ));
            }
        }
        let cs = self.controller_config();
        cs.validate()
            .map_err(|e| invalid("controller", e.to_string()))?;
        let e = &self.estimator;
        for (f, arr) in [("estimator.p0", &e.p0), ("estimator.q", &e.q)] {
            if arr.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(invalid(f, "variances must be finite and >= 0"));
            }
        }
        if e.p0.iter().any(|v| *v <= 0.0) {
            return Err(invalid(
                "estimator.p0",
                "variances must be > 0 (P0 must be positive definite)",
            ));
        }
        if !pos(e.r_scale) {
            return Err(invalid("estimator.r_scale", "must be > 0"));
        }
        e.initial_slip
            .validate(0.05, 0.05)
            .map_err(|err| invalid("estimator.initial_slip", err.to_string()))?;
        let a = &e.adaptive;
        if a.window == 0 || a.window > crate::sim::MAX_WINDOW {
            return Err(invalid(
                "estimator.adaptive.window",
                format!(
                    "must be in 1..={}, got {}",
                    crate::sim::MAX_WINDOW,
                    a.window
                ),
            ));
        }
        if !(a.forgetting > 0.0 && a.forgetting < 1.0) {
            return Err(invalid(
                "estimator.adaptive.forgetting",
                "must be in (0, 1)",
            ));
        }
        if !(a.fading > 0.0 && a.fading < 1.0) {
            return Err(invalid("estimator.adaptive.fading", "must be in (0, 1)"));
        }
        if !(a.q_floor.is_finite() && a.q_floor >= 0.0) {
            return Err(invalid("estimator.adaptive.q_floor", "must be >= 0"));
        }
        if !pos(a.r_floor) {
            return Err(invalid("estimator.adaptive.r_floor", "must be > 0"));
        }
        for (f, floor, ceiling) in [
            ("estimator.adaptive.q_ceiling", a.q_floor, a.q_ceiling),
            ("estimator.adaptive.r_ceiling", a.r_floor, a.r_ceiling),
        ] {
            if !(ceiling.is_finite() && ceiling > floor) {
                return Err(invalid(f, "must be finite and above the floor"));
            }
        }
        e.filter_options()
            .cholesky
            .validate()
            .map_err(|err| invalid("estimator.cholesky", err.to_string()))?;
        e.sigma
            .weights::<13>(6)
            .map_err(|err| invalid("estimator.sigma", err.to_string()))?;
        if !(self.metrics.settle_fraction > 0.0 && self.metrics.settle_abs > 0.0) {
            return Err(invalid("metrics", "settling bands must be > 0"));
        }
        Ok(())
    }
}
