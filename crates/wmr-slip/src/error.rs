//! The crate's error type.

use core::fmt;

/// Which slip parameter an error refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SlipField {
    /// Left longitudinal slip ratio `i_L`.
    IL,
    /// Right longitudinal slip ratio `i_R`.
    IR,
    /// Lateral slip `δ = tan α`.
    Delta,
}

impl fmt::Display for SlipField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SlipField::IL => "i_l",
            SlipField::IR => "i_r",
            SlipField::Delta => "delta",
        })
    }
}

/// Errors of `wmr-slip`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum SlipError {
    /// A value was NaN or infinite.
    NonFinite(&'static str),
    /// A longitudinal slip ratio within `margin` of 1 (Assumption 1, Remark
    /// 1: the wheel spins without moving the robot; `T` is singular).
    CompleteSlip {
        /// `i_l` or `i_r`.
        field: SlipField,
        /// The value.
        value: f64,
        /// The margin in force.
        margin: f64,
    },
    /// A lateral slip angle `|α| = |atan δ|` within `margin` of π/2
    /// (Assumption 2, Remark 2).
    LateralSlipTooLarge {
        /// The value of δ.
        delta: f64,
        /// The margin in force (radians).
        margin: f64,
    },
    /// A geometric parameter (wheel radius `r`, track `b`) that is not > 0.
    NonPositiveGeometry(&'static str),
    /// A non-positive or non-finite time step.
    InvalidTimeStep(f64),
    /// A wheel-speed limit that is not > 0.
    NonPositiveLimit(f64),
    /// A slip-profile parameter that is invalid (e.g. a negative noise
    /// standard deviation, unsorted piecewise breakpoints).
    InvalidProfile(&'static str),
    /// An actuator parameter out of range (named).
    InvalidActuator(&'static str),
    /// A terrain patch that is invalid (no area, non-finite vertices).
    InvalidTerrain(&'static str),
}

impl fmt::Display for SlipError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SlipError::NonFinite(w) => write!(f, "{w} is NaN or infinite"),
            SlipError::CompleteSlip {
                field,
                value,
                margin,
            } => write!(
                f,
                "slip ratio {field} = {value} is within {margin} of 1 (complete slip, Assumption 1)"
            ),
            SlipError::LateralSlipTooLarge { delta, margin } => write!(
                f,
                "lateral slip delta = {delta} puts |alpha| within {margin} rad of pi/2 (Assumption 2)"
            ),
            SlipError::NonPositiveGeometry(w) => write!(f, "{w} must be > 0"),
            SlipError::InvalidTimeStep(dt) => write!(f, "time step {dt} must be finite and > 0"),
            SlipError::NonPositiveLimit(w) => {
                write!(f, "wheel-speed limit {w} must be finite and > 0")
            }
            SlipError::InvalidProfile(w) => write!(f, "invalid slip profile: {w}"),
            SlipError::InvalidActuator(w) => write!(f, "invalid actuator: {w}"),
            SlipError::InvalidTerrain(w) => write!(f, "invalid terrain patch: {w}"),
        }
    }
}

impl core::error::Error for SlipError {}
