//! Integrating the pose over one sampling period with the inputs held.

use crate::error::SlipError;
use crate::kinematics::{BodyVelocity, HeadingTrig, Pose, direction_at, pose_rate_at};
use crate::params::SlipParams;

/// How the continuous kinematics (eq 9) are discretised over a step `T`
/// with `v`, `ω` and the slip held constant (zero-order hold).
///
/// Errors for the unicycle with slip at speed `s = v√(1+δ²)` and turn rate
/// `ω` (`tests/integrators.rs` measures them):
///
/// - `Euler`: local position error `≈ ½ s |ω| T²` per step, global `O(T)`.
/// - `Rk4`: local `O(T⁵)`, global `O(T⁴)`; at the paper's `T = 0.02 s`,
///   `v = 2 m/s`, `ω = 0.2 rad/s` the per-step error is below 1e-12 m.
/// - `Exact`: the closed-form arc, exact for held inputs (to rounding).
///
/// # Example
///
/// ```
/// use wmr_slip::{BodyVelocity, Integrator, Pose, SlipParams};
/// let b = BodyVelocity { v: 1.0, omega: 0.5 };
/// let e = Integrator::Euler.step(&Pose::default(), &SlipParams::NONE, &b, 0.1).unwrap();
/// let x = Integrator::Exact.step(&Pose::default(), &SlipParams::NONE, &b, 0.1).unwrap();
/// assert!((e.x - 0.1).abs() < 1e-15 && (x.y - (1.0 - (0.05f64).cos()) / 0.5).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum Integrator {
    /// Explicit (forward) Euler, as in the paper (section 5.1). Default.
    #[default]
    Euler,
    /// Classical fourth-order Runge–Kutta.
    Rk4,
    /// Exact arc for inputs held over the step.
    Exact,
}

impl Integrator {
    /// Advance `pose` by `dt` (heading not wrapped).
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidTimeStep`] for `dt ≤ 0` or non-finite,
    /// [`SlipError::NonFinite`] for NaN/∞ in the pose, slip or input.
    pub fn step(
        &self,
        pose: &Pose,
        slip: &SlipParams,
        body: &BodyVelocity,
        dt: f64,
    ) -> Result<Pose, SlipError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SlipError::InvalidTimeStep(dt));
        }
        let all = [
            pose.x, pose.y, pose.theta, slip.i_l, slip.i_r, slip.delta, body.v, body.omega,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(SlipError::NonFinite("pose, slip or input"));
        }
        Ok(self.advance(pose, slip, body, dt))
    }

    /// The [`Euler`](Self::Euler) step along a motion direction already
    /// formed: `z + T v d`, `θ + T ω`, where `d` is
    /// [`motion_direction`](crate::motion_direction)`(θ, δ)` of the pose's
    /// heading and the slip's `δ` (a caller that has it, such as a
    /// controller that formed it for its own law, saves the `sincos`).
    /// With that `d`, the bits of `Integrator::Euler.step`; unchecked:
    /// non-finite input gives a non-finite pose.
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_slip::{motion_direction, BodyVelocity, Integrator, Pose, SlipParams};
    /// let (pose, slip) = (Pose { x: 1.0, y: -2.0, theta: 0.4 }, SlipParams { delta: 0.1, ..SlipParams::NONE });
    /// let body = BodyVelocity { v: 0.8, omega: -0.5 };
    /// let along = Integrator::euler_along(&pose, motion_direction(pose.theta, slip.delta), &body, 0.02);
    /// assert_eq!(along, Integrator::Euler.step(&pose, &slip, &body, 0.02).unwrap());
    /// ```
    ///
    /// # References
    ///
    /// Cui et al., eq 9 and section 5.1 (the forward Euler discretisation).
    #[inline]
    pub fn euler_along(pose: &Pose, direction: [f64; 2], body: &BodyVelocity, dt: f64) -> Pose {
        Pose {
            x: pose.x + dt * (body.v * direction[0]),
            y: pose.y + dt * (body.v * direction[1]),
            theta: pose.theta + dt * body.omega,
        }
    }

    /// [`Integrator::step`] without its checks, for the filter's process
    /// model (which runs it on every sigma point, after the filter has
    /// checked `u` and `dt`): the same arithmetic, so the same bits for
    /// valid input. A non-finite pose, input or body velocity gives a
    /// non-finite pose back (a NaN heading makes `sincos` NaN; an infinite
    /// speed or turn rate reaches the position or the heading), which is
    /// what the filter turns into a typed error.
    #[inline]
    pub(crate) fn advance(
        &self,
        pose: &Pose,
        slip: &SlipParams,
        body: &BodyVelocity,
        dt: f64,
    ) -> Pose {
        self.advance_with(pose, slip, body, dt, &mut HeadingTrig::default())
    }

    /// [`Integrator::advance`] taking the heading's sine and cosine from
    /// `trig` (the same bits; a batch of sigma points shares one). Always
    /// inlined: it is called once a sigma point.
    #[inline(always)]
    pub(crate) fn advance_with(
        &self,
        pose: &Pose,
        slip: &SlipParams,
        body: &BodyVelocity,
        dt: f64,
        trig: &mut HeadingTrig,
    ) -> Pose {
        match self {
            Integrator::Euler => Self::euler_along(
                pose,
                direction_at(trig.of(pose.theta), slip.delta),
                body,
                dt,
            ),
            Integrator::Rk4 => {
                let mut f = |p: &Pose| pose_rate_at(trig.of(p.theta), slip, body);
                let add = |p: &Pose, k: &crate::kinematics::PoseRate, h: f64| Pose {
                    x: p.x + h * k.x,
                    y: p.y + h * k.y,
                    theta: p.theta + h * k.theta,
                };
                let k1 = f(pose);
                let k2 = f(&add(pose, &k1, dt / 2.0));
                let k3 = f(&add(pose, &k2, dt / 2.0));
                let k4 = f(&add(pose, &k3, dt));
                Pose {
                    x: pose.x + dt / 6.0 * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x),
                    y: pose.y + dt / 6.0 * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y),
                    theta: pose.theta
                        + dt / 6.0 * (k1.theta + 2.0 * k2.theta + 2.0 * k3.theta + k4.theta),
                }
            }
            Integrator::Exact => {
                // Motion along ψ = θ − α at speed s = v √(1 + δ²).
                let alpha = slip.alpha();
                let s = body.v * ukf_core::math::sqrt(1.0 + slip.delta * slip.delta);
                let psi = pose.theta - alpha;
                let w = body.omega;
                let (dx, dy) = if (w * dt).abs() < 1e-9 {
                    // Second-order series of the arc for tiny turns.
                    let (sm, cm) = libm::sincos(psi + 0.5 * w * dt);
                    (s * dt * cm, s * dt * sm)
                } else {
                    // `libm::sincos` gives `sin`'s and `cos`'s bits.
                    let ((s1, c1), (s0, c0)) = (libm::sincos(psi + w * dt), libm::sincos(psi));
                    (s / w * (s1 - s0), -s / w * (c1 - c0))
                };
                Pose {
                    x: pose.x + dx,
                    y: pose.y + dy,
                    theta: pose.theta + w * dt,
                }
            }
        }
    }
}
