//! The crate's error type.

use core::fmt;

/// Errors of `wmr-scenario`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The TOML did not parse (unknown key, wrong type, missing field);
    /// the parser's error names the key and its position.
    Parse(toml::de::Error),
    /// A field is out of range: which one and why.
    Invalid {
        /// Dotted field path, e.g. `controller.k1`.
        field: String,
        /// What is wrong with it.
        problem: Problem,
    },
    /// Neither a built-in scenario of that name nor a file at that path.
    UnknownScenario {
        /// The name or path given.
        path: String,
    },
    /// A file could not be read or written.
    Io {
        /// The path.
        path: String,
        /// What the OS said.
        cause: IoCause,
    },
    /// The closed loop failed at a step (the partial log is not kept as a
    /// result).
    Simulation {
        /// Step index.
        step: usize,
        /// Simulated time (s).
        time: f64,
        /// What failed.
        cause: StepFailure,
    },
    /// Writing would replace something `wmr` did not write: a file by a
    /// directory (never allowed), or a file or directory without `wmr`'s
    /// marker (only with `--force`).
    WouldOverwrite {
        /// The path.
        path: String,
        /// What is there and what would be needed.
        reason: &'static str,
    },
    /// A scenario could not be written as TOML.
    Serialize(toml::ser::Error),
    /// A pool of worker threads could not be started.
    ThreadPool {
        /// The threads asked for.
        threads: usize,
    },
    /// A size above the documented limit, refused before anything is
    /// allocated.
    TooLarge {
        /// What (e.g. `--runs`, `duration / ts`).
        what: Quantity,
        /// The size asked for.
        requested: u128,
        /// The limit.
        limit: u128,
    },
}

impl ScenarioError {
    /// [`ScenarioError::Invalid`] for `field`.
    pub fn invalid(field: impl Into<String>, problem: Problem) -> Self {
        ScenarioError::Invalid {
            field: field.into(),
            problem,
        }
    }

    /// [`ScenarioError::Io`] for `path`.
    pub fn io(path: &std::path::Path, cause: impl Into<IoCause>) -> Self {
        ScenarioError::Io {
            path: path.display().to_string(),
            cause: cause.into(),
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Parse(m) => write!(f, "scenario file: {m}"),
            ScenarioError::Invalid { field, problem } => {
                write!(f, "scenario field `{field}`: {problem}")
            }
            ScenarioError::UnknownScenario { path } => write!(
                f,
                "no built-in scenario `{path}` (try `wmr scenarios`) and no such file"
            ),
            ScenarioError::Io { path, cause } => write!(f, "{path}: {cause}"),
            ScenarioError::Simulation { step, time, cause } => {
                write!(
                    f,
                    "simulation failed at step {step} (t = {time:.2} s): {cause}"
                )
            }
            ScenarioError::WouldOverwrite { path, reason } => {
                write!(f, "refusing to write `{path}`: {reason}")
            }
            ScenarioError::Serialize(e) => write!(f, "scenario as TOML: {e}"),
            ScenarioError::ThreadPool { threads } => {
                write!(f, "could not start a pool of {threads} worker threads")
            }
            ScenarioError::TooLarge {
                what,
                requested,
                limit,
            } => write!(
                f,
                "{what} = {requested} is above the limit of {limit} (see docs/reliability.md)"
            ),
        }
    }
}

impl std::error::Error for ScenarioError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ScenarioError::Simulation { cause, .. } => Some(cause),
            ScenarioError::Parse(e) => Some(e),
            ScenarioError::Serialize(e) => Some(e),
            _ => None,
        }
    }
}

/// What an I/O failure was, without its text: its kind and, where the OS
/// gave one, its error code (whose message [`Display`](fmt::Display)
/// prints).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IoCause {
    /// The kind.
    pub kind: std::io::ErrorKind,
    /// The OS error code, if any.
    pub os_code: Option<i32>,
}

impl From<&std::io::Error> for IoCause {
    fn from(e: &std::io::Error) -> Self {
        IoCause {
            kind: e.kind(),
            os_code: e.raw_os_error(),
        }
    }
}

impl From<std::io::Error> for IoCause {
    fn from(e: std::io::Error) -> Self {
        IoCause::from(&e)
    }
}

impl From<csv::Error> for IoCause {
    fn from(e: csv::Error) -> Self {
        match e.kind() {
            csv::ErrorKind::Io(io) => IoCause::from(io),
            _ => std::io::ErrorKind::InvalidData.into(),
        }
    }
}

impl From<serde_json::Error> for IoCause {
    fn from(e: serde_json::Error) -> Self {
        e.io_error_kind()
            .unwrap_or(std::io::ErrorKind::InvalidData)
            .into()
    }
}

impl From<std::io::ErrorKind> for IoCause {
    fn from(kind: std::io::ErrorKind) -> Self {
        IoCause {
            kind,
            os_code: None,
        }
    }
}

impl fmt::Display for IoCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.os_code {
            Some(code) => write!(f, "{}", std::io::Error::from_raw_os_error(code)),
            None => write!(f, "{}", std::io::Error::from(self.kind)),
        }
    }
}

/// A size that has a documented limit ([`ScenarioError::TooLarge`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantity {
    /// A scenario file's size in bytes.
    FileBytes,
    /// `duration / ts`: the run's steps.
    Steps,
    /// The entries of a list of the scenario (its name).
    Items(&'static str),
    /// The vertices of a terrain patch's polygon (its index).
    Vertices(usize),
    /// A Monte Carlo's runs.
    Runs,
    /// A robot log's rows.
    LogRows,
    /// A robot log's size in bytes.
    LogBytes,
    /// A sweep's runs (points × filters × seeds).
    SweepRuns,
    /// A sweep's points.
    SweepPoints,
    /// A merge's shard files.
    ShardFiles,
    /// Tuning iterations.
    Iterations,
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Quantity::FileBytes => write!(f, "the scenario file's size in bytes"),
            Quantity::Steps => write!(f, "duration / ts (steps)"),
            Quantity::Items(what) => write!(f, "the number of {what}"),
            Quantity::Vertices(i) => write!(f, "the vertices of terrain[{i}].shape"),
            Quantity::Runs => write!(f, "--runs"),
            Quantity::LogRows => write!(f, "the robot log's rows"),
            Quantity::LogBytes => write!(f, "the robot log's size in bytes"),
            Quantity::SweepRuns => write!(f, "the sweep's runs (points x filters x seeds)"),
            Quantity::SweepPoints => write!(f, "the sweep's points"),
            Quantity::ShardFiles => write!(f, "the shard files"),
            Quantity::Iterations => write!(f, "max_iterations"),
        }
    }
}

/// What is wrong with a scenario field ([`ScenarioError::Invalid`]): a
/// library crate's own error, or the validation rule it breaks.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Problem {
    /// `wmr-slip` rejected it.
    Slip(wmr_slip::SlipError),
    /// The nominal slip breaks Assumptions 1–2 at a time (s).
    SlipAt(f64, wmr_slip::SlipError),
    /// `avoidance-potential` rejected it.
    Potential(avoidance_potential::PotentialError),
    /// `unified-control` rejected it.
    Control(unified_control::ControlError),
    /// `ukf-core` rejected it.
    Ukf(ukf_core::UkfError),
    /// `ukf-adaptive` rejected it.
    Adapt(ukf_adaptive::AdaptError),
    /// Must be finite.
    NotFinite,
    /// Must be finite and > 0; the value.
    NotPositive(f64),
    /// Must be finite and >= 0; the value.
    Negative(f64),
    /// Must be in the open interval (0, 1); the value.
    NotInOpenUnit(f64),
    /// Must be in [0, 1]; the value.
    NotInUnit(f64),
    /// Variances must be finite and >= 0.
    BadVariances,
    /// P0 must be positive definite (every variance > 0).
    NotPositiveDefinite,
    /// A ceiling must be finite and above its floor.
    CeilingBelowFloor,
    /// Must be in `1..=max`; the value and the maximum.
    OutOfCount {
        /// The value.
        got: usize,
        /// The maximum.
        max: usize,
    },
    /// The duration is shorter than one sampling period.
    ShorterThanStep,
    /// The settling bands must be > 0 and the dwell finite and ≥ 0.
    SettlingBands,
    /// `feedback_limit` must be > 0 (or inf for none).
    FeedbackLimit,
    /// Not one of the names it may take; the names.
    UnknownName(&'static str),
    /// Streams need `sensors.kind = "multi_rate"`.
    StreamsNeedMultiRate,
    /// `kind = "multi_rate"` needs at least one stream.
    NoStream,
    /// No stream measures three quantities.
    NoThreeQuantityStream,
    /// The initial slip lies outside `estimator.slip.bounds`.
    OutsideSlipBounds,
    /// Must be > 1 (or inf).
    NotAboveOne(f64),
    /// The ICR model estimates robot logs with pose, odometry or heading
    /// readings only.
    IcrOnlyForLogs,
    /// A stream's standard deviations do not match its kind's quantities.
    StdCount {
        /// The quantities of the kind.
        expected: usize,
        /// The standard deviations given.
        got: usize,
    },
    /// A stream's rate is above one reading per control step; the limit
    /// (Hz).
    RateAboveControl(f64),
    /// A stream's latency is above the replay buffer's capacity
    /// ([`MAX_LATENCY_STEPS`](crate::MAX_LATENCY_STEPS)).
    LatencyAboveBuffer {
        /// The capacity in control steps.
        steps: usize,
        /// The same in seconds.
        seconds: f64,
    },
    /// One outliers fault per stream.
    TwoOutlierFaults,
    /// A fault names a stream that does not exist; how many there are.
    NoSuchStream(usize),
    /// A fault's window needs finite `from < to`.
    EmptyWindow,
    /// The robot or the reference starts inside an obstacle's avoidance
    /// region.
    StartsInAvoidance {
        /// The start (m).
        at: [f64; 2],
        /// The obstacle's index.
        obstacle: usize,
        /// The start's distance from it (m).
        distance: f64,
        /// Its avoidance radius l (m).
        l: f64,
    },
    /// The avoidance regions enclose the robot's start: the grid spacing
    /// of the check (m).
    StartEnclosed(f64),
    /// `omega_max` exceeds the drive's wheel-speed limit (rad/s).
    AboveDriveLimit(f64),
    /// The reference needs a wheel faster than `controller.omega_max`,
    /// even without slip (`(|v_r| + |ω_r| b/2)/r`).
    BeyondWheels {
        /// The wheel speed the reference needs (rad/s).
        needed: f64,
        /// `controller.omega_max` (rad/s).
        limit: f64,
    },
    /// Two streams of one kind, where a robot log has one column group per
    /// kind.
    TwoStreamsOfOneKind,
    /// Must be at least 1.
    Zero,
    /// Needs another setting too: which.
    Needs(&'static str),
    /// `first + runs` seeds overflow the seed range.
    SeedOverflow {
        /// The first seed.
        first: u64,
        /// The runs.
        runs: usize,
    },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Slip(e) => write!(f, "{e}"),
            Problem::SlipAt(t, e) => write!(f, "at t = {t:.2} s: {e}"),
            Problem::Potential(e) => write!(f, "{e}"),
            Problem::Control(e) => write!(f, "{e}"),
            Problem::Ukf(e) => write!(f, "{e}"),
            Problem::Adapt(e) => write!(f, "{e}"),
            Problem::NotFinite => write!(f, "must be finite"),
            Problem::NotPositive(v) => write!(f, "must be finite and > 0, got {v}"),
            Problem::Negative(v) => write!(f, "must be finite and >= 0, got {v}"),
            Problem::NotInOpenUnit(v) => write!(f, "must be in (0, 1), got {v}"),
            Problem::NotInUnit(v) => write!(f, "must be in [0, 1], got {v}"),
            Problem::BadVariances => write!(f, "variances must be finite and >= 0"),
            Problem::NotPositiveDefinite => {
                write!(f, "variances must be > 0 (P0 must be positive definite)")
            }
            Problem::CeilingBelowFloor => write!(f, "must be finite and above the floor"),
            Problem::OutOfCount { got, max } => write!(f, "must be in 1..={max}, got {got}"),
            Problem::ShorterThanStep => write!(f, "shorter than one sampling period"),
            Problem::SettlingBands => {
                write!(
                    f,
                    "settling bands must be > 0 and the dwell finite and >= 0"
                )
            }
            Problem::FeedbackLimit => write!(f, "must be > 0 (or inf for none)"),
            Problem::UnknownName(names) => write!(f, "unknown name; one of: {names}"),
            Problem::Zero => write!(f, "must be at least 1"),
            Problem::Needs(what) => write!(f, "needs {what}"),
            Problem::SeedOverflow { first, runs } => {
                write!(f, "{first} + {runs} runs overflows the seed range")
            }
            Problem::TwoStreamsOfOneKind => write!(
                f,
                "two streams of one kind: a robot log has one column group per kind"
            ),
            _ => self.fmt_setup(f),
        }
    }
}

impl Problem {
    /// The sensor, fault, start and drive rules.
    fn fmt_setup(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::StreamsNeedMultiRate => {
                write!(f, "streams need sensors.kind = \"multi_rate\"")
            }
            Problem::NoStream => write!(
                f,
                "kind = \"multi_rate\" needs at least one [[sensors.stream]]"
            ),
            Problem::NotAboveOne(v) => write!(f, "must be > 1 (or inf for none), got {v}"),
            Problem::IcrOnlyForLogs => write!(
                f,
                "the ICR model (estimator.slip.model = \"icr\") estimates robot logs with pose, \
                 odometry or heading readings; the closed loop and velocity readings need the \
                 slip-ratio model"
            ),
            Problem::OutsideSlipBounds => write!(
                f,
                "the initial slip lies outside estimator.slip.bounds (|i_l|, |i_r| <= ratio_max, \
                 |delta| <= delta_max)"
            ),
            Problem::NoThreeQuantityStream => write!(
                f,
                "at least one stream must measure three quantities (odometry, camera_pose or \
                 velocity); the first such stream is the filter's own sensor, whose R the \
                 adaptive schemes adapt"
            ),
            Problem::StdCount { expected, got } => write!(
                f,
                "the stream's reading has {expected} quantities, got {got} standard deviations"
            ),
            Problem::RateAboveControl(max) => {
                write!(f, "above one reading per control step (1 / ts = {max} Hz)")
            }
            Problem::LatencyAboveBuffer { steps, seconds } => {
                write!(f, "at most {steps} control steps ({seconds} s)")
            }
            Problem::TwoOutlierFaults => write!(f, "one outliers fault per stream (merge them)"),
            Problem::NoSuchStream(n) => write!(
                f,
                "no such stream ({n} streams; faults of a stream need \
                 sensors.kind = \"multi_rate\")"
            ),
            Problem::EmptyWindow => write!(f, "need finite from < to"),
            Problem::StartsInAvoidance {
                at,
                obstacle,
                distance,
                l,
            } => write!(
                f,
                "starts at ({}, {}), inside the avoidance region of obstacles[{obstacle}] \
                 (distance {distance:.3} m < l = {l} m)",
                at[0], at[1]
            ),
            Problem::StartEnclosed(h) => write!(
                f,
                "their avoidance regions overlap around the robot's start: no path leads out \
                 (checked on a {h:.3} m grid)"
            ),
            Problem::AboveDriveLimit(limit) => {
                write!(f, "exceeds the drive's wheel-speed limit {limit:.4} rad/s")
            }
            Problem::BeyondWheels { needed, limit } => write!(
                f,
                "needs a wheel at {needed:.4} rad/s even without slip, beyond \
                 controller.omega_max = {limit} rad/s ((|v| + |omega| b/2)/r)"
            ),
            _ => Ok(()),
        }
    }
}

/// What failed in one closed-loop step, with the library's own error.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum StepFailure {
    /// The filter's prediction.
    Predict(ukf_core::UkfError),
    /// The filter's measurement update.
    Update(ukf_core::UkfError),
    /// The posterior spread an adaptive scheme needs.
    PosteriorSpread(ukf_core::UkfError),
    /// The noise adaptation.
    Adaptation(ukf_adaptive::AdaptError),
    /// The controller (other than a predicted collision, which is counted).
    Controller(unified_control::ControlError),
    /// The wheel actuator.
    Actuator(wmr_slip::SlipError),
    /// The plant's integration.
    Plant(wmr_slip::SlipError),
    /// An obstacle located by the ultrasonic sensors.
    Obstacle(avoidance_potential::PotentialError),
    /// The RTS smoother.
    Smoother(ukf_core::UkfError),
}

impl fmt::Display for StepFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepFailure::Predict(e) => write!(f, "UKF predict: {e}"),
            StepFailure::Update(e) => write!(f, "UKF update: {e}"),
            StepFailure::PosteriorSpread(e) => write!(f, "posterior spread: {e}"),
            StepFailure::Adaptation(e) => write!(f, "adaptation: {e}"),
            StepFailure::Controller(e) => write!(f, "controller: {e}"),
            StepFailure::Actuator(e) => write!(f, "actuator: {e}"),
            StepFailure::Plant(e) => write!(f, "plant: {e}"),
            StepFailure::Obstacle(e) => write!(f, "located obstacle: {e}"),
            StepFailure::Smoother(e) => write!(f, "RTS smoother: {e}"),
        }
    }
}

impl std::error::Error for StepFailure {}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every problem has its own text (the two Display halves cover every
    /// variant between them).
    #[test]
    fn every_problem_says_what_is_wrong() {
        let e = wmr_slip::SlipError::NonFinite("x");
        let all = [
            Problem::Slip(e),
            Problem::SlipAt(1.0, e),
            Problem::NotFinite,
            Problem::NotPositive(0.0),
            Problem::Negative(-1.0),
            Problem::NotInOpenUnit(1.0),
            Problem::NotInUnit(2.0),
            Problem::BadVariances,
            Problem::NotPositiveDefinite,
            Problem::CeilingBelowFloor,
            Problem::OutOfCount { got: 0, max: 1 },
            Problem::ShorterThanStep,
            Problem::SettlingBands,
            Problem::FeedbackLimit,
            Problem::UnknownName("a, b"),
            Problem::StreamsNeedMultiRate,
            Problem::NoStream,
            Problem::NoThreeQuantityStream,
            Problem::OutsideSlipBounds,
            Problem::NotAboveOne(0.5),
            Problem::IcrOnlyForLogs,
            Problem::StdCount {
                expected: 3,
                got: 1,
            },
            Problem::RateAboveControl(50.0),
            Problem::LatencyAboveBuffer {
                steps: 100,
                seconds: 2.0,
            },
            Problem::TwoOutlierFaults,
            Problem::NoSuchStream(1),
            Problem::EmptyWindow,
            Problem::StartsInAvoidance {
                at: [0.0, 0.0],
                obstacle: 0,
                distance: 1.0,
                l: 2.0,
            },
            Problem::StartEnclosed(0.1),
            Problem::AboveDriveLimit(40.0),
            Problem::BeyondWheels {
                needed: 50.0,
                limit: 40.0,
            },
            Problem::TwoStreamsOfOneKind,
            Problem::Zero,
            Problem::Needs("--out"),
            Problem::SeedOverflow { first: 1, runs: 2 },
        ];
        for p in all {
            assert!(p.to_string().len() > 8, "{p:?}");
        }
    }

    #[test]
    fn io_causes_print_the_os_message() {
        let e = std::io::Error::from_raw_os_error(2);
        let c = IoCause::from(&e);
        assert_eq!(c.kind, std::io::ErrorKind::NotFound);
        assert_eq!(c.to_string(), e.to_string());
        let k = IoCause::from(std::io::ErrorKind::InvalidData);
        assert_eq!(k.os_code, None);
        assert!(!k.to_string().is_empty());
    }
}
