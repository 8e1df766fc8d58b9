//! The control law (eqs 26–34) with its discrete-time implementation.

use avoidance_potential::{Obstacle, Obstacles};
use wmr_slip::{
    BodyVelocity, Integrator, Pose, SlipParams, WheelSpeeds, body_velocity, saturate, t_inverse,
};

use crate::config::{ControlOutput, ControllerConfig, DiscreteBarrier, Law, Reference, ThetaRate};
use crate::equations::{
    ErrorTerms, Feedback, eq26_error, eq26_theta_r, eq27_direction_rate, eq28_big_e_rate, eq31_e3,
    eq33_omega, eq33_v, eq40_lyapunov, kanayama, motion_direction, r23_desired_velocity_at,
    r23_desired_velocity_rate_at, r23_omega_along, r23_theta_r_at, r23_v_along,
};
use crate::error::ControlError;
use wmr_slip::wrap_angle as wrap;

/// The time constant (s) of the low-pass on the rate of the slip offset
/// `atan δ̂` (R29): long enough to keep the estimate's step-to-step noise
/// off the wheels, short against the slip's changes.
pub const SLIP_RATE_TIME: f64 = 0.5;

/// What the configured law asks for at one state (shared by the discrete
/// controller, its guards and the continuous-time [`lyapunov`](crate::lyapunov)
/// module).
pub(crate) struct LawPoint {
    /// The error terms of eq 26.
    pub terms: ErrorTerms,
    /// `θ_r`; `None` where the law is singular (Remark 7: `E = 0` for the
    /// printed law, `w = 0` for the feed-forward law).
    pub theta_r: Option<f64>,
    /// The feed-forward law's `w` (zero for the others).
    pub w: [f64; 2],
    /// `‖w‖` (zero for the other laws).
    pub w_norm: f64,
    /// The Kanayama law's `(v, ω)`, computed with its `θ_r` (zero for the
    /// others).
    pub kanayama_vw: (f64, f64),
    /// The feed-forward law's feedback at `E` (`w` and, for `θ̇_r`, `ẇ`;
    /// zero for the others).
    pub feedback: Feedback,
    /// The feed-forward law's slip offset `atan δ̂` in `θ_r` (zero for the
    /// others), which its rate (R29) differences from step to step.
    pub slip_offset: f64,
    /// The motion direction `d(θ)` at this point, once asked for.
    pub direction: Direction,
}

/// The motion direction `d(θ)` of eq 9 kept for the heading and slip it
/// was first asked at, and given back with the same bits when they are
/// asked again: the law's `v`, its `ω` and the model's `ż` for `θ̇_r` all
/// take it at the same point (one `sincos` instead of three).
#[derive(Default)]
pub(crate) struct Direction(core::cell::Cell<Option<(u64, u64, [f64; 2])>>);

impl Direction {
    /// `d(θ)` with the lateral slip `δ̂`.
    pub(crate) fn of(&self, theta: f64, delta: f64) -> [f64; 2] {
        let key = (theta.to_bits(), delta.to_bits());
        match self.0.get() {
            Some((t, d, dir)) if (t, d) == key => dir,
            _ => {
                let dir = motion_direction(theta, delta);
                self.0.set(Some((key.0, key.1, dir)));
                dir
            }
        }
    }
}

impl ControllerConfig {
    /// Evaluate the law's error terms and `θ_r` at `pose`.
    pub(crate) fn law_point(
        &self,
        pose: &Pose,
        slip: &SlipParams,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<LawPoint, ControlError> {
        let terms = eq26_error(pose, reference, obstacles)?;
        let big_e = terms.big_e;
        let nonsingular = |a: [f64; 2]| libm::hypot(a[0], a[1]) > self.singular_eps;
        let (mut feedback, mut slip_offset, mut w_norm) = (Feedback::default(), 0.0, 0.0);
        let (theta_r, w, kanayama_vw) = match self.law {
            Law::Printed => (
                nonsingular(big_e).then(|| eq26_theta_r(big_e, self.convention)),
                [0.0; 2],
                (0.0, 0.0),
            ),
            Law::FeedForward => {
                feedback = Feedback::at(big_e, self.gains.k1, self.feedback_limit);
                slip_offset = libm::atan(slip.delta);
                let w = r23_desired_velocity_at(reference, big_e, self.gains.k1, &feedback);
                w_norm = libm::hypot(w[0], w[1]);
                (
                    (w_norm > self.singular_eps).then(|| r23_theta_r_at(w, slip_offset)),
                    w,
                    (0.0, 0.0),
                )
            }
            Law::Kanayama => {
                let (theta_r, v, omega) =
                    kanayama(&self.kanayama, pose, slip.delta, reference, big_e);
                (Some(theta_r), [0.0; 2], (v, omega))
            }
        };
        Ok(LawPoint {
            terms,
            theta_r,
            w,
            w_norm,
            kanayama_vw,
            feedback,
            slip_offset,
            direction: Direction::default(),
        })
    }

    /// The law's `v` at a point with heading error `e₃`.
    pub(crate) fn law_v(&self, pose: &Pose, slip: &SlipParams, p: &LawPoint, e3: f64) -> f64 {
        match self.law {
            Law::Printed if p.theta_r.is_none() => 0.0,
            Law::Printed => eq33_v(&self.gains, p.terms.big_e, e3, slip.delta, self.convention),
            Law::FeedForward => r23_v_along(p.w, p.direction.of(pose.theta, slip.delta)),
            Law::Kanayama => p.kanayama_vw.0,
        }
    }

    /// The law's `ω` at a point with heading error `e₃` and `θ̂̇_r`.
    pub(crate) fn law_omega(
        &self,
        pose: &Pose,
        slip: &SlipParams,
        p: &LawPoint,
        e3: f64,
        rate: f64,
    ) -> f64 {
        match self.law {
            Law::Printed if p.theta_r.is_none() => 0.0,
            Law::Printed => eq33_omega(&self.gains, e3, rate),
            Law::FeedForward if p.theta_r.is_none() => eq33_omega(&self.gains, e3, 0.0),
            Law::FeedForward => r23_omega_along(
                &self.gains,
                e3,
                rate,
                p.w_norm,
                p.terms.big_e,
                p.direction.of(pose.theta, slip.delta),
            ),
            Law::Kanayama => p.kanayama_vw.1,
        }
    }

    /// `θ̇_r` by eq 27 given `Ė` (eq 28): exact in continuous time, and the
    /// [`ThetaRate::Model`] estimate when `Ė` comes from the model's `ż`.
    pub(crate) fn law_rate(&self, reference: &Reference, p: &LawPoint, edot: [f64; 2]) -> f64 {
        match self.law {
            Law::Printed => eq27_direction_rate(p.terms.big_e, edot),
            Law::FeedForward => {
                let wdot = r23_desired_velocity_rate_at(
                    reference,
                    p.terms.big_e,
                    edot,
                    self.gains.k1,
                    &p.feedback,
                );
                eq27_direction_rate(p.w, wdot)
            }
            Law::Kanayama => 0.0,
        }
    }

    /// The parking `v = −k (E·d − tol)₊ /‖d‖` along the held heading
    /// ([`Parking`](crate::Parking)), bounded like the law's feedback.
    fn park_v(&self, p: &crate::Parking, pose: &Pose, slip: &SlipParams, big_e: [f64; 2]) -> f64 {
        let (s, c) = libm::sincos(pose.theta);
        let d = [c + slip.delta * s, s - slip.delta * c];
        let norm = libm::hypot(d[0], d[1]);
        let along = (big_e[0] * d[0] + big_e[1] * d[1]) / norm;
        let shrunk = libm::copysign((along.abs() - p.tolerance).max(0.0), along);
        let k = match self.law {
            Law::Kanayama => self.kanayama.kx,
            _ => self.gains.k1,
        };
        let speed = k * shrunk;
        let speed = self.feedback_limit.map_or(speed, |m| speed.clamp(-m, m));
        -speed / norm
    }

    /// The vector whose direction sets `θ_r` (for [`ThetaRate::ErrorDifference`]).
    fn direction_vector(&self, p: &LawPoint) -> [f64; 2] {
        match self.law {
            Law::FeedForward => p.w,
            _ => p.terms.big_e,
        }
    }
}

/// The unified tracking/avoidance controller (eqs 26–34), running the
/// configured [`Law`].
///
/// # Example
///
/// ```
/// use unified_control::{ControllerConfig, Reference, UnifiedController};
/// use wmr_slip::{Pose, SlipParams};
/// let mut c = UnifiedController::new(ControllerConfig::paper())?;
/// let out = c.step(&Pose { x: -2.0, y: -2.0, theta: core::f64::consts::FRAC_PI_4 }, &SlipParams::NONE,
///     &Reference { x: 0.0, y: 0.0, xdot: 2f64.sqrt(), ydot: 2f64.sqrt(), ..Reference::default() }, &[])?;
/// // θ_r points from the robot to the reference, so e₃ = 0 and it drives forward.
/// assert!(out.e[2].abs() < 1e-12 && out.command.v > 0.0);
/// // The repaired default on the reference asks for exactly the reference's speed.
/// let mut d = UnifiedController::new(ControllerConfig::default())?;
/// let out = d.step(&Pose { x: 0.0, y: 0.0, theta: 0.0 }, &SlipParams::NONE,
///     &Reference { xdot: 2.0, ..Reference::default() }, &[])?;
/// assert!((out.command.v - 2.0).abs() < 1e-12 && out.command.omega.abs() < 1e-12);
/// # Ok::<(), unified_control::ControlError>(())
/// ```
///
/// # References
///
/// Cui et al., eqs 26–34; `docs/reproduction.md` R12–R16 and R23.
#[derive(Clone, Debug)]
pub struct UnifiedController {
    config: ControllerConfig,
    /// Unwrapped θ_r of the previous step.
    prev_theta_r: Option<f64>,
    /// The direction vector (E or w) of the previous step.
    prev_dir: Option<[f64; 2]>,
    /// The wheel command of the previous step.
    prev_wheels: Option<WheelSpeeds>,
    /// Whether the robot was parked at the previous step.
    parked: bool,
    /// The slip offset `atan δ̂` of the previous step.
    prev_slip_offset: Option<f64>,
    /// The low-passed rate of `atan δ̂`.
    slip_rate: f64,
}

impl UnifiedController {
    /// A controller with `config`.
    ///
    /// # Errors
    ///
    /// [`ControlError::InvalidConfig`].
    pub fn new(config: ControllerConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config: config.scheduled(),
            prev_theta_r: None,
            prev_dir: None,
            prev_wheels: None,
            parked: false,
            prev_slip_offset: None,
            slip_rate: 0.0,
        })
    }

    /// The configuration it runs ([`ControllerConfig::scheduled`]).
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Forget the θ_r history (e.g. after a reset of the reference).
    pub fn reset(&mut self) {
        self.prev_theta_r = None;
        self.prev_dir = None;
        self.prev_wheels = None;
        self.parked = false;
        self.prev_slip_offset = None;
        self.slip_rate = 0.0;
    }

    /// Whether the robot parks this step ([`Parking`](crate::Parking)).
    fn parks(&self, reference: &Reference, big_e: [f64; 2]) -> bool {
        let Some(p) = self.config.parking else {
            return false;
        };
        let reach = if self.parked { p.release } else { p.radius };
        reference.is_frozen() && libm::hypot(big_e[0], big_e[1]) <= reach
    }

    /// Record the wheel command actually sent when something after the law
    /// (a [`SafetyFilter`](crate::SafetyFilter)) changed it: the rate limit
    /// of the next step starts from it.
    pub fn sent(&mut self, wheels: &WheelSpeeds) {
        self.prev_wheels = Some(*wheels);
    }

    /// One control step from the estimated pose and slip.
    ///
    /// # Errors
    ///
    /// [`ControlError::NonFinite`] for NaN/∞ input,
    /// [`ControlError::Collision`] if the pose is inside an avoidance region.
    /// The controller's history is unchanged on error.
    pub fn step(
        &mut self,
        pose: &Pose,
        slip: &SlipParams,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<ControlOutput, ControlError> {
        check_inputs(pose, slip, reference, obstacles)?;
        let c = &self.config;
        let point = c.law_point(pose, slip, reference, obstacles)?;
        let singular = point.theta_r.is_none();
        let raw = point
            .theta_r
            .unwrap_or_else(|| self.prev_theta_r.map_or(pose.theta, wrap));
        let unwrapped = match self.prev_theta_r {
            Some(p) => p + wrap(raw - p),
            None => raw,
        };
        let theta_r = wrap(unwrapped);
        let e3 = eq31_e3(pose.theta, theta_r);
        let v = c.law_v(pose, slip, &point, e3);
        let dir = c.direction_vector(&point);
        let slip_rate = self.filtered_slip_rate(point.slip_offset);
        let rate = if singular || c.law == Law::Kanayama {
            0.0
        } else {
            let seen = (pose, slip, reference, obstacles);
            self.theta_rate(unwrapped, dir, v, &point, slip_rate, seen)?
        };
        let omega = c.law_omega(pose, slip, &point, e3, rate);
        let parked = self.parks(reference, point.terms.big_e);
        let (v, omega) = match c.parking {
            Some(p) if parked => (c.park_v(&p, pose, slip, point.terms.big_e), 0.0),
            _ => (v, omega),
        };
        let command = BodyVelocity { v, omega };
        let realiser = Realiser::new(c, slip, self.prev_wheels)?;
        let v0 = eq40_lyapunov(point.terms.e, e3, point.terms.v_ob);
        let step = Step {
            c,
            realiser: &realiser,
            pose,
            slip,
            reference,
            obstacles,
            v0,
            direction: point.direction.of(pose.theta, slip.delta),
        };
        let (barrier_scale, omega, realised) = if singular || parked {
            (1.0, omega, None)
        } else {
            step.guard(v, omega, || c.law_omega(pose, slip, &point, e3, 0.0))
        };
        let (wheels, saturated, rate_limited, applied) =
            realised.unwrap_or_else(|| realiser.realise(v * barrier_scale, omega));
        // Commit history.
        self.prev_theta_r = Some(unwrapped);
        self.prev_dir = Some(dir);
        self.prev_wheels = Some(wheels);
        self.parked = parked;
        self.slip_rate = slip_rate;
        self.prev_slip_offset = Some(point.slip_offset);
        Ok(ControlOutput {
            e: [point.terms.e[0], point.terms.e[1], e3],
            big_e: point.terms.big_e,
            theta_r,
            theta_r_rate: rate,
            command,
            applied,
            wheels,
            saturated,
            rate_limited,
            singular,
            barrier_scale,
            region: point.terms.region,
            v_ob: point.terms.v_ob,
            lyapunov: v0,
            parked,
        })
    }

    /// The rate of the feed-forward law's slip offset `atan δ̂` in
    /// `θ_r = ∠w + atan δ̂` (R23), by a backward difference of the
    /// estimate: the part of `θ̇_r` the model's `Ė` does not hold, and the
    /// heading's lag behind a fast-changing slip without it (R29).
    /// `offset` is this step's `atan δ̂` ([`LawPoint::slip_offset`]).
    fn filtered_slip_rate(&self, offset: f64) -> f64 {
        let c = &self.config;
        match (c.law, self.prev_slip_offset) {
            (Law::FeedForward, Some(prev)) => {
                let raw = (offset - prev) / c.ts;
                let a = c.ts / (c.ts + SLIP_RATE_TIME);
                self.slip_rate + a * (raw - self.slip_rate)
            }
            _ => 0.0,
        }
    }

    /// `θ̂̇_r` by the configured [`ThetaRate`], with this step's
    /// [`filtered_slip_rate`](Self::filtered_slip_rate) where the model's
    /// rate uses it, at what the controller sees: the pose, the slip, the
    /// reference and the obstacles.
    fn theta_rate(
        &self,
        unwrapped: f64,
        dir: [f64; 2],
        v: f64,
        point: &LawPoint,
        slip_rate: f64,
        (pose, slip, reference, obstacles): (&Pose, &SlipParams, &Reference, &[Obstacle]),
    ) -> Result<f64, ControlError> {
        let c = &self.config;
        Ok(match (c.theta_rate, self.prev_theta_r, self.prev_dir) {
            (ThetaRate::BackwardDifference, Some(p), _) => (unwrapped - p) / c.ts,
            (ThetaRate::ErrorDifference, _, Some(pd)) => {
                eq27_direction_rate(dir, [(dir[0] - pd[0]) / c.ts, (dir[1] - pd[1]) / c.ts])
            }
            (ThetaRate::Model, _, _) => {
                // Eq 9's `ż = v d(θ)` (`pose_rate`'s bits).
                let d = point.direction.of(pose.theta, slip.delta);
                let hessian = Obstacles(obstacles).hessian(pose.x, pose.y)?;
                let edot = eq28_big_e_rate([v * d[0], v * d[1]], reference, &hessian);
                c.law_rate(reference, point, edot) + slip_rate
            }
            _ => 0.0,
        })
    }
}

/// Reject non-finite inputs and invalid obstacles.
fn check_inputs(
    pose: &Pose,
    slip: &SlipParams,
    reference: &Reference,
    obstacles: &[Obstacle],
) -> Result<(), ControlError> {
    let vals = [
        pose.x,
        pose.y,
        pose.theta,
        slip.i_l,
        slip.i_r,
        slip.delta,
        reference.x,
        reference.y,
        reference.xdot,
        reference.ydot,
        reference.xddot,
        reference.yddot,
    ];
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite("pose, slip or reference"));
    }
    for o in obstacles {
        o.validate()?;
    }
    Ok(())
}

/// A realised command: the wheels, whether they saturated, whether the
/// rate limit acted, and the body velocity they give.
type Realised = (WheelSpeeds, bool, bool, BodyVelocity);

/// How a body command becomes wheel speeds: through `T̂⁻¹` with `î` kept
/// away from 1 (Remark 6), saturated, and within the wheels' rate limit.
struct Realiser<'a> {
    c: &'a ControllerConfig,
    /// `T̂⁻¹` of the guarded slip, row-major.
    ti: [[f64; 2]; 2],
    guarded: SlipParams,
    step_limit: Option<f64>,
    prev_wheels: Option<WheelSpeeds>,
}

impl<'a> Realiser<'a> {
    fn new(
        c: &'a ControllerConfig,
        slip: &SlipParams,
        prev_wheels: Option<WheelSpeeds>,
    ) -> Result<Self, ControlError> {
        let guarded = SlipParams {
            i_l: keep_from_one(slip.i_l, c.slip_margin),
            i_r: keep_from_one(slip.i_r, c.slip_margin),
            delta: slip.delta,
        };
        let ti = t_inverse(&c.robot, &guarded, 0.5 * c.slip_margin)
            .map_err(|_| ControlError::NonFinite("slip estimate"))?;
        Ok(Self {
            c,
            ti: [[ti[(0, 0)], ti[(0, 1)]], [ti[(1, 0)], ti[(1, 1)]]],
            guarded,
            step_limit: c.wheel_accel_limit.map(|a| a * c.ts),
            prev_wheels,
        })
    }

    /// The wheels, whether they saturated, whether the rate limit acted,
    /// and the body velocity they give.
    fn realise(&self, v: f64, w: f64) -> Realised {
        let (c, ti) = (self.c, &self.ti);
        let raw = WheelSpeeds {
            left: ti[0][0] * v + ti[0][1] * w,
            right: ti[1][0] * v + ti[1][1] * w,
        };
        let (mut wheels, sat) = saturate(&raw, &c.limits, c.saturation);
        let mut limited = false;
        if let (Some(d), Some(p)) = (self.step_limit, self.prev_wheels) {
            let clamp = |x: f64, p: f64| (x - p).clamp(-d, d) + p;
            let l = WheelSpeeds {
                left: clamp(wheels.left, p.left),
                right: clamp(wheels.right, p.right),
            };
            limited = l != wheels;
            wheels = l;
        }
        (
            wheels,
            sat,
            limited,
            body_velocity(&c.robot, &self.guarded, &wheels),
        )
    }
}

/// One step's state for the discrete-time guards.
struct Step<'a> {
    c: &'a ControllerConfig,
    realiser: &'a Realiser<'a>,
    pose: &'a Pose,
    slip: &'a SlipParams,
    reference: &'a Reference,
    obstacles: &'a [Obstacle],
    /// `V` now (eq 40).
    v0: f64,
    /// Eq 9's `d(θ)` at the pose's heading and the slip's `δ`.
    direction: [f64; 2],
}

impl Step<'_> {
    /// The realised command `v · scale` with `w` if it keeps the clearance
    /// (barrier) and, with a frozen reference, does not increase `V`
    /// (Lyapunov step guard), on the (saturated) Euler prediction; `None`
    /// if it does not.
    fn admissible(&self, v: f64, scale: f64, w: f64) -> Option<Realised> {
        let realised = self.realiser.realise(v * scale, w);
        self.keeps(&realised.3).then_some(realised)
    }

    /// Whether the body velocity `body` keeps the clearance and `V`
    /// ([`admissible`](Self::admissible)'s test).
    fn keeps(&self, body: &BodyVelocity) -> bool {
        let (c, pose, obstacles) = (self.c, self.pose, self.obstacles);
        // `Integrator::Euler.step` with the guarded slip, whose `δ` is the
        // estimate's (the guard moves only `î`): along the law's `d(θ)`,
        // the same bits without a second `sincos`. The pose, the slip and
        // the step are checked on entry; a non-finite command is refused as
        // that step refuses it.
        if !(body.v.is_finite() && body.omega.is_finite()) {
            return false;
        }
        let next = Integrator::euler_along(pose, self.direction, body, c.ts);
        let keeps_clearance = |b: DiscreteBarrier| {
            obstacles.iter().all(|o| {
                o.segment_distance(pose.x, pose.y, next.x, next.y) - o.l
                    >= (1.0 - b.gamma) * (o.distance(pose.x, pose.y) - o.l)
            })
        };
        if c.barrier.is_some_and(|b| !keeps_clearance(b)) {
            return false;
        }
        let v0 = self.v0;
        !(c.lyapunov_guard && self.reference.is_frozen()) || {
            let vn = crate::lyapunov::lyapunov(&next, self.slip, self.reference, obstacles, c);
            vn <= v0 + 1e-12 * v0.max(1.0)
        }
    }

    /// The largest v-scale in {1, 1/2, ..., 0} that is admissible, the
    /// turn rate (without the `θ̂̇_r` feed-forward, `no_ff`, when turning
    /// alone raised `V`), and the command the test realised for them, if
    /// one did (the same bits [`Realiser::realise`] gives them again).
    fn guard(
        &self,
        v: f64,
        omega: f64,
        no_ff: impl FnOnce() -> f64,
    ) -> (f64, f64, Option<Realised>) {
        let c = self.c;
        let frozen = self.reference.is_frozen();
        let guards_on =
            (c.barrier.is_some() && !self.obstacles.is_empty()) || (c.lyapunov_guard && frozen);
        if !guards_on {
            return (1.0, omega, None);
        }
        let mut sc = 1.0;
        for _ in 0..21 {
            if let Some(r) = self.admissible(v, sc, omega) {
                return (sc, omega, Some(r));
            }
            sc *= 0.5;
        }
        match self.admissible(v, 0.0, omega) {
            Some(r) => (0.0, omega, Some(r)),
            None => (0.0, no_ff(), None),
        }
    }
}

/// `i` moved so that `|1 − i| ≥ margin` (keeping the side of 1 it is on).
fn keep_from_one(i: f64, margin: f64) -> f64 {
    let d = 1.0 - i;
    if d.abs() >= margin {
        i
    } else if d >= 0.0 {
        1.0 - margin
    } else {
        1.0 + margin
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equations::{
        r23_desired_velocity, r23_desired_velocity_rate, r23_omega, r23_theta_r, r23_v,
    };
    use proptest::prelude::*;

    proptest! {
        /// The feed-forward law's point keeps its feedback, slip offset and
        /// motion direction once, and every quantity made from them has the
        /// bits of the public equation it stands for, with and without the
        /// feedback's limit.
        #[test]
        fn shared_terms_have_the_public_equations_bits(
            x in -5.0..5.0f64, y in -5.0..5.0f64, theta in -3.1..3.1f64,
            delta in -0.6..0.6f64, xdot in -2.0..2.0f64, ydot in -2.0..2.0f64,
            edot in prop::array::uniform2(-3.0..3.0f64), e3 in -1.0..1.0f64,
            rate in -2.0..2.0f64, limited in any::<bool>(),
        ) {
            let mut c = ControllerConfig::default();
            prop_assume!(c.law == Law::FeedForward);
            if !limited {
                c.feedback_limit = None;
            }
            let (pose, slip) = (Pose { x, y, theta }, SlipParams { delta, ..SlipParams::NONE });
            let r = Reference { xdot, ydot, xddot: 0.3, yddot: -0.2, ..Reference::default() };
            let p = c.law_point(&pose, &slip, &r, &[]).unwrap();
            let (k1, lim, e) = (c.gains.k1, c.feedback_limit, p.terms.big_e);
            let w = r23_desired_velocity(&r, e, k1, lim);
            prop_assert_eq!(p.w, w);
            prop_assert_eq!(p.w_norm.to_bits(), libm::hypot(w[0], w[1]).to_bits());
            prop_assert_eq!(p.slip_offset.to_bits(), libm::atan(delta).to_bits());
            if let Some(t) = p.theta_r {
                prop_assert_eq!(t.to_bits(), r23_theta_r(w, delta).to_bits());
            }
            let wdot = r23_desired_velocity_rate(&r, e, edot, k1, lim);
            let want = eq27_direction_rate(w, wdot);
            prop_assert_eq!(c.law_rate(&r, &p, edot).to_bits(), want.to_bits());
            prop_assert_eq!(c.law_v(&pose, &slip, &p, e3).to_bits(), r23_v(w, theta, delta).to_bits());
            let omega = r23_omega(&c.gains, e3, rate, w, e, theta, delta);
            prop_assert_eq!(c.law_omega(&pose, &slip, &p, e3, rate).to_bits(), omega.to_bits());
            // Asked at another heading, the direction is that heading's.
            let other = Pose { theta: theta + 0.5, ..pose };
            let v_other = r23_v(w, other.theta, delta);
            prop_assert_eq!(c.law_v(&other, &slip, &p, e3).to_bits(), v_other.to_bits());
        }

        /// The guard's scale is the first of 1, 1/2, …, 2⁻²⁰, 0 whose
        /// realised command keeps the clearance and `V` (its definition),
        /// and the command it hands back has exactly the bits realising that
        /// scale again gives, near an obstacle (the barrier acting or not)
        /// with a frozen or a moving reference.
        #[test]
        fn the_guard_hands_back_the_command_it_tested(
            phi in -3.1..3.1f64, gap in 0.0005..0.05f64, theta in -3.1..3.1f64,
            v in -2.0..2.0f64, omega in -2.0..2.0f64, i in -0.2..0.3f64,
            frozen in any::<bool>(), limited in any::<bool>(),
        ) {
            let mut c = ControllerConfig::default();
            if limited {
                c.wheel_accel_limit = Some(20.0);
            }
            let obstacle = Obstacle::circle(1.0, 0.0, 0.3, 1.0).unwrap();
            let (x, y) = (1.0 + (0.3 + gap) * libm::cos(phi), (0.3 + gap) * libm::sin(phi));
            let (pose, slip) = (Pose { x, y, theta }, SlipParams { i_l: i, i_r: 0.5 * i, delta: 0.05 });
            let xdot = if frozen { 0.0 } else { 0.5 };
            let reference = Reference { x: 2.0, xdot, ..Reference::default() };
            let prev = Some(WheelSpeeds { left: 1.0, right: -1.0 });
            let realiser = Realiser::new(&c, &slip, prev).unwrap();
            let obstacles = [obstacle];
            let v0 = crate::lyapunov::lyapunov(&pose, &slip, &reference, &obstacles, &c);
            let direction = motion_direction(pose.theta, slip.delta);
            let step = Step { c: &c, realiser: &realiser, pose: &pose, slip: &slip,
                reference: &reference, obstacles: &obstacles, v0, direction };
            let (scale, w, realised) = step.guard(v, omega, || 0.25);
            let scales = (0..=20).map(|k| libm::pow(0.5, f64::from(k))).chain([0.0]);
            let first = scales.into_iter().find(|&sc| step.keeps(&realiser.realise(v * sc, omega).3));
            // The guard's Euler prediction along `d(θ)` is the integrator's.
            for sc in [1.0, 0.5, 0.0] {
                let body = realiser.realise(v * sc, omega).3;
                let along = Integrator::euler_along(&pose, direction, &body, c.ts);
                let euler = Integrator::Euler.step(&pose, &realiser.guarded, &body, c.ts).unwrap();
                prop_assert_eq!(
                    [along.x.to_bits(), along.y.to_bits(), along.theta.to_bits()],
                    [euler.x.to_bits(), euler.y.to_bits(), euler.theta.to_bits()]
                );
            }
            match first {
                Some(sc) => {
                    prop_assert_eq!((scale.to_bits(), w.to_bits()), (sc.to_bits(), omega.to_bits()));
                    prop_assert_eq!(realised, Some(realiser.realise(v * sc, omega)));
                }
                None => prop_assert_eq!((scale, w, realised), (0.0, 0.25, None)),
            }
        }
    }
}
