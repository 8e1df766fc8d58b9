//! A model of each wheel's actuator: a first-order lag behind the command
//! and a limit on the wheel's angular acceleration.
//!
//! The paper treats the commanded wheel speeds of eq 34 as realised
//! instantly. A real motor with its drive follows a speed command with a
//! lag and cannot accelerate without bound; this is the plant-side model of
//! both, used by the scenario runner's plant (not by the controller, which
//! does not know it).

use crate::error::SlipError;
use crate::kinematics::WheelSpeeds;

/// Each wheel's actuator: `τ ω̇ = ω_cmd − ω` (held command over a step,
/// integrated exactly), then `|ω(k+1) − ω(k)| ≤ a_max T`.
///
/// `time_constant = 0` is an ideal actuator (the wheel reaches the command
/// within the step); `accel_limit = None` is no acceleration limit.
/// [`Actuator::IDEAL`] has both and is the default.
///
/// # Example
///
/// ```
/// use wmr_slip::{Actuator, WheelSpeeds};
/// let motor = Actuator { time_constant: 0.05, accel_limit: Some(100.0) };
/// let cmd = WheelSpeeds { left: 10.0, right: -10.0 };
/// let w = motor.step(&WheelSpeeds::default(), &cmd, 0.02)?;
/// // The lag alone would reach 10 (1 − e^{−0.4}) = 3.30; 100 rad/s² caps it at 2.
/// assert!((w.left - 2.0).abs() < 1e-12 && (w.right + 2.0).abs() < 1e-12);
/// assert_eq!(wmr_slip::Actuator::IDEAL.step(&w, &cmd, 0.02)?, cmd);
/// # Ok::<(), wmr_slip::SlipError>(())
/// ```
///
/// # References
///
/// A first-order motor-speed model with a rate limit is the usual
/// reduced-order model of a speed-controlled DC drive (e.g. Siciliano et
/// al., *Robotics: Modelling, Planning and Control*, 2009, section 5.5).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct Actuator {
    /// The lag's time constant τ ≥ 0 (s); 0 is ideal.
    pub time_constant: f64,
    /// The largest |ω̇| of a wheel (rad/s²); `None`: unlimited.
    pub accel_limit: Option<f64>,
}

impl Default for Actuator {
    fn default() -> Self {
        Self::IDEAL
    }
}

impl Actuator {
    /// No lag and no acceleration limit: the wheel speed equals the command.
    pub const IDEAL: Actuator = Actuator {
        time_constant: 0.0,
        accel_limit: None,
    };

    /// Whether this is the ideal actuator.
    pub fn is_ideal(&self) -> bool {
        self.time_constant == 0.0 && self.accel_limit.is_none()
    }

    /// Check that `τ ≥ 0` is finite and the acceleration limit, if any, is
    /// finite and > 0.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidActuator`] naming the parameter.
    pub fn validate(&self) -> Result<(), SlipError> {
        if !(self.time_constant.is_finite() && self.time_constant >= 0.0) {
            return Err(SlipError::InvalidActuator(
                "time_constant must be finite and >= 0",
            ));
        }
        if let Some(a) = self.accel_limit
            && !(a.is_finite() && a > 0.0)
        {
            return Err(SlipError::InvalidActuator(
                "accel_limit must be finite and > 0",
            ));
        }
        Ok(())
    }

    /// The wheel speeds one step `dt` after `current`, with `command` held
    /// over the step.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidTimeStep`] for `dt ≤ 0`,
    /// [`SlipError::NonFinite`] for NaN/∞ speeds, and the errors of
    /// [`validate`](Self::validate).
    pub fn step(
        &self,
        current: &WheelSpeeds,
        command: &WheelSpeeds,
        dt: f64,
    ) -> Result<WheelSpeeds, SlipError> {
        self.validate()?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SlipError::InvalidTimeStep(dt));
        }
        if ![current.left, current.right, command.left, command.right]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(SlipError::NonFinite("wheel speeds"));
        }
        // Exact zero-order-hold solution of τ ω̇ = ω_c − ω.
        let keep = if self.time_constant > 0.0 {
            libm::exp(-dt / self.time_constant)
        } else {
            0.0
        };
        let one = |w: f64, c: f64| {
            let lagged = c + (w - c) * keep;
            match self.accel_limit {
                Some(a) => w + (lagged - w).clamp(-a * dt, a * dt),
                None => lagged,
            }
        };
        Ok(WheelSpeeds {
            left: one(current.left, command.left),
            right: one(current.right, command.right),
        })
    }
}

/// A drive motor behind a reduction gear: its speed limit as a wheel-speed
/// limit, `ω_max = n_max · 2π / 60 / ratio`.
///
/// The paper's experimental robot (section 5.2) has motors "with the
/// maximum permissible speed of 3900 n/min" connected to the wheels "by a
/// reduction gears box" whose ratio it does not give.
///
/// # Example
///
/// ```
/// use wmr_slip::Gearmotor;
/// let drive = Gearmotor { max_motor_rpm: 3900.0, gear_ratio: 10.0 };
/// // 3900 rpm = 408.4 rad/s at the motor, 40.84 rad/s at the wheel.
/// assert!((drive.wheel_speed_limit()? - 40.840704496667314).abs() < 1e-12);
/// # Ok::<(), wmr_slip::SlipError>(())
/// ```
///
/// # References
///
/// Cui et al., section 5.2 (the motor limit).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Gearmotor {
    /// The motor's largest speed (revolutions per minute).
    pub max_motor_rpm: f64,
    /// Motor revolutions per wheel revolution (> 0).
    pub gear_ratio: f64,
}

impl Gearmotor {
    /// Check that both parameters are finite and > 0.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidActuator`] naming the parameter.
    pub fn validate(&self) -> Result<(), SlipError> {
        if !(self.max_motor_rpm.is_finite() && self.max_motor_rpm > 0.0) {
            return Err(SlipError::InvalidActuator(
                "max_motor_rpm must be finite and > 0",
            ));
        }
        if !(self.gear_ratio.is_finite() && self.gear_ratio > 0.0) {
            return Err(SlipError::InvalidActuator(
                "gear_ratio must be finite and > 0",
            ));
        }
        Ok(())
    }

    /// The wheel's largest speed (rad/s).
    ///
    /// # Errors
    ///
    /// As [`validate`](Self::validate).
    pub fn wheel_speed_limit(&self) -> Result<f64, SlipError> {
        self.validate()?;
        Ok(self.max_motor_rpm * core::f64::consts::TAU / 60.0 / self.gear_ratio)
    }

    /// `w` with each wheel clamped to `±`[`wheel_speed_limit`](Self::wheel_speed_limit).
    ///
    /// # Errors
    ///
    /// As [`validate`](Self::validate).
    pub fn clamp(&self, w: &WheelSpeeds) -> Result<WheelSpeeds, SlipError> {
        let m = self.wheel_speed_limit()?;
        Ok(WheelSpeeds {
            left: w.left.clamp(-m, m),
            right: w.right.clamp(-m, m),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn the_lag_follows_the_closed_form_of_a_step_response() {
        // ω(t) = ω_c (1 − e^{−t/τ}) for a step at t = 0, at every sample.
        let m = Actuator {
            time_constant: 0.05,
            accel_limit: None,
        };
        let cmd = WheelSpeeds {
            left: 12.0,
            right: -7.0,
        };
        let mut w = WheelSpeeds::default();
        for k in 1..=50 {
            w = m.step(&w, &cmd, 0.02).unwrap();
            let f = 1.0 - (-(k as f64) * 0.02 / 0.05).exp();
            assert_relative_eq!(w.left, 12.0 * f, epsilon = 1e-12);
            assert_relative_eq!(w.right, -7.0 * f, epsilon = 1e-12);
        }
    }

    #[test]
    fn the_acceleration_limit_gives_a_ramp() {
        let m = Actuator {
            time_constant: 0.0,
            accel_limit: Some(50.0),
        };
        let cmd = WheelSpeeds {
            left: 5.0,
            right: 0.0,
        };
        let mut w = WheelSpeeds::default();
        for k in 1..=5 {
            w = m.step(&w, &cmd, 0.02).unwrap();
            assert_relative_eq!(w.left, (k as f64 * 1.0).min(5.0), epsilon = 1e-12);
        }
        assert_eq!(w.right, 0.0);
    }

    #[test]
    fn the_gearmotor_limit_is_rpm_over_the_ratio_and_clamps_both_wheels() {
        let g = Gearmotor {
            max_motor_rpm: 600.0,
            gear_ratio: 2.0,
        };
        // 600 rpm = 10 rev/s = 20π rad/s at the motor, 10π at the wheel.
        let m = g.wheel_speed_limit().unwrap();
        assert_relative_eq!(m, 10.0 * core::f64::consts::PI, epsilon = 1e-12);
        let w = g
            .clamp(&WheelSpeeds {
                left: 100.0,
                right: -100.0,
            })
            .unwrap();
        assert_eq!((w.left, w.right), (m, -m));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let a = Gearmotor {
                max_motor_rpm: bad,
                gear_ratio: 1.0,
            };
            let b = Gearmotor {
                max_motor_rpm: 1.0,
                gear_ratio: bad,
            };
            assert!(matches!(a.validate(), Err(SlipError::InvalidActuator(_))));
            assert!(b.wheel_speed_limit().is_err());
        }
    }

    #[test]
    fn bad_parameters_and_inputs_are_typed_errors() {
        let w = WheelSpeeds::default();
        let bad_tau = Actuator {
            time_constant: -1.0,
            accel_limit: None,
        };
        assert!(matches!(
            bad_tau.step(&w, &w, 0.02),
            Err(SlipError::InvalidActuator(_))
        ));
        let bad_a = Actuator {
            time_constant: 0.0,
            accel_limit: Some(0.0),
        };
        assert!(bad_a.validate().is_err());
        assert!(matches!(
            Actuator::IDEAL.step(&w, &w, 0.0),
            Err(SlipError::InvalidTimeStep(_))
        ));
        let nan = WheelSpeeds {
            left: f64::NAN,
            right: 0.0,
        };
        assert!(matches!(
            Actuator::IDEAL.step(&w, &nan, 0.02),
            Err(SlipError::NonFinite(_))
        ));
    }
}
