//! The crate's error type.

use core::fmt;

/// Errors of `ukf-adaptive`. Every constructor or observation that returns
/// one leaves the scheme unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum AdaptError {
    /// A window length of 0.
    ZeroWindow,
    /// A window longer than the const capacity `CAP`.
    WindowTooLarge {
        /// Requested length.
        len: usize,
        /// Capacity of the type.
        capacity: usize,
    },
    /// A forgetting/fading factor outside the open interval (0, 1).
    FactorOutOfRange {
        /// Which factor (`"alpha"` or `"b"`).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A floor above its ceiling.
    FloorAboveCeiling {
        /// `"Q"` or `"R"`.
        which: &'static str,
        /// The floor.
        floor: f64,
        /// The ceiling.
        ceiling: f64,
    },
    /// A bound that is negative or NaN (or a zero floor for `R`, which must
    /// stay positive definite).
    InvalidBound {
        /// `"Q"` or `"R"`.
        which: &'static str,
        /// The value given.
        value: f64,
    },
    /// A Q block that does not fit in the state.
    InvalidBlock {
        /// First index of the block.
        start: usize,
        /// Length of the block.
        len: usize,
        /// State dimension.
        dim: usize,
    },
    /// A non-finite value in the observation (innovation, residual, gain,
    /// covariances) or in a nominal covariance.
    NonFinite(&'static str),
    /// A nominal covariance that is not symmetric PSD (Q) or SPD (R).
    InvalidCovariance(&'static str),
    /// The scheme needs `Observation::posterior_spread` and it was `None`.
    MissingPosteriorSpread,
    /// The filter rejected the adapted noise.
    Filter(ukf_core::UkfError),
}

impl fmt::Display for AdaptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AdaptError::ZeroWindow => f.write_str("window length must be at least 1"),
            AdaptError::WindowTooLarge { len, capacity } => {
                write!(f, "window length {len} exceeds the capacity {capacity}")
            }
            AdaptError::FactorOutOfRange { name, value } => {
                write!(f, "factor {name} = {value} must lie in (0, 1)")
            }
            AdaptError::FloorAboveCeiling {
                which,
                floor,
                ceiling,
            } => write!(f, "{which} floor {floor} is above its ceiling {ceiling}"),
            AdaptError::InvalidBound { which, value } => {
                write!(f, "{which} bound {value} is invalid (must be finite and >= 0; R floor > 0)")
            }
            AdaptError::InvalidBlock { start, len, dim } => write!(
                f,
                "Q block [{start}, {start} + {len}) does not fit in a state of dimension {dim}"
            ),
            AdaptError::NonFinite(what) => write!(f, "{what} contains NaN or infinite values"),
            AdaptError::InvalidCovariance(what) => {
                write!(f, "{what} is not a valid (symmetric, PSD) covariance")
            }
            AdaptError::MissingPosteriorSpread => f.write_str(
                "this scheme needs the posterior measurement spread H P+ H^T (Observation::with_posterior_spread)",
            ),
            AdaptError::Filter(e) => write!(f, "the filter rejected the adapted noise: {e}"),
        }
    }
}

impl core::error::Error for AdaptError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            AdaptError::Filter(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ukf_core::UkfError> for AdaptError {
    fn from(e: ukf_core::UkfError) -> Self {
        AdaptError::Filter(e)
    }
}
