//! The Lyapunov argument of eqs 40–48 as code: the continuous-time closed
//! loop, `V` (eq 40), its analytic derivative (eq 41) and the bound of
//! eqs 42/44/46. Used by the property tests, and by anyone checking the law
//! on their own robot.

use avoidance_potential::{Obstacle, Obstacles};
use wmr_slip::{
    BodyVelocity, Pose, Robot, SlipParams, WheelSpeeds, body_velocity, pose_rate, t_inverse,
};

use crate::error::ControlError;
use crate::law::{Gains, Reference, SignConvention};
use crate::wrap;

/// The continuous closed loop of eqs 31–33 with wheel speeds through the
/// *estimated* `T̂⁻¹` (eq 34) acting on the *true* slip, and the exact
/// `θ̇_r` (eq 27, with `Ė` from the vector field and the potential's
/// Hessian) plus an estimation error `η` (`|η| ≤ ε` in eq 42).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosedLoop {
    /// Gains.
    pub gains: Gains,
    /// Geometry.
    pub robot: Robot,
    /// Sign convention.
    pub convention: SignConvention,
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
    /// `θ_r`.
    pub theta_r: f64,
    /// The exact `θ̇_r` (eq 27).
    pub theta_r_rate: f64,
    /// `[e₁, e₂, e₃]`.
    pub e: [f64; 3],
}

/// `V = ½(e₁² + e₂² + e₃²) + V_ob` (eq 40), with `θ_r` from `convention`.
pub fn lyapunov(
    pose: &Pose,
    reference: &Reference,
    obstacles: &[Obstacle],
    convention: SignConvention,
) -> f64 {
    let field = Obstacles(obstacles);
    let (e1, e2) = (pose.x - reference.x, pose.y - reference.y);
    let (ex, ey) = match field.gradient(pose.x, pose.y) {
        Ok(g) => (e1 + g[0], e2 + g[1]),
        Err(_) => return f64::INFINITY,
    };
    let (s_theta, _) = convention.signs();
    let theta_r = libm::atan2(s_theta * ey, s_theta * ex);
    let e3 = wrap(pose.theta - theta_r);
    0.5 * (e1 * e1 + e2 * e2 + e3 * e3) + field.value(pose.x, pose.y)
}

impl ClosedLoop {
    /// Evaluate the closed loop at `pose` with `reference` (its velocity is
    /// held).
    ///
    /// # Errors
    ///
    /// [`ControlError::Collision`] inside an avoidance region,
    /// [`ControlError::NonFinite`] if `‖E‖ = 0` or `î` is at 1.
    pub fn flow(
        &self,
        pose: &Pose,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<Flow, ControlError> {
        let field = Obstacles(obstacles);
        let g = field.gradient(pose.x, pose.y)?;
        let hs = field.hessian(pose.x, pose.y)?;
        let (e1, e2) = (pose.x - reference.x, pose.y - reference.y);
        let big_e = [e1 + g[0], e2 + g[1]];
        let rho2 = big_e[0] * big_e[0] + big_e[1] * big_e[1];
        if rho2 == 0.0 {
            return Err(ControlError::NonFinite("E = 0 (Remark 7 singularity)"));
        }
        let rho = libm::sqrt(rho2);
        let (s_theta, s_v) = self.convention.signs();
        let theta_r = libm::atan2(s_theta * big_e[1], s_theta * big_e[0]);
        let e3 = wrap(pose.theta - theta_r);
        let v = s_v * self.gains.k1 * rho * (libm::cos(e3) + self.est_slip.delta * libm::sin(e3));
        let ti = t_inverse(&self.robot, &self.est_slip, 1e-9)
            .map_err(|_| ControlError::NonFinite("slip estimate at 1"))?;
        let wheels_for = |v: f64, w: f64| WheelSpeeds {
            left: ti[(0, 0)] * v + ti[(0, 1)] * w,
            right: ti[(1, 0)] * v + ti[(1, 1)] * w,
        };
        let motion = |omega: f64| {
            pose_rate(
                pose,
                &self.true_slip,
                &body_velocity(&self.robot, &self.true_slip, &wheels_for(v, omega)),
            )
        };
        let rate_of = |r: &wmr_slip::PoseRate| {
            let edot = [
                r.x - reference.xdot + hs[0][0] * r.x + hs[0][1] * r.y,
                r.y - reference.ydot + hs[1][0] * r.x + hs[1][1] * r.y,
            ];
            (big_e[0] * edot[1] - big_e[1] * edot[0]) / rho2
        };
        // ω = −k₂e₃ + θ̇_r + η with θ̇_r from ż(ω): ż depends on ω only when
        // î ≠ i (the wheel mix), so iterate to the fixed point (one pass
        // when î = i).
        let base = -self.gains.k2 * e3 + self.rate_error;
        let mut r = motion(base);
        let mut rate = rate_of(&r);
        let mut omega = base + rate;
        for _ in 0..50 {
            r = motion(omega);
            rate = rate_of(&r);
            let next = base + rate;
            let done = (next - omega).abs() <= 1e-14 * (1.0 + next.abs());
            omega = next;
            if done {
                break;
            }
        }
        let flow = Flow {
            pose_rate: [r.x, r.y, r.theta],
            command: BodyVelocity { v, omega },
            big_e,
            theta_r,
            theta_r_rate: rate,
            e: [e1, e2, e3],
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
        let f = self.flow(pose, reference, obstacles)?;
        let g = Obstacles(obstacles).gradient(pose.x, pose.y)?;
        let [xd, yd, td] = f.pose_rate;
        let [e1, e2, e3] = f.e;
        Ok(e1 * (xd - reference.xdot)
            + e2 * (yd - reference.ydot)
            + e3 * (td - f.theta_r_rate)
            + g[0] * xd
            + g[1] * yd)
    }

    /// The right-hand side of eq 42 (with eq 44 / 46 as special cases):
    /// `−k₁‖E‖²(cos e₃ + δ̂ sin e₃)² − e₁ẋ_r − e₂ẏ_r − |e₃|(k₂|e₃| − ε)`.
    ///
    /// # Errors
    ///
    /// As [`flow`](Self::flow).
    pub fn vdot_bound(
        &self,
        pose: &Pose,
        reference: &Reference,
        obstacles: &[Obstacle],
        eps: f64,
    ) -> Result<f64, ControlError> {
        let f = self.flow(pose, reference, obstacles)?;
        let [e1, e2, e3] = f.e;
        let rho2 = f.big_e[0] * f.big_e[0] + f.big_e[1] * f.big_e[1];
        let c = libm::cos(e3) + self.est_slip.delta * libm::sin(e3);
        Ok(-self.gains.k1 * rho2 * c * c
            - e1 * reference.xdot
            - e2 * reference.ydot
            - e3.abs() * (self.gains.k2 * e3.abs() - eps))
    }
}
