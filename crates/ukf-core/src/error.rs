//! The crate's single error type.

use core::fmt;

/// Which matrix or quantity an error refers to.
///
/// Kept as a small `Copy` enum (not a string) so errors never allocate and can
/// be matched on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantity {
    /// The state covariance `P` (prior or posterior).
    StateCovariance,
    /// The process noise covariance `Q`.
    ProcessNoise,
    /// The measurement noise covariance `R`.
    MeasurementNoise,
    /// The innovation covariance `P_yy` (eq 18).
    InnovationCovariance,
    /// The square-root factor of the covariance (square-root UKF).
    SqrtCovariance,
    /// The state mean.
    State,
    /// The measurement `z`.
    Measurement,
    /// The control input `u`.
    Input,
    /// The time step `dt`.
    TimeStep,
    /// The output of the user's process model `f`.
    ProcessModelOutput,
    /// The output of the user's measurement model `h`.
    MeasurementModelOutput,
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Quantity::StateCovariance => "state covariance P",
            Quantity::ProcessNoise => "process noise covariance Q",
            Quantity::MeasurementNoise => "measurement noise covariance R",
            Quantity::InnovationCovariance => "innovation covariance P_yy",
            Quantity::SqrtCovariance => "square-root covariance factor S",
            Quantity::State => "state mean x",
            Quantity::Measurement => "measurement z",
            Quantity::Input => "control input u",
            Quantity::TimeStep => "time step dt",
            Quantity::ProcessModelOutput => "process model output f(x, u, dt)",
            Quantity::MeasurementModelOutput => "measurement model output h(x, u)",
        };
        f.write_str(s)
    }
}

/// Everything that can go wrong in `ukf-core`.
///
/// Every fallible operation returns this error **and leaves the filter exactly
/// as it was before the call** (no half-updated state).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum UkfError {
    /// A value was NaN or infinite.
    NonFinite(Quantity),
    /// `dt` was zero or negative.
    NonPositiveTimeStep {
        /// The offending time step.
        dt: f64,
    },
    /// A matrix that must be symmetric was not (relative asymmetry given).
    NotSymmetric {
        /// Which matrix.
        what: Quantity,
        /// `max |A - Aᵀ| / max(1, max |A|)`.
        asymmetry: f64,
    },
    /// A matrix that must be positive (semi-)definite was not, and the
    /// configured [`CholeskyPolicy`](crate::CholeskyPolicy) did not allow (or
    /// failed) a repair.
    NotPositiveDefinite(Quantity),
    /// Sigma-point parameters that make `n + λ ≤ 0` or are otherwise invalid.
    InvalidSigmaParameters {
        /// Human-readable reason (static, no allocation).
        reason: &'static str,
    },
    /// The const-generic sigma-point capacity `S` is too small for the family.
    SigmaCapacity {
        /// Points the family needs at this dimension.
        needed: usize,
        /// Capacity `S` of the filter type.
        capacity: usize,
    },
    /// A const-generic dimension does not match (e.g. augmented `NA ≠ N + W + V`).
    DimensionMismatch {
        /// The dimension required.
        expected: usize,
        /// The dimension given.
        found: usize,
    },
    /// A filter option was out of range (e.g. a negative jitter).
    InvalidOption {
        /// Human-readable reason.
        reason: &'static str,
    },
    /// The RTS smoother could not use a step of the pass.
    Smoothing {
        /// The index of the step in the pass.
        step: usize,
        /// What was wrong there.
        quantity: Quantity,
    },
}

impl fmt::Display for UkfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UkfError::NonFinite(q) => write!(f, "{q} contains NaN or infinite values"),
            UkfError::NonPositiveTimeStep { dt } => {
                write!(f, "time step dt must be > 0, got {dt}")
            }
            UkfError::NotSymmetric { what, asymmetry } => {
                write!(
                    f,
                    "{what} is not symmetric (relative asymmetry {asymmetry:e})"
                )
            }
            UkfError::NotPositiveDefinite(q) => write!(
                f,
                "{q} is not positive definite and the Cholesky policy did not repair it"
            ),
            UkfError::InvalidSigmaParameters { reason } => {
                write!(f, "invalid sigma-point parameters: {reason}")
            }
            UkfError::SigmaCapacity { needed, capacity } => write!(
                f,
                "sigma-point capacity S = {capacity} is too small: the family needs {needed} points"
            ),
            UkfError::DimensionMismatch { expected, found } => {
                write!(f, "dimension mismatch: expected {expected}, found {found}")
            }
            UkfError::InvalidOption { reason } => write!(f, "invalid filter option: {reason}"),
            UkfError::Smoothing { step, quantity } => {
                write!(f, "smoother: step {step}: bad or unusable {quantity}")
            }
        }
    }
}

impl core::error::Error for UkfError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_the_quantity() {
        extern crate std;
        use std::string::ToString;
        let e = UkfError::NonFinite(Quantity::Measurement).to_string();
        assert!(e.contains("measurement z"), "{e}");
        let e = UkfError::SigmaCapacity {
            needed: 13,
            capacity: 7,
        }
        .to_string();
        assert!(e.contains("13") && e.contains('7'), "{e}");
    }
}
