//! The slip kinematics (eqs 5–9) and wheel-speed saturation (Remark 6).

use nalgebra::{Matrix2, SMatrix, SVector};

use crate::error::{SlipError, SlipField};
use crate::params::{Robot, SlipParams};

/// A planar pose `[x, y, θ]`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Pose {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading θ (rad).
    pub theta: f64,
}

/// Wheel angular velocities `[ω_L, ω_R]` (rad/s), the real control input.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelSpeeds {
    /// Left wheel ω_L.
    pub left: f64,
    /// Right wheel ω_R.
    pub right: f64,
}

/// The auxiliary input `[v, ω]` of eq 6.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BodyVelocity {
    /// Linear velocity v (m/s).
    pub v: f64,
    /// Angular velocity ω (rad/s).
    pub omega: f64,
}

/// The pose rate `[ẋ, ẏ, θ̇]` of eq 9.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PoseRate {
    /// ẋ.
    pub x: f64,
    /// ẏ.
    pub y: f64,
    /// θ̇.
    pub theta: f64,
}

/// `T` of eq 7: `[v, ω]ᵀ = T [ω_L, ω_R]ᵀ`,
/// `T = r [[(1−i_L)/2, (1−i_R)/2], [−(1−i_L)/b, (1−i_R)/b]]`.
///
/// # Example
///
/// ```
/// use wmr_slip::{t_matrix, Robot, SlipParams};
/// let t = t_matrix(&Robot::PAPER, &SlipParams::NONE);
/// assert!((t[(0, 0)] - 0.0625).abs() < 1e-15 && (t[(1, 0)] + 0.25).abs() < 1e-15);
/// ```
pub fn t_matrix(robot: &Robot, slip: &SlipParams) -> Matrix2<f64> {
    let (l, r) = (1.0 - slip.i_l, 1.0 - slip.i_r);
    Matrix2::new(
        robot.r * l / 2.0,
        robot.r * r / 2.0,
        -robot.r * l / robot.b,
        robot.r * r / robot.b,
    )
}

/// `T⁻¹` of eq 8:
/// `(1/r) [[1/(1−i_L), −b/(2(1−i_L))], [1/(1−i_R), b/(2(1−i_R))]]`.
///
/// # Errors
///
/// [`SlipError::CompleteSlip`] if `|1 − i| < margin` for either wheel (T is
/// singular at `i = 1`), [`SlipError::NonFinite`] for NaN/∞.
///
/// # Example
///
/// ```
/// use wmr_slip::{t_inverse, t_matrix, Robot, SlipParams};
/// let s = SlipParams { i_l: 0.15, i_r: -0.15, delta: 0.0 };
/// let ti = t_inverse(&Robot::PAPER, &s, 1e-6).unwrap();
/// assert!((ti * t_matrix(&Robot::PAPER, &s) - nalgebra::Matrix2::identity()).norm() < 1e-12);
/// assert!(t_inverse(&Robot::PAPER, &SlipParams { i_r: 1.0, ..s }, 1e-6).is_err());
/// ```
pub fn t_inverse(robot: &Robot, slip: &SlipParams, margin: f64) -> Result<Matrix2<f64>, SlipError> {
    for (field, v) in [(SlipField::IL, slip.i_l), (SlipField::IR, slip.i_r)] {
        if !v.is_finite() {
            return Err(SlipError::NonFinite("slip ratio"));
        }
        if (1.0 - v).abs() < margin {
            return Err(SlipError::CompleteSlip {
                field,
                value: v,
                margin,
            });
        }
    }
    let (l, r) = (1.0 - slip.i_l, 1.0 - slip.i_r);
    Ok(Matrix2::new(
        1.0 / (robot.r * l),
        -robot.b / (2.0 * robot.r * l),
        1.0 / (robot.r * r),
        robot.b / (2.0 * robot.r * r),
    ))
}

/// `[v, ω]` from the wheel speeds under slip (eq 6).
///
/// # Example
///
/// ```
/// use wmr_slip::{body_velocity, Robot, SlipParams, WheelSpeeds};
/// let b = body_velocity(&Robot::PAPER, &SlipParams::NONE, &WheelSpeeds { left: 8.0, right: 8.0 });
/// assert_eq!((b.v, b.omega), (1.0, 0.0));
/// ```
pub fn body_velocity(robot: &Robot, slip: &SlipParams, w: &WheelSpeeds) -> BodyVelocity {
    let vl = robot.r * (1.0 - slip.i_l) * w.left;
    let vr = robot.r * (1.0 - slip.i_r) * w.right;
    BodyVelocity {
        v: 0.5 * (vl + vr),
        omega: (vr - vl) / robot.b,
    }
}

/// Wheel speeds that realise `[v, ω]` under slip `slip` (eq 8 / eq 34).
///
/// # Errors
///
/// As [`t_inverse`].
pub fn wheel_speeds(
    robot: &Robot,
    slip: &SlipParams,
    body: &BodyVelocity,
    margin: f64,
) -> Result<WheelSpeeds, SlipError> {
    let ti = t_inverse(robot, slip, margin)?;
    Ok(WheelSpeeds {
        left: ti[(0, 0)] * body.v + ti[(0, 1)] * body.omega,
        right: ti[(1, 0)] * body.v + ti[(1, 1)] * body.omega,
    })
}

/// The pose rate of eq 9: `ẋ = v (cos θ + δ sin θ)`, `ẏ = v (sin θ − δ cos θ)`,
/// `θ̇ = ω`. The robot moves along `θ − α` at speed `v √(1 + δ²)`.
///
/// # Example
///
/// ```
/// use wmr_slip::{pose_rate, BodyVelocity, Pose, SlipParams};
/// let r = pose_rate(&Pose::default(), &SlipParams { delta: 0.1, ..SlipParams::NONE }, &BodyVelocity { v: 2.0, omega: 0.5 });
/// assert_eq!((r.x, r.y, r.theta), (2.0, -0.2, 0.5));
/// ```
pub fn pose_rate(pose: &Pose, slip: &SlipParams, body: &BodyVelocity) -> PoseRate {
    // One argument reduction for both (the same kernels as `sin` and `cos`).
    pose_rate_at(libm::sincos(pose.theta), slip, body)
}

/// [`pose_rate`] (eq 9) with the heading's `(sin θ, cos θ)` given.
#[inline]
pub(crate) fn pose_rate_at(sc: (f64, f64), slip: &SlipParams, body: &BodyVelocity) -> PoseRate {
    let d = direction_at(sc, slip.delta);
    PoseRate {
        x: body.v * d[0],
        y: body.v * d[1],
        theta: body.omega,
    }
}

/// The direction of eq 9's motion per unit `v`,
/// `d(θ) = [cos θ + δ sin θ, sin θ − δ cos θ]`: the pose rate's position
/// part is `v d(θ)` ([`pose_rate`] forms it with these bits), along
/// `θ − α` with `‖d‖ = √(1 + δ²)`.
///
/// # Example
///
/// ```
/// use wmr_slip::{motion_direction, pose_rate, BodyVelocity, Pose, SlipParams};
/// let (theta, delta) = (0.7, -0.2);
/// let d = motion_direction(theta, delta);
/// assert!((d[0].hypot(d[1]) - (1.0 + delta * delta).sqrt()).abs() < 1e-15);
/// let body = BodyVelocity { v: 1.5, omega: 0.3 };
/// let r = pose_rate(&Pose { x: 0.0, y: 0.0, theta }, &SlipParams { delta, ..SlipParams::NONE }, &body);
/// assert_eq!((r.x, r.y), (1.5 * d[0], 1.5 * d[1]));
/// ```
///
/// # References
///
/// Cui et al., eq 9.
pub fn motion_direction(theta: f64, delta: f64) -> [f64; 2] {
    // `libm::sincos` gives `sin`'s and `cos`'s bits, one reduction for both.
    direction_at(libm::sincos(theta), delta)
}

/// [`motion_direction`] with the heading's `(sin θ, cos θ)` given.
#[inline(always)]
pub(crate) fn direction_at((s, c): (f64, f64), delta: f64) -> [f64; 2] {
    [c + delta * s, s - delta * c]
}

/// `step` of each of the first `count` columns of `points` into `out`, with
/// one [`HeadingTrig`] for the batch (the sigma points' shared heading).
#[inline]
pub(crate) fn columns_sharing_heading<const D: usize, const E: usize, const S: usize>(
    points: &SMatrix<f64, D, S>,
    count: usize,
    out: &mut SMatrix<f64, E, S>,
    mut step: impl FnMut(&SVector<f64, D>, &mut HeadingTrig) -> SVector<f64, E>,
) {
    let mut trig = HeadingTrig::default();
    for i in 0..count.min(S) {
        let x = points.fixed_columns::<1>(i).into_owned();
        out.set_column(i, &step(&x, &mut trig));
    }
}

/// `(sin θ, cos θ)` by `libm::sincos`, kept for the first heading asked
/// and given back for every later heading with the same bits: a batch of
/// sigma points shares the centre's heading in every column whose factor
/// column has no heading entry (with the state order `[x, y, θ, …]` and a
/// lower-triangular factor, the three slip columns, six of the 13 points).
/// Each heading gets exactly `libm::sincos`'s bits.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct HeadingTrig {
    first: Option<(u64, (f64, f64))>,
}

impl HeadingTrig {
    /// `libm::sincos(theta)`.
    #[inline]
    pub(crate) fn of(&mut self, theta: f64) -> (f64, f64) {
        match self.first {
            Some((bits, sc)) if bits == theta.to_bits() => sc,
            Some(_) => libm::sincos(theta),
            None => {
                let sc = libm::sincos(theta);
                self.first = Some((theta.to_bits(), sc));
                sc
            }
        }
    }
}

/// The continuous kinematics of eq 5: pose rate from wheel speeds.
pub fn kinematics(robot: &Robot, pose: &Pose, slip: &SlipParams, w: &WheelSpeeds) -> PoseRate {
    pose_rate(pose, slip, &body_velocity(robot, slip, w))
}

/// Per-wheel speed limits `ω_max` (Remark 6, generalised).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct WheelLimits {
    /// Left wheel |ω_L| ≤ left.
    pub left: f64,
    /// Right wheel |ω_R| ≤ right.
    pub right: f64,
}

impl WheelLimits {
    /// The same limit on both wheels.
    ///
    /// # Errors
    ///
    /// [`SlipError::NonPositiveLimit`] unless finite and > 0.
    pub fn symmetric(omega_max: f64) -> Result<Self, SlipError> {
        let l = Self {
            left: omega_max,
            right: omega_max,
        };
        l.validate()?;
        Ok(l)
    }

    /// Check both limits are finite and > 0.
    ///
    /// # Errors
    ///
    /// [`SlipError::NonPositiveLimit`].
    pub fn validate(&self) -> Result<(), SlipError> {
        for v in [self.left, self.right] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SlipError::NonPositiveLimit(v));
            }
        }
        Ok(())
    }
}

/// How commanded wheel speeds beyond `ω_max` are brought back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum Saturation {
    /// Clip each wheel to its limit independently (Remark 6 as printed).
    /// Changes the curvature `ω/v` when one wheel saturates.
    Clip,
    /// Scale both wheels by the same factor so the worst one sits at its
    /// limit: keeps the ratio ω_R/ω_L, hence the path curvature. Default.
    #[default]
    ScaleBoth,
}

/// Apply the limits; returns the wheel speeds and whether any was limited.
/// NaN input returns zero speeds and `true` (a stop, never a NaN command).
///
/// # Example
///
/// ```
/// use wmr_slip::{saturate, Saturation, WheelLimits, WheelSpeeds};
/// let lim = WheelLimits { left: 10.0, right: 10.0 };
/// let (w, hit) = saturate(&WheelSpeeds { left: 20.0, right: 10.0 }, &lim, Saturation::ScaleBoth);
/// assert!(hit && w.left == 10.0 && w.right == 5.0);
/// let (w, _) = saturate(&WheelSpeeds { left: 20.0, right: 10.0 }, &lim, Saturation::Clip);
/// assert!(w.left == 10.0 && w.right == 10.0);
/// ```
pub fn saturate(w: &WheelSpeeds, limits: &WheelLimits, policy: Saturation) -> (WheelSpeeds, bool) {
    if !(w.left.is_finite() && w.right.is_finite()) {
        return (WheelSpeeds::default(), true);
    }
    let over = (w.left.abs() / limits.left).max(w.right.abs() / limits.right);
    if over <= 1.0 {
        return (*w, false);
    }
    let out = match policy {
        Saturation::Clip => WheelSpeeds {
            left: w.left.clamp(-limits.left, limits.left),
            right: w.right.clamp(-limits.right, limits.right),
        },
        Saturation::ScaleBoth => WheelSpeeds {
            left: w.left / over,
            right: w.right / over,
        },
    };
    (out, true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn eq9_direction_is_theta_minus_alpha() {
        let slip = SlipParams {
            i_l: 0.1,
            i_r: -0.2,
            delta: 0.3,
        };
        let pose = Pose {
            x: 0.0,
            y: 0.0,
            theta: 0.7,
        };
        let r = pose_rate(&pose, &slip, &BodyVelocity { v: 1.5, omega: 0.0 });
        let alpha = slip.alpha();
        let speed = 1.5 * (1.0 + 0.09_f64).sqrt();
        assert_relative_eq!(r.x, speed * (0.7 - alpha).cos(), epsilon = 1e-12);
        assert_relative_eq!(r.y, speed * (0.7 - alpha).sin(), epsilon = 1e-12);
    }

    #[test]
    fn wheel_speeds_round_trip_through_t() {
        let slip = SlipParams {
            i_l: 0.15,
            i_r: -0.15,
            delta: 0.05,
        };
        let body = BodyVelocity {
            v: 2.0,
            omega: -0.4,
        };
        let w = wheel_speeds(&Robot::PAPER, &slip, &body, 1e-6).unwrap();
        let back = body_velocity(&Robot::PAPER, &slip, &w);
        assert_relative_eq!(back.v, 2.0, epsilon = 1e-12);
        assert_relative_eq!(back.omega, -0.4, epsilon = 1e-12);
    }

    #[test]
    fn saturation_keeps_curvature_when_scaling() {
        let lim = WheelLimits {
            left: 5.0,
            right: 8.0,
        };
        let w = WheelSpeeds {
            left: -12.0,
            right: 6.0,
        };
        let (s, hit) = saturate(&w, &lim, Saturation::ScaleBoth);
        assert!(hit);
        assert_relative_eq!(s.right / s.left, w.right / w.left, epsilon = 1e-12);
        assert!(s.left.abs() <= 5.0 + 1e-12 && s.right.abs() <= 8.0 + 1e-12);
        let (n, hit) = saturate(
            &WheelSpeeds {
                left: f64::NAN,
                right: 1.0,
            },
            &lim,
            Saturation::Clip,
        );
        assert!(hit && n == WheelSpeeds::default());
        assert!(WheelLimits::symmetric(0.0).is_err());
    }
}
