//! Slip parameters and robot geometry.

use crate::error::{SlipError, SlipField};

/// The three slip parameters, always by name: the paper orders them
/// `[i_L, i_R, δ]` in section 5 and `[i_R, i_L, δ]` in the filter state.
///
/// # Example
///
/// ```
/// use wmr_slip::SlipParams;
/// let s = SlipParams { i_l: 0.15, i_r: -0.15, delta: 0.1 };
/// assert!(s.validate(1e-3, 1e-3).is_ok());
/// assert!(SlipParams { i_l: 1.0, ..s }.validate(1e-3, 1e-3).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SlipParams {
    /// Left longitudinal slip ratio `i_L = (r ω_L − v_L^s)/(r ω_L)` (eq 2).
    pub i_l: f64,
    /// Right longitudinal slip ratio `i_R` (eq 2).
    pub i_r: f64,
    /// Lateral slip `δ = tan α` (eq 3).
    pub delta: f64,
}

impl SlipParams {
    /// No slip.
    pub const NONE: SlipParams = SlipParams {
        i_l: 0.0,
        i_r: 0.0,
        delta: 0.0,
    };

    /// Check Assumptions 1–2 with safety margins: `|1 − i| ≥ ratio_margin`
    /// for both wheels and `|atan δ| ≤ π/2 − angle_margin`.
    ///
    /// # Errors
    ///
    /// [`SlipError::NonFinite`], [`SlipError::CompleteSlip`],
    /// [`SlipError::LateralSlipTooLarge`].
    pub fn validate(&self, ratio_margin: f64, angle_margin: f64) -> Result<(), SlipError> {
        for (field, v) in [(SlipField::IL, self.i_l), (SlipField::IR, self.i_r)] {
            if !v.is_finite() {
                return Err(SlipError::NonFinite(match field {
                    SlipField::IL => "i_l",
                    _ => "i_r",
                }));
            }
            if (1.0 - v).abs() < ratio_margin {
                return Err(SlipError::CompleteSlip {
                    field,
                    value: v,
                    margin: ratio_margin,
                });
            }
        }
        if !self.delta.is_finite() {
            return Err(SlipError::NonFinite("delta"));
        }
        if libm::atan(self.delta).abs() > core::f64::consts::FRAC_PI_2 - angle_margin {
            return Err(SlipError::LateralSlipTooLarge {
                delta: self.delta,
                margin: angle_margin,
            });
        }
        Ok(())
    }

    /// The lateral slip angle `α = atan δ`.
    pub fn alpha(&self) -> f64 {
        libm::atan(self.delta)
    }
}

/// Differential-drive geometry: wheel radius `r` and the distance `b`
/// between the driving wheels (eq 5).
///
/// # Example
///
/// ```
/// use wmr_slip::Robot;
/// assert!(Robot::new(0.125, 0.5).is_ok());
/// assert!(Robot::new(0.0, 0.5).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Robot {
    /// Wheel radius r (m); the paper: 0.125.
    pub r: f64,
    /// Track width b (m); the paper: 0.5.
    pub b: f64,
}

impl Robot {
    /// The paper's robot, r = 0.125 m, b = 0.5 m (section 5.1).
    pub const PAPER: Robot = Robot { r: 0.125, b: 0.5 };

    /// A validated robot.
    ///
    /// # Errors
    ///
    /// [`SlipError::NonPositiveGeometry`] unless `r, b` are finite and > 0.
    pub fn new(r: f64, b: f64) -> Result<Self, SlipError> {
        let robot = Self { r, b };
        robot.validate()?;
        Ok(robot)
    }

    /// Check `r, b > 0`.
    ///
    /// # Errors
    ///
    /// [`SlipError::NonPositiveGeometry`].
    pub fn validate(&self) -> Result<(), SlipError> {
        if !(self.r.is_finite() && self.r > 0.0) {
            return Err(SlipError::NonPositiveGeometry("wheel radius r"));
        }
        if !(self.b.is_finite() && self.b > 0.0) {
            return Err(SlipError::NonPositiveGeometry("track width b"));
        }
        Ok(())
    }
}
