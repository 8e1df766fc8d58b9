//! The crate's error type.

use core::fmt;

/// Errors of `wmr-scenario`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The TOML did not parse (unknown key, wrong type, missing field); the
    /// message names the key and its position.
    Parse(String),
    /// A field is out of range: which one and why.
    Invalid {
        /// Dotted field path, e.g. `controller.k1`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// No built-in scenario of that name.
    UnknownBuiltin(String),
    /// No such estimator.
    UnknownFilter(String),
    /// A file could not be read or written.
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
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
    /// Estimation from a robot log failed at a row (nothing is written).
    Estimation {
        /// The row's index among the log's rows (0-based).
        row: usize,
        /// Its time (s).
        time: f64,
        /// What failed.
        cause: StepFailure,
    },
    /// A figure could not be drawn.
    Plot(String),
    /// Writing would replace something `wmr` did not write: a file by a
    /// directory (never allowed), or a file or directory without `wmr`'s
    /// marker (only with `--force`).
    WouldOverwrite {
        /// The path.
        path: String,
        /// What is there and what would be needed.
        reason: &'static str,
    },
    /// A robot log that does not follow the format (`docs/robot-logs.md`):
    /// the file, the line (1-based, as an editor counts it) and the problem.
    BadLog {
        /// The file.
        path: String,
        /// The line.
        line: u64,
        /// What is wrong there.
        problem: String,
    },
    /// Shard files that do not make one Monte Carlo or sweep: which file,
    /// and why.
    Merge {
        /// The file.
        path: String,
        /// What is wrong.
        problem: String,
    },
    /// A size above the documented limit, refused before anything is
    /// allocated.
    TooLarge {
        /// What (e.g. `--runs`, `duration / ts`).
        what: String,
        /// The size asked for.
        requested: u128,
        /// The limit.
        limit: u128,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Parse(m) => write!(f, "scenario file: {m}"),
            ScenarioError::Invalid { field, problem } => {
                write!(f, "scenario field `{field}`: {problem}")
            }
            ScenarioError::UnknownBuiltin(n) => write!(
                f,
                "no built-in scenario `{n}` (try `wmr scenarios`) and no such file"
            ),
            ScenarioError::UnknownFilter(n) => write!(
                f,
                "unknown filter `{n}`; one of: {}",
                crate::FilterKind::ALL
                    .iter()
                    .map(|k| k.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            ScenarioError::Io { path, message } => write!(f, "{path}: {message}"),
            ScenarioError::Simulation { step, time, cause } => {
                write!(
                    f,
                    "simulation failed at step {step} (t = {time:.2} s): {cause}"
                )
            }
            ScenarioError::Estimation { row, time, cause } => write!(
                f,
                "estimation failed at log row {row} (t = {time} s): {cause}"
            ),
            ScenarioError::Plot(m) => write!(f, "plot: {m}"),
            ScenarioError::WouldOverwrite { path, reason } => {
                write!(f, "refusing to write `{path}`: {reason}")
            }
            ScenarioError::BadLog {
                path,
                line,
                problem,
            } => write!(f, "{path}:{line}: {problem}"),
            ScenarioError::Merge { path, problem } => write!(f, "merge: {path}: {problem}"),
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
            ScenarioError::Simulation { cause, .. } | ScenarioError::Estimation { cause, .. } => {
                Some(cause)
            }
            _ => None,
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
