//! The controller's settings and its inputs and outputs: the gains, the
//! law's choice, the sign convention, the guards, the
//! [`ControllerConfig`], the [`Reference`] and the [`ControlOutput`].

use avoidance_potential::Region;
use wmr_slip::{BodyVelocity, Robot, Saturation, WheelLimits, WheelSpeeds};

use crate::error::ControlError;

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
    /// The paper's gains (section 5.1): k₁ = 50, k₂ = 20. At T_s = 0.02 s,
    /// `k₁ T_s = 1` is a dead-beat position loop (R23 in
    /// `docs/reproduction.md`).
    pub const PAPER: Gains = Gains { k1: 50.0, k2: 20.0 };
    /// The gains of the repaired default law ([`Law::FeedForward`]):
    /// k₁ = 10 s⁻¹, k₂ = 5 s⁻¹ (R23).
    pub const REPAIRED: Gains = Gains { k1: 10.0, k2: 5.0 };
}

impl Default for Gains {
    /// [`Gains::REPAIRED`].
    fn default() -> Self {
        Self::REPAIRED
    }
}

/// Gains of the Kanayama et al. (1990) baseline ([`Law::Kanayama`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct KanayamaGains {
    /// Along-track gain k_x (1/s).
    pub kx: f64,
    /// Cross-track gain k_y (1/m²).
    pub ky: f64,
    /// Heading gain k_θ (1/m).
    pub ktheta: f64,
}

impl Default for KanayamaGains {
    /// `k_x = 10`, `k_y = 6.25`, `k_θ = 5`: the along-track gain is the
    /// repaired law's k₁ = 10, and the linearised cross-track error is
    /// critically damped (`k_y = k_θ²/4`) with natural frequency
    /// `v_r √k_y = 5 rad/s` at `v_r = 2 m/s`, the repaired law's k₂ = 5.
    fn default() -> Self {
        Self {
            kx: 10.0,
            ky: 6.25,
            ktheta: 5.0,
        }
    }
}

/// Which tracking law the controller runs. All three share the error
/// `E = e + ∇V_ob` (eq 26), the slip compensation through `T̂⁻¹` (eq 34),
/// the saturation and the discrete guards.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum Law {
    /// Eq 33 as printed (in the stable [`SignConvention`]):
    /// `θ_r` from `E`, `v = k₁‖E‖(cos e₃ + δ̂ sin e₃)`, `ω = −k₂e₃ + θ̂̇_r`.
    /// No feed-forward: a lag `‖e‖ = v_r/k₁` remains (R16).
    Printed,
    /// The repaired law (R23): the reference velocity fed forward,
    /// `w = ż_r − σ(‖E‖) E/‖E‖`, `θ_r = ∠w + atan δ̂`,
    /// `v = w·d(θ)/‖d‖²`, `ω = θ̂̇_r − k₂e₃ − ‖w‖(E·n) sinc e₃`;
    /// `V̇ = ∇V_ob·ż_r − σ‖E‖ − k₂e₃² + e₃η`. Default.
    #[default]
    FeedForward,
    /// The Kanayama et al. (1990) tracking law on the virtual reference
    /// `z_r − ∇V_ob`, with the same slip compensation
    /// ([`equations::kanayama`](crate::equations::kanayama)): a classical
    /// baseline.
    Kanayama,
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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum ThetaRate {
    /// `(θ_r(k) − θ_r(k−1))/T` on the *unwrapped* `θ_r`, so a crossing of
    /// ±π does not produce a 2π/T spike (the first reproduction's choice).
    BackwardDifference,
    /// Eq 28 with `Ê = (E(k) − E(k−1))/T`:
    /// `θ̂̇_r = (E_x Ê_y − Ê_x E_y)/(E_x² + E_y²)` (for the feed-forward
    /// law, the same with `w` in place of `E`).
    ErrorDifference,
    /// Eq 27 evaluated with `Ė` from the model (eq 28 with
    /// `ż = v d(θ)` under the estimated slip, and the potential's Hessian)
    /// rather than from differences of noisy estimates. Default.
    Model,
    /// `θ̂̇_r = 0` (no feed-forward).
    Zero,
}

impl Default for ThetaRate {
    /// [`ThetaRate::Model`].
    fn default() -> Self {
        Self::Model
    }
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

/// The gain schedule's floor on the feedback speed (m/s): `k₁` is lowered
/// so that `v̄ = r a_max / k₁` is at least this (R29, measured: 0.25 m/s
/// closes the start's 2.8 m too slowly).
pub const SCHEDULE_MIN_FEEDBACK: f64 = 0.5;
/// The gain schedule's tolerance (R29, measured): a drive whose
/// `r a_max` is at least `k₁ v̄` over this keeps the gains (the realistic
/// 100 rad/s² gives 12.5 m/s² against the default's 15: within it).
pub const SCHEDULE_ACCEL_SHARE: f64 = 1.2;
/// [`ControllerConfig::drive_speed`]'s `r a_max` times this (s; R29).
pub const DRIVE_SPEED_TIME: f64 = 0.4;
/// [`ControllerConfig::drive_speed`]'s this over τ (m; R29).
pub const DRIVE_SPEED_LENGTH: f64 = 0.1;

/// Everything the controller needs that does not change from step to step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ControllerConfig {
    /// The tracking law.
    pub law: Law,
    /// Gains k₁, k₂ of the printed and the feed-forward law.
    pub gains: Gains,
    /// The feed-forward law's bound `v̄` on the feedback speed
    /// (`σ = v̄ tanh(k₁‖E‖/v̄)`, R23); `None`: `σ = k₁‖E‖`.
    pub feedback_limit: Option<f64>,
    /// Gains of the Kanayama baseline.
    pub kanayama: KanayamaGains,
    /// Geometry.
    pub robot: Robot,
    /// Wheel-speed limits `ω_max`.
    pub limits: WheelLimits,
    /// The motors' acceleration limit (rad/s² per wheel), if the controller
    /// should respect it: each wheel command then moves by at most
    /// `a_max T_s` per step, after saturation, and the guards predict with
    /// the limited command. `None` (default): no limit.
    pub wheel_accel_limit: Option<f64>,
    /// The motors' lag τ (s) as the controller knows it (0: none): the
    /// safety filter predicts with it, and [`schedule`](Self::schedule)
    /// slows the feed-forward law's position loop to it.
    pub wheel_time_constant: f64,
    /// Schedule the feed-forward law's gains to the drive
    /// ([`scheduled`](Self::scheduled)); default on.
    pub schedule: bool,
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
    /// Stop at a standing reference once within reach ([`Parking`]);
    /// `None`: track the goal's direction to the last millimetre (θ_r is
    /// then noise, and the wheels chatter).
    pub parking: Option<Parking>,
}

/// The point stabiliser at a standing reference (`ż_r = 0`): within
/// `radius` of the goal (`‖E‖`) the robot stops turning and closes the
/// along-track error alone, `v = −k (E·d − tol)₊ /‖d‖` with a soft dead band
/// `tolerance`, until `‖E‖ > release` (hysteresis). `θ_r = ∠w` is the
/// direction of a vector that goes to zero at the goal, so near it θ_r is
/// the estimate's noise and the heading loop chatters; freezing the heading
/// is how point stabilisers and navigation stacks stop (e.g. ROS
/// navigation's `xy_goal_tolerance`, Siegwart & Nourbakhsh's
/// goal-tolerance discussion). R29.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Parking {
    /// `‖E‖` within which the heading is held (m).
    pub radius: f64,
    /// `‖E‖` at which a parked robot tracks again (m), ≥ `radius`.
    pub release: f64,
    /// The along-track error left uncorrected (m): the soft dead band that
    /// keeps the estimate's noise off the wheels.
    pub tolerance: f64,
}

impl Parking {
    /// 5 cm to hold the heading, 10 cm to track again, a 5 mm dead band.
    pub const DEFAULT: Parking = Parking {
        radius: 0.05,
        release: 0.1,
        tolerance: 0.005,
    };
}

impl Default for ControllerConfig {
    /// The repaired controller, the single place of every default:
    /// [`Law::FeedForward`] with [`Gains::REPAIRED`], feedback bounded by
    /// `v̄ = 1.5 m/s`, [`ThetaRate::Model`], the paper's geometry (r = 0.125,
    /// b = 0.5) and T_s = 0.02 s, `ω_max = 40 rad/s` per wheel with
    /// scale-both saturation, the forward sign convention, `‖·‖ < 1e-9`
    /// singular, slip margin 0.05, barrier γ = 0.5, Lyapunov step guard on,
    /// [`Parking::DEFAULT`].
    fn default() -> Self {
        Self {
            law: Law::FeedForward,
            gains: Gains::REPAIRED,
            feedback_limit: Some(1.5),
            kanayama: KanayamaGains::default(),
            robot: Robot::PAPER,
            limits: WheelLimits {
                left: 40.0,
                right: 40.0,
            },
            wheel_accel_limit: None,
            wheel_time_constant: 0.0,
            schedule: true,
            saturation: Saturation::ScaleBoth,
            ts: 0.02,
            convention: SignConvention::Forward,
            theta_rate: ThetaRate::Model,
            singular_eps: 1e-9,
            slip_margin: 0.05,
            barrier: Some(DiscreteBarrier { gamma: 0.5 }),
            lyapunov_guard: true,
            parking: Some(Parking::DEFAULT),
        }
    }
}

impl ControllerConfig {
    /// The paper's controller as the first reproduction ran it: the printed
    /// law ([`Law::Printed`], eq 33 in the stable sign convention) with the
    /// paper's gains (k₁ = 50, k₂ = 20), a backward-difference `θ̇_r`, and
    /// otherwise the [`Default`] settings (guards on).
    pub fn paper() -> Self {
        Self {
            law: Law::Printed,
            gains: Gains::PAPER,
            feedback_limit: None,
            theta_rate: ThetaRate::BackwardDifference,
            ..Self::default()
        }
    }

    /// The configuration the controller runs: for the feed-forward law with
    /// [`schedule`](Self::schedule) on, the position loop slowed to the
    /// drive the controller knows (R29):
    ///
    /// - `k₁ ≤ 1/(2τ)`: the position loop's time constant is at least twice
    ///   the motors' lag;
    /// - where the feedback's acceleration demand `k₁ v̄` (its speed changes
    ///   at up to `k₁` times itself) exceeds [`SCHEDULE_ACCEL_SHARE`] times
    ///   what the wheels give at their limit, `r a_max`: `v̄ = r a_max / k₁`,
    ///   with `k₁` lowered first so that `v̄` stays at least
    ///   [`SCHEDULE_MIN_FEEDBACK`].
    ///
    /// Without a lag or a limit the gains are unchanged, so the ideal
    /// actuator runs the repaired law as before.
    ///
    /// # Example
    ///
    /// ```
    /// use unified_control::ControllerConfig;
    /// let c = ControllerConfig { wheel_accel_limit: Some(40.0), wheel_time_constant: 0.05,
    ///     ..ControllerConfig::default() };
    /// let s = c.scheduled();
    /// // 0.125 m · 40 rad/s² / 10 s⁻¹ = 0.5 m/s; k₁ = 10 ≤ 1/(2 · 0.05).
    /// assert_eq!((s.gains.k1, s.feedback_limit), (10.0, Some(0.5)));
    /// // The realistic 100 rad/s² keeps the default gains.
    /// let r = ControllerConfig { wheel_accel_limit: Some(100.0), ..c }.scheduled();
    /// assert_eq!((r.gains.k1, r.feedback_limit), (10.0, Some(1.5)));
    /// assert_eq!(ControllerConfig::default().scheduled(), ControllerConfig::default());
    /// ```
    ///
    /// # References
    ///
    /// `docs/reproduction.md` R24 and R29.
    pub fn scheduled(&self) -> ControllerConfig {
        if !(self.schedule && self.law == Law::FeedForward) {
            return *self;
        }
        let mut c = *self;
        if self.wheel_time_constant > 0.0 {
            c.gains.k1 = c.gains.k1.min(0.5 / self.wheel_time_constant);
        }
        if let (Some(a), Some(v)) = (self.wheel_accel_limit, c.feedback_limit) {
            let drive = self.robot.r * a;
            if c.gains.k1 * v > SCHEDULE_ACCEL_SHARE * drive {
                c.gains.k1 = c.gains.k1.min(drive / SCHEDULE_MIN_FEEDBACK);
                c.feedback_limit = Some(v.min(drive / c.gains.k1));
            }
        }
        c
    }

    /// The speed (m/s) of a reference this drive can follow, obstacles and
    /// detours included: `min(r a_max · 0.4 s, 0.1 m / τ)` (∞ for the ideal
    /// drive). The two constants are measured (R29): the repaired law
    /// follows the paper's 2 m/s references on drives with 40 rad/s² and
    /// 50 ms, and loses them on 20 rad/s² or 100 ms.
    ///
    /// # Example
    ///
    /// ```
    /// use unified_control::ControllerConfig;
    /// let weak = ControllerConfig { wheel_accel_limit: Some(20.0), wheel_time_constant: 0.1,
    ///     ..ControllerConfig::default() };
    /// assert!((weak.drive_speed() - 1.0).abs() < 1e-12);
    /// assert_eq!(ControllerConfig::default().drive_speed(), f64::INFINITY);
    /// ```
    pub fn drive_speed(&self) -> f64 {
        let accel = self
            .wheel_accel_limit
            .map_or(f64::INFINITY, |a| self.robot.r * a * DRIVE_SPEED_TIME);
        let lag = if self.wheel_time_constant > 0.0 {
            DRIVE_SPEED_LENGTH / self.wheel_time_constant
        } else {
            f64::INFINITY
        };
        accel.min(lag)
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
        if let Some(a) = self.wheel_accel_limit
            && !pos(a)
        {
            return Err(ControlError::InvalidConfig("wheel_accel_limit must be > 0"));
        }
        if !(self.wheel_time_constant.is_finite() && self.wheel_time_constant >= 0.0) {
            return Err(ControlError::InvalidConfig(
                "wheel_time_constant must be finite and >= 0",
            ));
        }
        if let Some(v) = self.feedback_limit
            && !pos(v)
        {
            return Err(ControlError::InvalidConfig("feedback_limit must be > 0"));
        }
        let k = self.kanayama;
        if !(pos(k.kx) && pos(k.ky) && pos(k.ktheta)) {
            return Err(ControlError::InvalidConfig(
                "kanayama gains kx, ky, ktheta must be > 0",
            ));
        }
        if let Some(p) = self.parking
            && !(pos(p.radius)
                && p.release.is_finite()
                && p.release >= p.radius
                && p.tolerance.is_finite()
                && p.tolerance >= 0.0)
        {
            return Err(ControlError::InvalidConfig(
                "parking radius must be > 0, release >= radius and tolerance >= 0",
            ));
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
#[cfg_attr(feature = "serde", serde(default))]
pub struct Reference {
    /// x_r.
    pub x: f64,
    /// y_r.
    pub y: f64,
    /// ẋ_r.
    pub xdot: f64,
    /// ẏ_r.
    pub ydot: f64,
    /// ẍ_r (the feed-forward law's `θ̇_r` and Kanayama's `ω_r` use it).
    pub xddot: f64,
    /// ÿ_r.
    pub yddot: f64,
}

impl Reference {
    /// Whether the reference stands still (`ż_r = 0`, Assumption 4).
    pub fn is_frozen(&self) -> bool {
        self.xdot == 0.0 && self.ydot == 0.0
    }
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
    /// Whether a wheel was limited by `ω_max`.
    pub saturated: bool,
    /// Whether a wheel command was limited by `wheel_accel_limit`.
    pub rate_limited: bool,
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
    /// Whether the robot is parking at a standing reference ([`Parking`]):
    /// the heading is held and only the along-track error is closed.
    pub parked: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kanayama_defaults_are_critically_damped_at_the_repaired_laws_gains() {
        let g = KanayamaGains::default();
        // k_y = k_θ²/4: the linearised cross-track error's two poles meet.
        approx::assert_abs_diff_eq!(g.ky, g.ktheta * g.ktheta / 4.0, epsilon = 1e-15);
        approx::assert_abs_diff_eq!(g.ky, 6.25, epsilon = 1e-15);
        // Natural frequency v_r √k_y at v_r = 2 m/s: the repaired law's k₂ = 5.
        approx::assert_abs_diff_eq!(2.0 * g.ky.sqrt(), 5.0, epsilon = 1e-15);
    }
}
