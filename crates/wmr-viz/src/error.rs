//! The crate's error type.

use core::fmt;

use wmr_scenario::ScenarioError;

/// Errors of `wmr-viz`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum VizError {
    /// A file could not be written, or another `wmr-scenario` error.
    Scenario(ScenarioError),
    /// A figure could not be drawn: plotters' message.
    Plot(String),
    /// An MCAP file could not be written: the file and the encoder's
    /// message.
    Mcap {
        /// The file.
        path: String,
        /// The encoder's message.
        message: String,
    },
}

impl From<ScenarioError> for VizError {
    fn from(e: ScenarioError) -> Self {
        VizError::Scenario(e)
    }
}

impl fmt::Display for VizError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VizError::Scenario(e) => write!(f, "{e}"),
            VizError::Plot(m) => write!(f, "plot: {m}"),
            VizError::Mcap { path, message } => write!(f, "{path}: MCAP: {message}"),
        }
    }
}

impl std::error::Error for VizError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            VizError::Scenario(e) => Some(e),
            _ => None,
        }
    }
}
