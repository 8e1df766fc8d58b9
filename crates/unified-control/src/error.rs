//! The crate's error type.

use core::fmt;

use avoidance_potential::PotentialError;

/// Errors of `unified-control`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ControlError {
    /// A configuration parameter out of range (named).
    InvalidConfig(&'static str),
    /// NaN or infinite input.
    NonFinite(&'static str),
    /// The robot is inside an avoidance region (`d ≤ l`).
    Collision {
        /// The elliptical distance to the obstacle.
        distance: f64,
    },
    /// An obstacle was invalid.
    Obstacle(PotentialError),
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControlError::InvalidConfig(w) => write!(f, "invalid controller configuration: {w}"),
            ControlError::NonFinite(w) => write!(f, "{w} contains NaN or infinite values"),
            ControlError::Collision { distance } => {
                write!(f, "robot inside the avoidance region (distance {distance})")
            }
            ControlError::Obstacle(e) => write!(f, "obstacle: {e}"),
        }
    }
}

impl core::error::Error for ControlError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            ControlError::Obstacle(e) => Some(e),
            _ => None,
        }
    }
}

impl From<PotentialError> for ControlError {
    fn from(e: PotentialError) -> Self {
        match e {
            PotentialError::Collision { distance } => ControlError::Collision { distance },
            PotentialError::NonFinite(w) => ControlError::NonFinite(w),
            other => ControlError::Obstacle(other),
        }
    }
}
