//! Skid-steer kinematics by instantaneous centres of rotation (ICR): the
//! model of Martínez et al. (2005) and Mandow et al. (2007), with the ICR
//! coordinates as estimated states in place of the paper's slip ratios.
//!
//! In the robot's frame (x forward, y left), the left and right treads'
//! ICRs lie at lateral coordinates `y_L`, `y_R` and the vehicle's ICR at
//! longitudinal coordinate `x_v`. A tread of surface speed `V = r ω` moves
//! the ground under it as the vehicle's rotation about its ICR says:
//! `V_L = v_x − ω y_L`, `V_R = v_x − ω y_R`, so
//!
//! ```text
//! ω   = (V_R − V_L) / (y_L − y_R)
//! v_x = (V_R y_L − V_L y_R) / (y_L − y_R)
//! v_y = −x_v ω
//! ```
//!
//! and the pose moves by `ẋ = v_x cos θ − v_y sin θ`, `ẏ = v_x sin θ +
//! v_y cos θ`, `θ̇ = ω`. A differential drive without slip is `y_L = b/2`,
//! `y_R = −b/2`, `x_v = 0`; a skid-steer robot's effective track `y_L − y_R`
//! is larger than its geometric one, because its turns are mostly skid.

use nalgebra::{SMatrix, SVector};
use ukf_core::{ProcessModel, wrap_angle};

use crate::dynamics::{SlipDynamics, wheel_travel};
use crate::kinematics::{HeadingTrig, columns_sharing_heading};
use crate::params::Robot;

/// The ICR coordinates of a skid-steer robot (m): the left and right
/// treads' lateral ICR coordinates and the vehicle's longitudinal one.
///
/// # Example
///
/// ```
/// use wmr_slip::{IcrParams, Robot};
/// let nominal = IcrParams::of_robot(&Robot::PAPER);
/// assert_eq!((nominal.y_l, nominal.y_r, nominal.x_v), (0.25, -0.25, 0.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct IcrParams {
    /// The left tread's ICR, lateral (m, > `y_r`).
    pub y_l: f64,
    /// The right tread's ICR, lateral (m).
    pub y_r: f64,
    /// The vehicle's ICR, longitudinal (m).
    pub x_v: f64,
}

impl IcrParams {
    /// The ICRs of a differential drive without slip: `±b/2`, `x_v = 0`.
    pub fn of_robot(robot: &Robot) -> Self {
        Self {
            y_l: 0.5 * robot.b,
            y_r: -0.5 * robot.b,
            x_v: 0.0,
        }
    }

    /// The body velocity `[v_x, v_y, ω]` for wheel speeds `[ω_L, ω_R]`
    /// (module docs); NaN when the treads' ICRs coincide (`y_L ≤ y_R`).
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_slip::{IcrParams, Robot};
    /// let icr = IcrParams { y_l: 0.5, y_r: -0.5, x_v: 0.1 };
    /// // Turning on the spot at 1 m/s tread speed: ω = 2 / 1 m.
    /// let [vx, vy, w] = icr.body_velocity(&Robot::PAPER, [-8.0, 8.0]);
    /// assert_eq!((vx, w), (0.0, 2.0));
    /// assert!((vy + 0.2).abs() < 1e-15);
    /// ```
    pub fn body_velocity(&self, robot: &Robot, wheels: [f64; 2]) -> [f64; 3] {
        let (vl, vr) = (robot.r * wheels[0], robot.r * wheels[1]);
        let track = self.y_l - self.y_r;
        if !(track > 0.0) {
            return [f64::NAN; 3];
        }
        let w = (vr - vl) / track;
        [(vr * self.y_l - vl * self.y_r) / track, -self.x_v * w, w]
    }
}

/// The process model of a skid-steer robot on the state `[x, y, θ, y_L,
/// y_R, x_v]`: the pose moves by the ICR kinematics (module docs) under
/// wheel speeds `u = [ω_L, ω_R]`, by explicit Euler over `dt`; the ICR
/// coordinates evolve by `dynamics` (reverting, if at all, to `mean`).
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::ProcessModel;
/// use wmr_slip::{IcrParams, IcrProcess, Robot, SlipDynamics};
/// let f = IcrProcess {
///     robot: Robot::PAPER,
///     dynamics: SlipDynamics::Travel,
///     mean: IcrParams::of_robot(&Robot::PAPER),
/// };
/// let x0 = SVector::<f64, 6>::from([0.0, 0.0, 0.0, 0.25, -0.25, 0.0]);
/// let x = f.transition(&x0, &SVector::<f64, 2>::new(8.0, 8.0), 0.1);
/// assert!((x[0] - 0.1).abs() < 1e-15); // straight at 1 m/s
/// ```
///
/// # References
///
/// - J. L. Martínez, A. Mandow, J. Morales, S. Pedraza, A.
///   García-Cerezo, "Approximating kinematics for tracked mobile robots",
///   The International Journal of Robotics Research 24(10), 2005.
/// - A. Mandow, J. L. Martínez, J. Morales, J. L. Blanco, A.
///   García-Cerezo, J. González, "Experimental kinematics for wheeled
///   skid-steer mobile robots", IEEE/RSJ IROS 2007.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IcrProcess {
    /// Wheel radius (the track width gives the nominal ICRs only).
    pub robot: Robot,
    /// How the ICR coordinates evolve.
    pub dynamics: SlipDynamics,
    /// The ICRs a Gauss–Markov model reverts to.
    pub mean: IcrParams,
}

impl ProcessModel<6, 2> for IcrProcess {
    fn transition(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>, dt: f64) -> SVector<f64, 6> {
        self.transition_with(x, u, dt, &mut HeadingTrig::default())
    }
    /// Every point with the first point's heading reuses its sine and
    /// cosine (the same bits as [`transition`](Self::transition)).
    fn transition_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 6, S>,
        count: usize,
        u: &SVector<f64, 2>,
        dt: f64,
        out: &mut SMatrix<f64, 6, S>,
    ) {
        columns_sharing_heading(points, count, out, |x, trig| {
            self.transition_with(x, u, dt, trig)
        });
    }
}

impl IcrProcess {
    /// [`ProcessModel::transition`] with the heading's sine and cosine from
    /// `trig`. Always inlined, as `SlipProcess`'s is.
    #[inline(always)]
    fn transition_with(
        &self,
        x: &SVector<f64, 6>,
        u: &SVector<f64, 2>,
        dt: f64,
        trig: &mut HeadingTrig,
    ) -> SVector<f64, 6> {
        let icr = IcrParams {
            y_l: x[3],
            y_r: x[4],
            x_v: x[5],
        };
        let [vx, vy, w] = icr.body_velocity(&self.robot, [u[0], u[1]]);
        let (s, c) = trig.of(x[2]);
        let mut y = *x;
        y[0] += dt * (vx * c - vy * s);
        y[1] += dt * (vx * s + vy * c);
        y[2] = wrap_angle(x[2] + dt * w);
        let d = wheel_travel(&self.robot, [u[0], u[1]], dt);
        let m = [self.mean.y_l, self.mean.y_r, self.mean.x_v];
        let a = self.dynamics.advance([x[3], x[4], x[5]], m, d);
        (y[3], y[4], y[5]) = (a[0], a[1], a[2]);
        if !(vx.is_finite() && w.is_finite()) {
            return SVector::repeat(f64::NAN);
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_icrs_are_the_differential_drive() {
        // Against eq 6 without slip: v = r(ω_L + ω_R)/2, ω = r(ω_R − ω_L)/b.
        let robot = Robot { r: 0.1, b: 0.6 };
        let icr = IcrParams::of_robot(&robot);
        for w in [[3.0, 5.0], [-2.0, 7.0], [4.0, -4.0]] {
            let [vx, vy, om] = icr.body_velocity(&robot, w);
            approx::assert_relative_eq!(vx, 0.05 * (w[0] + w[1]), epsilon = 1e-15);
            approx::assert_relative_eq!(om, 0.1 * (w[1] - w[0]) / 0.6, epsilon = 1e-15);
            assert_eq!(vy, 0.0);
        }
    }

    #[test]
    fn each_tread_moves_the_ground_as_the_rotation_about_its_icr_says() {
        let robot = Robot::PAPER;
        let icr = IcrParams {
            y_l: 0.7,
            y_r: -0.4,
            x_v: 0.2,
        };
        let w = [3.0, 9.0];
        let [vx, vy, om] = icr.body_velocity(&robot, w);
        approx::assert_relative_eq!(vx - om * icr.y_l, robot.r * w[0], epsilon = 1e-14);
        approx::assert_relative_eq!(vx - om * icr.y_r, robot.r * w[1], epsilon = 1e-14);
        approx::assert_relative_eq!(vy, -icr.x_v * om, epsilon = 1e-15);
        let coincident = IcrParams {
            y_l: 0.1,
            y_r: 0.1,
            x_v: 0.0,
        };
        assert!(coincident.body_velocity(&robot, w)[0].is_nan());
    }
}
