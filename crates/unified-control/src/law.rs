//! The control law (eqs 26–34) with its discrete-time implementation.

use avoidance_potential::{Obstacle, Obstacles, Region};
use wmr_slip::{
    BodyVelocity, Pose, Robot, Saturation, SlipParams, WheelLimits, WheelSpeeds, body_velocity,
    saturate, t_inverse,
};

use crate::error::ControlError;
use crate::wrap;

/// Controller gains `k₁`, `k₂` of eq 33 (the paper: 50 and 20).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Gains {
    /// Position gain k₁ > 0.
    pub k1: f64,
    /// Heading gain k₂ > 0.
    pub k2: f64,
}

impl Gains {
    /// The paper's gains (section 5.1): k₁ = 50, k₂ = 20.
    pub const PAPER: Gains = Gains { k1: 50.0, k2: 20.0 };
}

/// The sign convention that links `θ_r` (eq 26 text / eq 37) and `v`
/// (eq 33). The paper prints `θ_r = atan2(−E_y, −E_x)` (section 4.2.1,
/// Theorem 1) with `v = −k₁‖E‖(cos e₃ + δ̂ sin e₃)` (eq 33), but eq 37 uses
/// `sin θ_r = E_y/‖E‖`, `cos θ_r = E_x/‖E‖`, i.e. `atan2(E_y, E_x)`.
/// Deriving `V̇` (eq 41) shows `E·ż = v ‖E‖ s (cos e₃ + δ sin e₃)` with
/// `s = −1` for `atan2(−E_y, −E_x)` and `s = +1` for `atan2(E_y, E_x)`, so the
/// sign of `v` must be `−s` for `V̇ ≤ 0`. See `docs/reproduction.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum SignConvention {
    /// `θ_r = atan2(−E_y, −E_x)`, `v = +k₁‖E‖(cos e₃ + δ̂ sin e₃)`: the robot
    /// faces and drives *forward* towards decreasing E. Stable. Default.
    #[default]
    Forward,
    /// `θ_r = atan2(E_y, E_x)` (eq 37), `v = −k₁‖E‖(cos e₃ + δ̂ sin e₃)`
    /// (eq 33): stable, but the robot faces away from its goal and reverses.
    Reverse,
    /// `θ_r = atan2(−E_y, −E_x)` with `v = −k₁‖E‖(…)`, exactly as printed:
    /// `V̇ = +k₁‖E‖²(cos e₃ + δ sin e₃)² − …`, the robot drives away. For
    /// documenting the typo only.
    PaperLiteral,
}

impl SignConvention {
    /// `(s_θ, s_v)`: `θ_r = atan2(s_θ E_y, s_θ E_x)`, `v = s_v k₁ ‖E‖ (…)`.
    pub fn signs(self) -> (f64, f64) {
        match self {
            SignConvention::Forward => (-1.0, 1.0),
            SignConvention::Reverse => (1.0, -1.0),
            SignConvention::PaperLiteral => (-1.0, -1.0),
        }
    }
}

/// How the reference heading rate `θ̇_r` is estimated online.
///
/// Eq 29 as printed, `Ê = (E(t+T) − E(t))/T`, is a *forward* difference and
/// needs the future; both variants here are causal backward differences.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum ThetaRate {
    /// `(θ_r(k) − θ_r(k−1))/T` on the *unwrapped* `θ_r`, so a crossing of
    /// ±π does not produce a 2π/T spike. Default.
    #[default]
    BackwardDifference,
    /// Eq 28 with `Ê = (E(k) − E(k−1))/T`:
    /// `θ̂̇_r = (E_x Ê_y − Ê_x E_y)/(E_x² + E_y²)`.
    ErrorDifference,
    /// `θ̂̇_r = 0` (no feed-forward).
    Zero,
}

/// A discrete-time safety guard against "tunnelling" through the avoidance
/// radius: the commanded `v` is scaled down until the Euler prediction of
/// the next position (with the estimated slip) keeps the clearance
/// `h = d − l` of every obstacle at least `(1 − γ) h` (a discrete barrier
/// condition; `h(k) ≥ (1 − γ)^k h(0) > 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct DiscreteBarrier {
    /// Largest fraction of the clearance one step may consume, in (0, 1).
    pub gamma: f64,
}

/// Everything the controller needs that does not change from step to step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ControllerConfig {
    /// Gains.
    pub gains: Gains,
    /// Geometry.
    pub robot: Robot,
    /// Wheel-speed limits `ω_max`.
    pub limits: WheelLimits,
    /// Saturation policy.
    pub saturation: Saturation,
    /// Sampling period T_s (the paper: 0.02 s).
    pub ts: f64,
    /// Sign convention (default: the stable forward one).
    pub convention: SignConvention,
    /// `θ̇_r` estimator.
    pub theta_rate: ThetaRate,
    /// Below this `‖E‖` the zero controller of Remark 7 applies.
    pub singular_eps: f64,
    /// `|1 − î|` is kept at least this large in `T̂⁻¹` (Remark 6: the wheel
    /// speed then saturates instead of going to infinity).
    pub slip_margin: f64,
    /// Optional discrete-time barrier.
    pub barrier: Option<DiscreteBarrier>,
    /// With a frozen reference (`ẋ_r = ẏ_r = 0`), scale `v` back until the
    /// Euler prediction (estimated slip, after saturation) does not increase
    /// `V` — the discrete counterpart of eq 46, which the continuous law
    /// alone does not give at `k₁ T_s = 1`.
    pub lyapunov_guard: bool,
}

impl ControllerConfig {
    /// The paper's controller (k₁ = 50, k₂ = 20, r = 0.125, b = 0.5,
    /// T_s = 0.02) with this crate's defaults for what the paper leaves open
    /// (`ω_max = 40 rad/s` per wheel, scale-both saturation, the forward sign
    /// convention, backward-difference `θ̇_r`, `‖E‖ < 1e-9` singular, slip
    /// margin 0.05, barrier γ = 0.5, Lyapunov step guard on).
    pub fn paper() -> Self {
        Self {
            gains: Gains::PAPER,
            robot: Robot::PAPER,
            limits: WheelLimits {
                left: 40.0,
                right: 40.0,
            },
            saturation: Saturation::ScaleBoth,
            ts: 0.02,
            convention: SignConvention::Forward,
            theta_rate: ThetaRate::BackwardDifference,
            singular_eps: 1e-9,
            slip_margin: 0.05,
            barrier: Some(DiscreteBarrier { gamma: 0.5 }),
            lyapunov_guard: true,
        }
    }

    /// Check every parameter.
    ///
    /// # Errors
    ///
    /// [`ControlError::InvalidConfig`] naming the parameter.
    pub fn validate(&self) -> Result<(), ControlError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.gains.k1) {
            return Err(ControlError::InvalidConfig("gain k1 must be > 0"));
        }
        if !pos(self.gains.k2) {
            return Err(ControlError::InvalidConfig("gain k2 must be > 0"));
        }
        if !pos(self.ts) {
            return Err(ControlError::InvalidConfig(
                "sampling period ts must be > 0",
            ));
        }
        self.robot
            .validate()
            .map_err(|_| ControlError::InvalidConfig("robot r and b must be > 0"))?;
        self.limits
            .validate()
            .map_err(|_| ControlError::InvalidConfig("wheel limits omega_max must be > 0"))?;
        if !(self.singular_eps.is_finite() && self.singular_eps >= 0.0) {
            return Err(ControlError::InvalidConfig("singular_eps must be >= 0"));
        }
        if !(self.slip_margin.is_finite() && self.slip_margin > 0.0 && self.slip_margin < 1.0) {
            return Err(ControlError::InvalidConfig("slip_margin must be in (0, 1)"));
        }
        if let Some(b) = self.barrier
            && !(b.gamma > 0.0 && b.gamma < 1.0)
        {
            return Err(ControlError::InvalidConfig(
                "barrier gamma must be in (0, 1)",
            ));
        }
        Ok(())
    }
}

/// The reference the law sees at one step: position and velocity
/// (`ẋ_r = ẏ_r = 0` while frozen, Assumption 4).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Reference {
    /// x_r.
    pub x: f64,
    /// y_r.
    pub y: f64,
    /// ẋ_r.
    pub xdot: f64,
    /// ẏ_r.
    pub ydot: f64,
}

/// One step of the controller: every intermediate quantity, for logging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// Tracking errors `[e₁, e₂, e₃]` (e₃ wrapped).
    pub e: [f64; 3],
    /// `E = [E_x, E_y]` (eq 26).
    pub big_e: [f64; 2],
    /// `θ_r` (wrapped into [−π, π)).
    pub theta_r: f64,
    /// The estimate `θ̂̇_r`.
    pub theta_r_rate: f64,
    /// Commanded `[v, ω]` before saturation (eq 33).
    pub command: BodyVelocity,
    /// `[v, ω]` the saturated wheels realise under the *estimated* slip.
    pub applied: BodyVelocity,
    /// Wheel speeds after saturation (eq 34).
    pub wheels: WheelSpeeds,
    /// Whether a wheel was limited.
    pub saturated: bool,
    /// Whether the Remark 7 zero controller was used (`‖E‖` below threshold).
    pub singular: bool,
    /// The factor the discrete barrier applied to `v` (1 when inactive).
    pub barrier_scale: f64,
    /// The region of the (estimated) robot position.
    pub region: Region,
    /// `V_ob` at the robot (eq 21).
    pub v_ob: f64,
    /// `V = ½(e₁² + e₂² + e₃²) + V_ob` (eq 40).
    pub lyapunov: f64,
}

/// The unified tracking/avoidance controller (eqs 26–34).
///
/// # Example
///
/// ```
/// use unified_control::{ControllerConfig, Reference, UnifiedController};
/// use wmr_slip::{Pose, SlipParams};
/// let mut c = UnifiedController::new(ControllerConfig::paper())?;
/// let out = c.step(&Pose { x: -2.0, y: -2.0, theta: core::f64::consts::FRAC_PI_4 }, &SlipParams::NONE,
///     &Reference { x: 0.0, y: 0.0, xdot: 2f64.sqrt(), ydot: 2f64.sqrt() }, &[])?;
/// // θ_r points from the robot to the reference, so e₃ = 0 and it drives forward.
/// assert!(out.e[2].abs() < 1e-12 && out.command.v > 0.0);
/// # Ok::<(), unified_control::ControlError>(())
/// ```
#[derive(Clone, Debug)]
pub struct UnifiedController {
    config: ControllerConfig,
    /// Unwrapped θ_r of the previous step.
    prev_theta_r: Option<f64>,
    /// E of the previous step.
    prev_e: Option<[f64; 2]>,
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
            config,
            prev_theta_r: None,
            prev_e: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Forget the θ_r history (e.g. after a reset of the reference).
    pub fn reset(&mut self) {
        self.prev_theta_r = None;
        self.prev_e = None;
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
        ];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(ControlError::NonFinite("pose, slip or reference"));
        }
        for o in obstacles {
            o.validate()?;
        }
        let c = &self.config;
        let field = Obstacles(obstacles);
        let grad = field.gradient(pose.x, pose.y).map_err(ControlError::from)?;
        let region = field.region(pose.x, pose.y);
        let v_ob = field.value(pose.x, pose.y);
        let e1 = pose.x - reference.x;
        let e2 = pose.y - reference.y;
        let big_e = [e1 + grad[0], e2 + grad[1]];
        let rho = libm::sqrt(big_e[0] * big_e[0] + big_e[1] * big_e[1]);
        let (s_theta, s_v) = c.convention.signs();
        let singular = rho <= c.singular_eps;
        let raw = if singular {
            self.prev_theta_r.map_or(pose.theta, wrap)
        } else {
            libm::atan2(s_theta * big_e[1], s_theta * big_e[0])
        };
        let unwrapped = match self.prev_theta_r {
            Some(p) => p + wrap(raw - p),
            None => raw,
        };
        let rate = if singular {
            0.0
        } else {
            match (c.theta_rate, self.prev_theta_r, self.prev_e) {
                (ThetaRate::BackwardDifference, Some(p), _) => (unwrapped - p) / c.ts,
                (ThetaRate::ErrorDifference, _, Some(pe)) => {
                    let dex = (big_e[0] - pe[0]) / c.ts;
                    let dey = (big_e[1] - pe[1]) / c.ts;
                    (big_e[0] * dey - dex * big_e[1]) / (rho * rho)
                }
                _ => 0.0,
            }
        };
        let theta_r = wrap(unwrapped);
        let e3 = wrap(pose.theta - theta_r);
        let (mut v, omega) = if singular {
            (0.0, 0.0)
        } else {
            (
                s_v * c.gains.k1 * rho * (libm::cos(e3) + slip.delta * libm::sin(e3)),
                -c.gains.k2 * e3 + rate,
            )
        };
        let command = BodyVelocity { v, omega };
        // Wheel speeds through T̂⁻¹ with î kept away from 1 (Remark 6).
        let guarded = SlipParams {
            i_l: keep_from_one(slip.i_l, c.slip_margin),
            i_r: keep_from_one(slip.i_r, c.slip_margin),
            delta: slip.delta,
        };
        let ti = t_inverse(&c.robot, &guarded, 0.5 * c.slip_margin)
            .map_err(|_| ControlError::NonFinite("slip estimate"))?;
        let realise = |v: f64, w: f64| {
            let raw = WheelSpeeds {
                left: ti[(0, 0)] * v + ti[(0, 1)] * w,
                right: ti[(1, 0)] * v + ti[(1, 1)] * w,
            };
            let (wheels, sat) = saturate(&raw, &c.limits, c.saturation);
            (wheels, sat, body_velocity(&c.robot, &guarded, &wheels))
        };
        let v0 = 0.5 * (e1 * e1 + e2 * e2 + e3 * e3) + v_ob;
        let frozen = reference.xdot == 0.0 && reference.ydot == 0.0;
        // Discrete-time guards: the largest v-scale in {1, 1/2, ..., 0} whose
        // (saturated) Euler prediction keeps the clearance (barrier) and, with
        // a frozen reference, does not increase V (Lyapunov step guard).
        let admissible = |scale: f64, w: f64| {
            let (_, _, body) = realise(v * scale, w);
            let next = euler(pose, &guarded, &body, c.ts);
            let keeps_clearance = |b: DiscreteBarrier| {
                obstacles.iter().all(|o| {
                    segment_clearance(o, pose, &next)
                        >= (1.0 - b.gamma) * (o.distance(pose.x, pose.y) - o.l)
                })
            };
            if c.barrier.is_some_and(|b| !keeps_clearance(b)) {
                return false;
            }
            !(c.lyapunov_guard && frozen) || {
                let vn = crate::lyapunov::lyapunov(&next, reference, obstacles, c.convention);
                vn <= v0 + 1e-12 * v0.max(1.0)
            }
        };
        let mut barrier_scale = 1.0;
        let mut omega = omega;
        let guards_on =
            (c.barrier.is_some() && !obstacles.is_empty()) || (c.lyapunov_guard && frozen);
        if guards_on && !singular && !admissible(1.0, omega) {
            barrier_scale = 0.0;
            let mut sc = 0.5;
            for _ in 0..20 {
                if admissible(sc, omega) {
                    barrier_scale = sc;
                    break;
                }
                sc *= 0.5;
            }
            if barrier_scale == 0.0 && !admissible(0.0, omega) {
                // Turning alone raised V: drop the θ̂̇_r feed-forward.
                omega = -c.gains.k2 * e3;
            }
        }
        v *= barrier_scale;
        let (wheels, saturated, applied) = realise(v, omega);
        let lyapunov = v0;
        // Commit history.
        self.prev_theta_r = Some(unwrapped);
        self.prev_e = Some(big_e);
        Ok(ControlOutput {
            e: [e1, e2, e3],
            big_e,
            theta_r,
            theta_r_rate: rate,
            command,
            applied,
            wheels,
            saturated,
            singular,
            barrier_scale,
            region,
            v_ob,
            lyapunov,
        })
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

/// One explicit-Euler step of eq 9 (the controller's prediction).
fn euler(pose: &Pose, slip: &SlipParams, body: &BodyVelocity, ts: f64) -> Pose {
    let (s, c) = (libm::sin(pose.theta), libm::cos(pose.theta));
    Pose {
        x: pose.x + ts * body.v * (c + slip.delta * s),
        y: pose.y + ts * body.v * (s - slip.delta * c),
        theta: pose.theta + ts * body.omega,
    }
}

/// The smallest clearance `d − l` along the straight segment from `a` to
/// `b` (closed form: `d²` is quadratic along the segment in the scaled
/// coordinates), so a step cannot jump across the obstacle unseen.
fn segment_clearance(o: &Obstacle, a: &Pose, b: &Pose) -> f64 {
    let (ax, ay) = ((a.x - o.x) / o.alpha_c, (a.y - o.y) / o.beta_c);
    let (bx, by) = ((b.x - a.x) / o.alpha_c, (b.y - a.y) / o.beta_c);
    let bb = bx * bx + by * by;
    let t = if bb > 0.0 {
        (-(ax * bx + ay * by) / bb).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (px, py) = (ax + t * bx, ay + t * by);
    libm::sqrt(px * px + py * py) - o.l
}
