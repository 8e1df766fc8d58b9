//! The crate's error type.

use core::fmt;

use wmr_scenario::{ScenarioError, StepFailure};

use crate::problem::{LogProblem, Unfit};

/// Errors of `wmr-logs`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum LogError {
    /// The scenario, a file or a size (`wmr-scenario`'s error).
    Scenario(ScenarioError),
    /// A robot log that does not follow the format (`docs/robot-logs.md`):
    /// the file, the line (1-based, as an editor counts it) and the problem.
    BadLog {
        /// The file.
        path: String,
        /// The line.
        line: u64,
        /// The rule it breaks.
        problem: LogProblem,
    },
    /// A log that the scenario's filter cannot take ([`Unfit::field`]
    /// names the setting).
    Unfit(Unfit),
    /// Estimation from a robot log failed at a row (nothing is written).
    Estimation {
        /// The row's index among the log's rows (0-based).
        row: usize,
        /// Its time (s).
        time: f64,
        /// What failed.
        cause: StepFailure,
    },
    /// One run of [`evaluate`](crate::evaluate::evaluate) failed: which
    /// filter, noise and hold-out length, and why.
    Evaluation {
        /// The filter.
        filter: wmr_scenario::Estimator,
        /// `"scenario"` or `"tuned"` noise.
        noise: &'static str,
        /// The hold-out length (s).
        holdout: f64,
        /// What failed.
        cause: Box<LogError>,
    },
}

impl From<ScenarioError> for LogError {
    fn from(e: ScenarioError) -> Self {
        LogError::Scenario(e)
    }
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LogError::Scenario(e) => write!(f, "{e}"),
            LogError::BadLog {
                path,
                line,
                problem,
            } => write!(f, "{path}:{line}: {problem}"),
            LogError::Unfit(u) => write!(f, "scenario field `{}`: {u}", u.field()),
            LogError::Estimation { row, time, cause } => write!(
                f,
                "estimation failed at log row {row} (t = {time} s): {cause}"
            ),
            LogError::Evaluation {
                filter,
                noise,
                holdout,
                cause,
            } => write!(
                f,
                "{} with the {noise} noise, hold-out {holdout} s: {cause}",
                filter.name()
            ),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LogError::Scenario(e) => Some(e),
            LogError::Estimation { cause, .. } => Some(cause),
            LogError::Evaluation { cause, .. } => Some(cause.as_ref()),
            _ => None,
        }
    }
}
