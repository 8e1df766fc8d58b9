//! The Lyapunov argument of eqs 40–48 as code: the continuous-time closed
//! loop, `V` (eq 40), its analytic derivative (eq 41) and the bounds of
//! eqs 42/44/46 for the printed law and of R23 for the feed-forward law.
//! Used by the property tests, and by anyone checking a law on their own
//! robot. Every quantity comes from [`equations`](crate::equations) through
//! the same law evaluation the discrete controller runs.

use avoidance_potential::{Obstacle, Obstacles};
use wmr_slip::{BodyVelocity, Pose, SlipParams, WheelSpeeds, body_velocity, pose_rate, t_inverse};

use crate::config::{ControllerConfig, Law, Reference};
use crate::equations::{eq28_big_e_rate, eq31_e3, eq40_lyapunov, r23_feedback};
use crate::error::ControlError;

/// The continuous closed loop of eqs 31–34 for the configured law, with
/// wheel speeds through the *estimated* `T̂⁻¹` (eq 34) acting on the *true*
/// slip, and the exact `θ̇_r` (eq 27, with `Ė` from the vector field and the
/// potential's Hessian) plus an estimation error `η` (`|η| ≤ ε` in eq 42).
///
/// # Example
///
/// ```
/// use unified_control::{lyapunov::ClosedLoop, ControllerConfig, Reference};
/// use wmr_slip::{Pose, SlipParams};
/// let cl = ClosedLoop::new(ControllerConfig::default(), SlipParams::NONE);
/// let r = Reference { xdot: 2.0, ..Reference::default() };
/// // 1 m to the side of a moving reference: V̇ = −σ(1) < 0 with feed-forward.
/// let vdot = cl.vdot(&Pose { x: 0.0, y: 1.0, theta: 0.0 }, &r, &[])?;
/// assert!(vdot < 0.0);
/// # Ok::<(), unified_control::ControlError>(())
/// ```
///
/// # References
///
/// Cui et al., eqs 40–48; `docs/reproduction.md` R12 and R23.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosedLoop {
    /// The controller (law, gains, geometry, sign convention).
    pub controller: ControllerConfig,
    /// The slip the plant has.
    pub true_slip: SlipParams,
    /// The slip the controller uses (δ̂, î).
    pub est_slip: SlipParams,
    /// `η = θ̂̇_r − θ̇_r`.
    pub rate_error: f64,
}

/// Everything the closed loop produces at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flow {
    /// `[ẋ, ẏ, θ̇]` of the robot.
    pub pose_rate: [f64; 3],
    /// Commanded `[v, ω]`.
    pub command: BodyVelocity,
    /// `E` (eq 26).
    pub big_e: [f64; 2],
    /// `∇V_ob`.
    pub grad: [f64; 2],
    /// `θ_r`.
    pub theta_r: f64,
    /// The exact `θ̇_r` (eq 27).
    pub theta_r_rate: f64,
    /// `[e₁, e₂, e₃]`.
    pub e: [f64; 3],
}

/// `V = ½(e₁² + e₂² + e₃²) + V_ob` (eq 40), with `θ_r` of the configured
/// law under the slip estimate `slip` (`e₃ = 0` where the law is singular);
/// `+∞` inside an avoidance region.
///
/// # Example
///
/// ```
/// use unified_control::{lyapunov::lyapunov, ControllerConfig, Reference};
/// use wmr_slip::{Pose, SlipParams};
/// let v = lyapunov(&Pose { x: -3.0, y: 4.0, theta: 0.0 }, &SlipParams::NONE,
///     &Reference::default(), &[], &ControllerConfig::paper());
/// // θ_r points at the reference: e₃ = −atan2(−4, 3).
/// assert!((v - 12.5 - 0.5 * (4.0f64).atan2(3.0).powi(2)).abs() < 1e-12);
/// ```
///
/// # References
///
/// Cui et al., eq 40.
pub fn lyapunov(
    pose: &Pose,
    slip: &SlipParams,
    reference: &Reference,
    obstacles: &[Obstacle],
    controller: &ControllerConfig,
) -> f64 {
    match controller.law_point(pose, slip, reference, obstacles) {
        Ok(p) => {
            let e3 = p.theta_r.map_or(0.0, |t| eq31_e3(pose.theta, t));
            eq40_lyapunov(p.terms.e, e3, p.terms.v_ob)
        }
        Err(_) => f64::INFINITY,
    }
}

impl ClosedLoop {
    /// A closed loop whose controller knows the slip exactly and the exact
    /// `θ̇_r` (`η = 0`).
    pub fn new(controller: ControllerConfig, slip: SlipParams) -> Self {
        Self {
            controller,
            true_slip: slip,
            est_slip: slip,
            rate_error: 0.0,
        }
    }

    /// Evaluate the closed loop at `pose` with `reference` (its velocity is
    /// held).
    ///
    /// # Errors
    ///
    /// [`ControlError::Collision`] inside an avoidance region,
    /// [`ControlError::NonFinite`] where the law is singular or `î` is at 1.
    pub fn flow(
        &self,
        pose: &Pose,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<Flow, ControlError> {
        self.flow_seen(pose, reference, reference, obstacles)
    }

    /// [`flow`](Self::flow) where the controller sees `seen` (for example a
    /// wrong reference velocity) while the reference really moves as
    /// `reference`.
    ///
    /// # Errors
    ///
    /// As [`flow`](Self::flow).
    pub fn flow_seen(
        &self,
        pose: &Pose,
        reference: &Reference,
        seen: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<Flow, ControlError> {
        let c = &self.controller;
        let field = Obstacles(obstacles);
        let hs = field.hessian(pose.x, pose.y)?;
        let point = c.law_point(pose, &self.est_slip, seen, obstacles)?;
        let theta_r = point.theta_r.ok_or(ControlError::NonFinite(
            "the law is singular here (Remark 7)",
        ))?;
        let e3 = eq31_e3(pose.theta, theta_r);
        let v = c.law_v(pose, &self.est_slip, &point, e3);
        let ti = t_inverse(&c.robot, &self.est_slip, 1e-9)
            .map_err(|_| ControlError::NonFinite("slip estimate at 1"))?;
        let wheels_for = |v: f64, w: f64| WheelSpeeds {
            left: ti[(0, 0)] * v + ti[(0, 1)] * w,
            right: ti[(1, 0)] * v + ti[(1, 1)] * w,
        };
        let motion = |omega: f64| {
            pose_rate(
                pose,
                &self.true_slip,
                &body_velocity(&c.robot, &self.true_slip, &wheels_for(v, omega)),
            )
        };
        let exact_rate = |r: &wmr_slip::PoseRate| {
            c.law_rate(seen, &point, eq28_big_e_rate([r.x, r.y], reference, &hs))
        };
        let omega_for =
            |rate: f64| c.law_omega(pose, &self.est_slip, &point, e3, rate + self.rate_error);
        // ω depends on θ̇_r, and θ̇_r on ż(ω) when î ≠ i (the wheel mix):
        // iterate to the fixed point (one pass when î = i).
        let mut r = motion(omega_for(0.0));
        let mut rate = exact_rate(&r);
        let mut omega = omega_for(rate);
        for _ in 0..50 {
            r = motion(omega);
            rate = exact_rate(&r);
            let next = omega_for(rate);
            let done = (next - omega).abs() <= 1e-14 * (1.0 + next.abs());
            omega = next;
            if done {
                break;
            }
        }
        let flow = Flow {
            pose_rate: [r.x, r.y, r.theta],
            command: BodyVelocity { v, omega },
            big_e: point.terms.big_e,
            grad: point.terms.grad,
            theta_r,
            theta_r_rate: rate,
            e: [point.terms.e[0], point.terms.e[1], e3],
        };
        if flow
            .pose_rate
            .iter()
            .chain([&omega, &rate])
            .all(|x| x.is_finite())
        {
            Ok(flow)
        } else {
            Err(ControlError::NonFinite("closed loop"))
        }
    }

    /// `V̇` by eq 41: `e₁ė₁ + e₂ė₂ + e₃ė₃ + ∂V_ob/∂x ẋ + ∂V_ob/∂y ẏ`.
    ///
    /// # Errors
    ///
    /// As [`flow`](Self::flow).
    pub fn vdot(
        &self,
        pose: &Pose,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<f64, ControlError> {
        self.vdot_seen(pose, reference, reference, obstacles)
    }

    /// `V̇` (eq 41) when the controller sees `seen` while the reference
    /// moves as `reference` (see [`flow_seen`](Self::flow_seen)).
    ///
    /// # Errors
    ///
    /// As [`flow`](Self::flow).
    pub fn vdot_seen(
        &self,
        pose: &Pose,
        reference: &Reference,
        seen: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<f64, ControlError> {
        let f = self.flow_seen(pose, reference, seen, obstacles)?;
        let g = f.grad;
        let [xd, yd, td] = f.pose_rate;
        let [e1, e2, e3] = f.e;
        Ok(e1 * (xd - reference.xdot)
            + e2 * (yd - reference.ydot)
            + e3 * (td - f.theta_r_rate)
            + g[0] * xd
            + g[1] * yd)
    }

    /// The bound on `V̇` that the law's proof gives, for `|η| ≤ eps`:
    ///
    /// - printed law, eq 42 (eqs 44 and 46 as special cases):
    ///   `−k₁‖E‖²(cos e₃ + δ̂ sin e₃)² − e₁ẋ_r − e₂ẏ_r − |e₃|(k₂|e₃| − ε)`;
    /// - feed-forward law (R23): `∇V_ob·ż_r − σ(‖E‖)‖E‖ − |e₃|(k₂|e₃| − ε)`,
    ///   which outside the detection region is `−σ(‖e‖)‖e‖ − …`: the
    ///   tracking error itself decreases, with no `e·ż_r` term left.
    ///
    /// # Errors
    ///
    /// As [`flow`](Self::flow); [`ControlError::InvalidConfig`] for the
    /// Kanayama law, whose proof uses its own Lyapunov function.
    pub fn vdot_bound(
        &self,
        pose: &Pose,
        reference: &Reference,
        obstacles: &[Obstacle],
        eps: f64,
    ) -> Result<f64, ControlError> {
        let f = self.flow(pose, reference, obstacles)?;
        let c = &self.controller;
        let [e1, e2, e3] = f.e;
        let rho = libm::hypot(f.big_e[0], f.big_e[1]);
        let heading = -e3.abs() * (c.gains.k2 * e3.abs() - eps);
        match c.law {
            Law::Printed => {
                let (sin_e3, cos_e3) = libm::sincos(e3);
                let k = cos_e3 + self.est_slip.delta * sin_e3;
                Ok(
                    -c.gains.k1 * rho * rho * k * k - e1 * reference.xdot - e2 * reference.ydot
                        + heading,
                )
            }
            Law::FeedForward => {
                let (sigma, _) = r23_feedback(c.gains.k1, rho, c.feedback_limit);
                Ok(f.grad[0] * reference.xdot + f.grad[1] * reference.ydot - sigma * rho + heading)
            }
            _ => Err(ControlError::InvalidConfig(
                "no eq 42 bound for this law (Kanayama's proof uses its own Lyapunov function)",
            )),
        }
    }
}
