//! The crate's error type.

use core::fmt;

use wmr_scenario::ScenarioError;

use crate::problem::{MergeProblem, SweepProblem};

/// Errors of `wmr-batch`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum BatchError {
    /// The scenario, a run, a file or a size (`wmr-scenario`'s error).
    Scenario(ScenarioError),
    /// A sweep or shard setting that is wrong: which one and why.
    Invalid {
        /// The setting (`--shard`, a dotted scenario path, `grid[0].values`).
        field: String,
        /// What is wrong.
        problem: SweepProblem,
    },
    /// Shard files that do not make one Monte Carlo or sweep: which file,
    /// and why.
    Merge {
        /// The file.
        path: String,
        /// What is wrong.
        problem: MergeProblem,
    },
    /// A scenario or sweep that could not be written as TOML.
    Serialize(toml::ser::Error),
}

impl From<ScenarioError> for BatchError {
    fn from(e: ScenarioError) -> Self {
        BatchError::Scenario(e)
    }
}

impl fmt::Display for BatchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BatchError::Scenario(e) => write!(f, "{e}"),
            BatchError::Invalid { field, problem } => {
                write!(f, "scenario field `{field}`: {problem}")
            }
            BatchError::Merge { path, problem } => write!(f, "merge: {path}: {problem}"),
            BatchError::Serialize(e) => write!(f, "TOML: {e}"),
        }
    }
}

impl std::error::Error for BatchError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            BatchError::Scenario(e) => Some(e),
            BatchError::Serialize(e) => Some(e),
            _ => None,
        }
    }
}
