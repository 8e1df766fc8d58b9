//! A safety filter behind any law (R29): the wheel command closest to the
//! law's that keeps the robot able to stop outside every avoidance region,
//! given the drive's lag and acceleration limit, `ω_max`, `T_s`, and the
//! estimate's uncertainty.
//!
//! # The safe set, in discrete time
//!
//! Let `W = max(|ω_L|, |ω_R|)` be the wheels' actual speed and
//! `b(W) = max(W e^{−T/τ}, W − a T)` the speed one step after a zero
//! command (the drive's lag, then its acceleration limit `a`; `b` is what
//! [`Actuator::step`] does to each wheel). The robot's speed is at most
//! `κ r W` (`κ = max |1 − i| · √(1 + δ²)` over the slip's uncertainty,
//! eq 9), so one step moves it at most `κ r T W'`, `W'` the speed it ends the
//! step with. Braking from `W` covers at most `D(W) = κ r T S(b(W))` with
//! `S(W) = W + S(b(W))`, in closed form (arithmetic while the limit acts,
//! geometric after). With `h` the least clearance `d − l` in metres,
//! less `n σ` of the position estimate and a margin `m`, the safe set is
//! `h ≥ D(W)`, and a command is admissible when the speed `W'` it gives
//! satisfies `κ r T S(W') ≤ h`. Braking is admissible from every safe
//! state, and an admissible command ends in a safe state (the travel is at
//! most `κ r T W'`, and `S(W') − W' = S(b(W'))`), so the set is invariant
//! and a feasible command always exists.
//!
//! The admissible commands are a box in `(ω_L, ω_R)`, each wheel's command
//! bounded so that its speed stays within `W*`, the largest admissible `W'`.
//! The filtered command is the law's command clamped to that box: the
//! closest admissible command in every norm.

use avoidance_potential::Obstacle;
use wmr_slip::{Actuator, Pose, SlipParams, WheelSpeeds};

use crate::config::Reference;
use crate::error::ControlError;
use crate::law::UnifiedController;

/// The rounding allowance of the safe set (m): the set is
/// `h + SLACK ≥ D(W)`, so that a state on its boundary stays in it although
/// the travel and the braking distance are rounded apart.
const SLACK: f64 = 1e-9;

/// The settings of the [`SafetyFilter`] that are not the drive's.
///
/// # Example
///
/// ```
/// let s = unified_control::SafetyMargins::default();
/// assert_eq!((s.margin, s.sigmas), (0.05, 3.0));
/// ```
///
/// # References
///
/// `docs/reproduction.md` R29.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct SafetyMargins {
    /// Clearance kept beyond the braking distance (m): it absorbs what the
    /// model does not see, such as the estimate's jump at a measurement.
    pub margin: f64,
    /// The position and slip are uncertain by this many standard deviations
    /// of the estimate.
    pub sigmas: f64,
}

impl Default for SafetyMargins {
    /// 5 cm and 3 σ: the single place of both defaults.
    fn default() -> Self {
        Self {
            margin: 0.05,
            sigmas: 3.0,
        }
    }
}

/// What the filter knows of the robot at one step.
///
/// # Example
///
/// ```
/// use unified_control::Belief;
/// use wmr_slip::{SlipParams, WheelSpeeds};
/// let b = Belief::new(0.0, 0.0, WheelSpeeds::default(), [0.0; 2], &SlipParams::NONE, [0.0; 3], 3.0);
/// assert_eq!(b.speed_factor, 1.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Belief {
    /// Estimated x (m).
    pub x: f64,
    /// Estimated y (m).
    pub y: f64,
    /// The wheels' actual speeds now (measured, or the drive model's
    /// prediction from the commands).
    pub wheels: WheelSpeeds,
    /// How far the true position may be from the estimate (m).
    pub position_bound: f64,
    /// `κ`: the robot moves at most `κ r max|ω|` (eq 9 over the slip's
    /// uncertainty).
    pub speed_factor: f64,
}

impl Belief {
    /// The belief from an estimate: `position_sd` the standard deviations
    /// of x and y, `slip_sd` those of `(i_L, i_R, δ)`, each taken `sigmas`
    /// times.
    pub fn new(
        x: f64,
        y: f64,
        wheels: WheelSpeeds,
        position_sd: [f64; 2],
        slip: &SlipParams,
        slip_sd: [f64; 3],
        sigmas: f64,
    ) -> Self {
        let wide = |i: f64, sd: f64| {
            (1.0 - i + sigmas * sd)
                .abs()
                .max((1.0 - i - sigmas * sd).abs())
        };
        let delta = slip.delta.abs() + sigmas * slip_sd[2];
        let rate = wide(slip.i_l, slip_sd[0]).max(wide(slip.i_r, slip_sd[1]));
        Self {
            x,
            y,
            wheels,
            position_bound: sigmas * libm::hypot(position_sd[0], position_sd[1]),
            speed_factor: rate * libm::sqrt(1.0 + delta * delta),
        }
    }
}

/// One step of the [`SafetyFilter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filtered {
    /// The command sent: the law's where it was admissible.
    pub wheels: WheelSpeeds,
    /// Whether the filter changed the law's command.
    pub active: bool,
    /// Whether the state was in the safe set (false: an estimate jumped
    /// past the margin; the filter then brakes as hard as it can).
    pub safe: bool,
    /// The least clearance budget `h` (m) after the margin and uncertainty.
    pub budget: f64,
    /// The largest admissible wheel speed `W*` (rad/s) this step.
    pub speed_bound: f64,
}

/// The safety filter: the drive's model and the margins.
///
/// # Example
///
/// ```
/// use avoidance_potential::Obstacle;
/// use unified_control::{Belief, SafetyFilter, SafetyMargins};
/// use wmr_slip::{Actuator, SlipParams, WheelSpeeds};
/// let drive = Actuator { time_constant: 0.05, accel_limit: Some(40.0) };
/// let f = SafetyFilter::new(drive, 0.02, 40.0, 0.125, SafetyMargins::default())?;
/// let ob = [Obstacle::circle(3.0, 0.0, 1.0, 2.0)?];
/// // 16 rad/s (2 m/s) straight at an obstacle 1.5 m from its avoidance circle.
/// let w = WheelSpeeds { left: 16.0, right: 16.0 };
/// let b = Belief::new(0.5, 0.0, w, [0.0; 2], &SlipParams::NONE, [0.0; 3], 3.0);
/// let out = f.filter(&b, &w, &ob)?;
/// assert!(out.safe && !out.active); // far enough to stop from 2 m/s
/// let b = Belief { x: 1.7, ..b };
/// let out = f.filter(&b, &w, &ob)?;
/// assert!(out.active && out.wheels.left < 16.0); // it brakes
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
///
/// # References
///
/// - A. D. Ames et al., "Control Barrier Functions: Theory and
///   Applications", ECC 2019 (safety filters; here a discrete-time
///   braking-distance barrier with a backup braking action).
/// - `docs/reproduction.md` R29.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyFilter {
    ts: f64,
    omega_max: f64,
    radius: f64,
    margins: SafetyMargins,
    /// `e^{−T/τ}` (0 without a lag).
    keep: f64,
    /// `a T` (∞ without a limit).
    step: f64,
    /// Whether the braking distance is counted (false only in the test
    /// that shows the margin is needed).
    braking: bool,
}

impl SafetyFilter {
    /// A filter for a drive `actuator` stepped every `ts` seconds, with
    /// commands limited to `±omega_max` and wheels of radius `radius`.
    ///
    /// # Errors
    ///
    /// [`ControlError::InvalidConfig`] naming the parameter.
    pub fn new(
        actuator: Actuator,
        ts: f64,
        omega_max: f64,
        radius: f64,
        margins: SafetyMargins,
    ) -> Result<Self, ControlError> {
        actuator.validate().map_err(|_| {
            ControlError::InvalidConfig("safety: actuator time_constant/accel_limit")
        })?;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(ts) && pos(omega_max) && pos(radius)) {
            return Err(ControlError::InvalidConfig(
                "safety: ts, omega_max and the wheel radius must be > 0",
            ));
        }
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(nonneg(margins.margin) && nonneg(margins.sigmas)) {
            return Err(ControlError::InvalidConfig(
                "safety: margin and sigmas must be finite and >= 0",
            ));
        }
        let keep = if actuator.time_constant > 0.0 {
            libm::exp(-ts / actuator.time_constant)
        } else {
            0.0
        };
        Ok(Self {
            ts,
            omega_max,
            radius,
            margins,
            keep,
            step: actuator.accel_limit.map_or(f64::INFINITY, |a| a * ts),
            braking: true,
        })
    }

    /// The margins.
    pub fn margins(&self) -> &SafetyMargins {
        &self.margins
    }

    /// The wheel speed one step after `command` from `w` (the drive's
    /// model, as [`Actuator::step`]).
    fn act(&self, w: f64, command: f64) -> f64 {
        let lagged = command + (w - command) * self.keep;
        w + (lagged - w).clamp(-self.step, self.step)
    }

    /// `b(W)`: the speed one step after a zero command from speed `W ≥ 0`.
    pub fn brake(&self, w: f64) -> f64 {
        self.act(w, 0.0)
    }

    /// `S(W) = W + S(b(W))`: the sum of the speeds while braking from `W`,
    /// in closed form.
    fn speed_sum(&self, w: f64) -> f64 {
        let geometric = |w: f64| w / (1.0 - self.keep);
        let a = self.step;
        let corner = a / (1.0 - self.keep);
        if !(w > corner) || !a.is_finite() {
            return geometric(w);
        }
        // n steps of −aT while W ≥ corner, then the geometric tail.
        let n = libm::floor((w - corner) / a) + 1.0;
        n * w - a * n * (n - 1.0) * 0.5 + geometric(w - n * a)
    }

    /// `D(W)`: how far the robot may still travel while braking from wheel
    /// speed `W` with speed factor `κ` (m).
    pub fn braking_distance(&self, w: f64, kappa: f64) -> f64 {
        if !self.braking {
            return 0.0;
        }
        kappa * self.radius * self.ts * self.speed_sum(self.brake(w))
    }

    /// The distance one step at end speed `W'` plus braking after it takes:
    /// `κ r T S(W')`.
    fn reach(&self, w: f64, kappa: f64) -> f64 {
        kappa * self.radius * self.ts * w + self.braking_distance(w, kappa)
    }

    /// `h`: the least clearance `d − l` (m, elliptical distance converted
    /// with its Lipschitz constant) less the uncertainty and the margin.
    fn budget(&self, b: &Belief, obstacles: &[Obstacle]) -> f64 {
        let least = obstacles
            .iter()
            .map(|o| (o.distance(b.x, b.y) - o.l) * o.alpha_c.min(o.beta_c))
            .fold(f64::INFINITY, f64::min);
        least - b.position_bound - self.margins.margin
    }

    /// Whether the belief is in the safe set `h ≥ D(W)`.
    ///
    /// # Errors
    ///
    /// As [`filter`](Self::filter).
    pub fn is_safe(&self, b: &Belief, obstacles: &[Obstacle]) -> Result<bool, ControlError> {
        check(b, &b.wheels, obstacles)?;
        let w = b.wheels.left.abs().max(b.wheels.right.abs());
        Ok(self.budget(b, obstacles) + SLACK >= self.braking_distance(w, b.speed_factor))
    }

    /// The admissible command closest to `nominal`.
    ///
    /// # Errors
    ///
    /// [`ControlError::NonFinite`] for NaN/∞ input, [`ControlError::Obstacle`]
    /// for an invalid obstacle.
    pub fn filter(
        &self,
        b: &Belief,
        nominal: &WheelSpeeds,
        obstacles: &[Obstacle],
    ) -> Result<Filtered, ControlError> {
        check(b, nominal, obstacles)?;
        let kappa = b.speed_factor;
        let budget = self.budget(b, obstacles);
        let w = b.wheels.left.abs().max(b.wheels.right.abs());
        let ends = |c: &WheelSpeeds| {
            self.act(b.wheels.left, c.left)
                .abs()
                .max(self.act(b.wheels.right, c.right).abs())
        };
        let admissible = |c: &WheelSpeeds| self.reach(ends(c), kappa) <= budget + SLACK;
        let out = |wheels, active, safe, speed_bound| Filtered {
            wheels,
            active,
            safe,
            budget,
            speed_bound,
        };
        if admissible(nominal) {
            return Ok(out(*nominal, false, true, ends(nominal)));
        }
        let stop = WheelSpeeds::default();
        if !admissible(&stop) {
            return Ok(out(stop, true, false, ends(&stop)));
        }
        // The bound aims at the budget itself; the slack is only for rounding.
        let bound = self.speed_bound(self.brake(w), ends(nominal), kappa, budget);
        let clamp = |w: f64, c: f64| {
            let (lo, hi) = self.command_range(w, bound);
            c.clamp(lo, hi)
        };
        let wheels = WheelSpeeds {
            left: clamp(b.wheels.left, nominal.left),
            right: clamp(b.wheels.right, nominal.right),
        };
        // Rounding in the inverse of the drive model: fall back to braking.
        let wheels = if admissible(&wheels) { wheels } else { stop };
        Ok(out(wheels, true, true, bound))
    }

    /// `W*`: the largest end speed in `[lo, hi]` whose reach fits the
    /// budget (`lo` fits, `hi` does not), by bisection.
    fn speed_bound(&self, mut lo: f64, mut hi: f64, kappa: f64, budget: f64) -> f64 {
        for _ in 0..48 {
            let mid = 0.5 * (lo + hi);
            if self.reach(mid, kappa) <= budget {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The commands (within `±ω_max`) whose wheel, now at `w`, ends the step
    /// within `±bound`: an interval that holds 0 whenever `bound ≥ b(|w|)`.
    fn command_range(&self, w: f64, bound: f64) -> (f64, f64) {
        let gain = 1.0 - self.keep;
        let hi = if w + self.step <= bound {
            self.omega_max
        } else {
            (w + (bound - w) / gain).min(self.omega_max)
        };
        let lo = if w - self.step >= -bound {
            -self.omega_max
        } else {
            (w + (-bound - w) / gain).max(-self.omega_max)
        };
        (lo, hi)
    }

    /// The same filter without the braking distance (only the next step's
    /// travel is checked): for the test that shows the margin is needed.
    #[cfg(test)]
    fn without_braking(mut self) -> Self {
        self.braking = false;
        self
    }
}

/// A tracking law that gives wheel commands: what a [`Guarded`] law puts
/// behind the [`SafetyFilter`]. The printed, repaired and Kanayama laws
/// ([`UnifiedController`]) implement it; so can a user's.
///
/// # Example
///
/// ```
/// use avoidance_potential::Obstacle;
/// use unified_control::{ControlError, Reference, WheelLaw};
/// use wmr_slip::{Pose, SlipParams, WheelSpeeds};
/// /// Full speed ahead, whatever happens.
/// struct Reckless;
/// impl WheelLaw for Reckless {
///     fn wheels(&mut self, _: &Pose, _: &SlipParams, _: &Reference, _: &[Obstacle])
///         -> Result<WheelSpeeds, ControlError> {
///         Ok(WheelSpeeds { left: 40.0, right: 40.0 })
///     }
/// }
/// ```
pub trait WheelLaw {
    /// The wheel command for the estimated `pose` and `slip` tracking
    /// `reference` among `obstacles`.
    ///
    /// # Errors
    ///
    /// The law's; [`ControlError::Collision`] is taken as a stop by
    /// [`Guarded`].
    fn wheels(
        &mut self,
        pose: &Pose,
        slip: &SlipParams,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<WheelSpeeds, ControlError>;

    /// The command actually sent, when the filter changed it (for laws
    /// with memory of their last command). Default: nothing.
    fn sent(&mut self, _wheels: &WheelSpeeds) {}
}

impl WheelLaw for UnifiedController {
    fn wheels(
        &mut self,
        pose: &Pose,
        slip: &SlipParams,
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<WheelSpeeds, ControlError> {
        self.step(pose, slip, reference, obstacles)
            .map(|o| o.wheels)
    }

    fn sent(&mut self, wheels: &WheelSpeeds) {
        UnifiedController::sent(self, wheels);
    }
}

/// A [`WheelLaw`] behind a [`SafetyFilter`], with the drive model's
/// prediction of the wheels' speeds.
///
/// # Example
///
/// ```
/// use avoidance_potential::Obstacle;
/// use unified_control::{ControlError, Guarded, Reference, SafetyFilter, SafetyMargins, WheelLaw};
/// use wmr_slip::{Actuator, Pose, SlipParams, WheelSpeeds};
/// struct Reckless;
/// impl WheelLaw for Reckless {
///     fn wheels(&mut self, _: &Pose, _: &SlipParams, _: &Reference, _: &[Obstacle])
///         -> Result<WheelSpeeds, ControlError> {
///         Ok(WheelSpeeds { left: 40.0, right: 40.0 })
///     }
/// }
/// let drive = Actuator { time_constant: 0.1, accel_limit: Some(20.0) };
/// let filter = SafetyFilter::new(drive, 0.02, 40.0, 0.125, SafetyMargins::default())?;
/// let mut g = Guarded::new(Reckless, filter, drive);
/// let ob = [Obstacle::circle(6.0, 0.0, 1.0, 2.0)?];
/// let mut x = 0.0;
/// for _ in 0..1000 {
///     let pose = Pose { x, y: 0.0, theta: 0.0 };
///     let out = g.step(&pose, &SlipParams::NONE, [0.0; 5], &Reference::default(), &ob)?;
///     x += 0.125 * 0.02 * g.wheels_now().left;
///     assert!(out.safe);
/// }
/// // Stopped 5 cm (the margin) short of the avoidance circle, to within 1 nm.
/// assert!(x <= 5.0 - 0.05 + 1e-9 && x > 4.9);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct Guarded<L> {
    law: L,
    filter: SafetyFilter,
    drive: Actuator,
    wheels: WheelSpeeds,
}

impl<L: WheelLaw> Guarded<L> {
    /// `law` behind `filter`; the wheels start at rest and are predicted
    /// with `drive` (the model the filter was built with).
    pub fn new(law: L, filter: SafetyFilter, drive: Actuator) -> Self {
        Self {
            law,
            filter,
            drive,
            wheels: WheelSpeeds::default(),
        }
    }

    /// The wheels' predicted speeds now.
    pub fn wheels_now(&self) -> WheelSpeeds {
        self.wheels
    }

    /// Replace the prediction with measured wheel speeds (encoders).
    pub fn measured(&mut self, wheels: WheelSpeeds) {
        self.wheels = wheels;
    }

    /// The law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// One step: the law's command, filtered. `sd` holds the standard
    /// deviations of `(x, y, i_L, i_R, δ)`.
    ///
    /// # Errors
    ///
    /// The law's (but a collision, taken as a stop) and the filter's.
    pub fn step(
        &mut self,
        pose: &Pose,
        slip: &SlipParams,
        sd: [f64; 5],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<Filtered, ControlError> {
        let nominal = match self.law.wheels(pose, slip, reference, obstacles) {
            Ok(w) => w,
            Err(ControlError::Collision { .. }) => WheelSpeeds::default(),
            Err(e) => return Err(e),
        };
        let sigmas = self.filter.margins.sigmas;
        let (p, s) = ([sd[0], sd[1]], [sd[2], sd[3], sd[4]]);
        let belief = Belief::new(pose.x, pose.y, self.wheels, p, slip, s, sigmas);
        let out = self.filter.filter(&belief, &nominal, obstacles)?;
        if out.active {
            self.law.sent(&out.wheels);
        }
        self.wheels = self
            .drive
            .step(&self.wheels, &out.wheels, self.filter.ts)
            .map_err(|_| ControlError::NonFinite("wheel speeds"))?;
        Ok(out)
    }
}

/// Reject non-finite beliefs and commands and invalid obstacles.
fn check(b: &Belief, c: &WheelSpeeds, obstacles: &[Obstacle]) -> Result<(), ControlError> {
    let vals = [
        b.x,
        b.y,
        b.wheels.left,
        b.wheels.right,
        b.position_bound,
        b.speed_factor,
        c.left,
        c.right,
    ];
    if vals.iter().any(|v| !v.is_finite()) || b.position_bound < 0.0 || b.speed_factor < 0.0 {
        return Err(ControlError::NonFinite("safety filter belief or command"));
    }
    for o in obstacles {
        o.validate()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use wmr_slip::{Integrator, Pose, Robot, body_velocity};

    const ROBOT: Robot = Robot::PAPER;

    /// One plant step: the drive (`Actuator::step`, not the filter's copy)
    /// and eq 9 under the true slip.
    fn plant(
        drive: &Actuator,
        pose: &Pose,
        wheels: &WheelSpeeds,
        cmd: &WheelSpeeds,
        slip: &SlipParams,
        ts: f64,
    ) -> (Pose, WheelSpeeds) {
        let next = drive.step(wheels, cmd, ts).unwrap();
        let body = body_velocity(&ROBOT, slip, &next);
        (Integrator::Euler.step(pose, slip, &body, ts).unwrap(), next)
    }

    fn drive() -> impl Strategy<Value = Actuator> {
        (
            prop_oneof![Just(0.0), 0.0..0.2f64],
            prop_oneof![Just(None), (5.0..200.0f64).prop_map(Some)],
        )
            .prop_map(|(time_constant, accel_limit)| Actuator {
                time_constant,
                accel_limit,
            })
    }

    fn wheels(max: f64) -> impl Strategy<Value = WheelSpeeds> {
        (-max..max, -max..max).prop_map(|(left, right)| WheelSpeeds { left, right })
    }

    /// A run of `steps` steps with arbitrary commands from a safe start:
    /// the smallest true clearance `d − l` seen, or `None` when the start
    /// was not safe.
    #[allow(clippy::too_many_arguments)]
    fn run(
        f: &SafetyFilter,
        drive: &Actuator,
        start: (f64, f64, f64),
        w0: WheelSpeeds,
        slip: SlipParams,
        cmds: &[WheelSpeeds],
        ob: &Obstacle,
    ) -> Option<f64> {
        run_believing(f, drive, start, w0, (slip, slip, [0.0; 3]), cmds, ob)
    }

    /// As [`run`], with the belief's slip estimate and its standard
    /// deviations (`slips.1`, `slips.2`, 3 σ) apart from the true slip
    /// (`slips.0`).
    fn run_believing(
        f: &SafetyFilter,
        drive: &Actuator,
        start: (f64, f64, f64),
        w0: WheelSpeeds,
        slips: (SlipParams, SlipParams, [f64; 3]),
        cmds: &[WheelSpeeds],
        ob: &Obstacle,
    ) -> Option<f64> {
        let (slip, est, sd) = slips;
        let mut pose = Pose {
            x: start.0,
            y: start.1,
            theta: start.2,
        };
        let mut w = w0;
        let belief = |p: &Pose, w: WheelSpeeds| Belief::new(p.x, p.y, w, [0.0; 2], &est, sd, 3.0);
        if !f.is_safe(&belief(&pose, w), &[*ob]).unwrap() {
            return None;
        }
        let mut least = f64::INFINITY;
        for c in cmds {
            let out = f.filter(&belief(&pose, w), c, &[*ob]).unwrap();
            assert!(out.safe, "left the safe set at {pose:?} {w:?}");
            (pose, w) = plant(drive, &pose, &w, &out.wheels, &slip, f.ts);
            least = least.min(ob.distance(pose.x, pose.y) - ob.l);
        }
        Some(least)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// From any safe state, with any command sequence, the filtered
        /// commands keep the robot in the safe set and outside the
        /// avoidance region, under the drive model and any slip within
        /// the belief.
        #[test]
        fn the_safe_set_is_invariant(
            drive in drive(),
            start in (-4.0..4.0f64, -4.0..4.0f64, -3.2..3.2f64),
            w0 in wheels(40.0),
            slip in (0.0..0.3f64, 0.0..0.3f64, -0.2..0.2f64),
            cmds in proptest::collection::vec(wheels(40.0), 1..60),
            margin in 0.0..0.1f64,
        ) {
            let f = SafetyFilter::new(drive, 0.02, 40.0, ROBOT.r,
                SafetyMargins { margin, sigmas: 0.0 }).unwrap();
            let slip = SlipParams { i_l: slip.0, i_r: slip.1, delta: slip.2 };
            let ob = Obstacle::circle(0.0, 0.0, 1.0, 2.0).unwrap();
            if let Some(least) = run(&f, &drive, start, w0, slip, &cmds, &ob) {
                prop_assert!(least >= margin - 2e-9, "clearance {least}");
            }
        }

        /// Head-on at a constant command, the case that rides the set's
        /// boundary; the slip is known only within 3 σ of the estimate.
        #[test]
        fn head_on_with_an_uncertain_slip_the_set_is_invariant(
            drive in drive(),
            distance in 1.2..8.0f64,
            bearing in -3.2..3.2f64,
            offset in -0.3..0.3f64,
            speed in 5.0..40.0f64,
            slip in (0.0..0.3f64, 0.0..0.3f64, -0.2..0.2f64),
            sd in (0.0..0.05f64, 0.0..0.05f64, 0.0..0.05f64),
            unit in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
        ) {
            let f = SafetyFilter::new(drive, 0.02, 40.0, ROBOT.r, SafetyMargins::default()).unwrap();
            let truth = SlipParams { i_l: slip.0, i_r: slip.1, delta: slip.2 };
            let est = SlipParams {
                i_l: slip.0 + 3.0 * sd.0 * unit.0,
                i_r: slip.1 + 3.0 * sd.1 * unit.1,
                delta: slip.2 + 3.0 * sd.2 * unit.2,
            };
            let (s, c) = (libm::sin(bearing), libm::cos(bearing));
            let start = (distance * c, distance * s, bearing + core::f64::consts::PI + offset);
            let cmd = WheelSpeeds { left: speed, right: speed * (1.0 - offset.abs()) };
            let ob = Obstacle::circle(0.0, 0.0, 1.0, 2.0).unwrap();
            let cmds = vec![cmd; 300];
            let w0 = WheelSpeeds { left: speed, right: speed };
            if let Some(least) = run_believing(&f, &drive, start, w0, (truth, est, [sd.0, sd.1, sd.2]), &cmds, &ob) {
                prop_assert!(least >= 0.05 - 2e-9, "clearance {least}");
            }
        }

        /// The filter changes nothing it need not: an admissible command
        /// passes unchanged, the filtered one is never further from the
        /// law's than braking, and no admissible command is closer to the
        /// law's on either wheel.
        #[test]
        fn the_change_is_minimal(
            drive in drive(),
            start in (-4.0..4.0f64, -4.0..4.0f64),
            w0 in wheels(40.0),
            c in wheels(40.0),
            other in wheels(40.0),
        ) {
            let f = SafetyFilter::new(drive, 0.02, 40.0, ROBOT.r, SafetyMargins::default()).unwrap();
            let ob = [Obstacle::circle(0.0, 0.0, 1.0, 2.0).unwrap()];
            let b = Belief::new(start.0, start.1, w0, [0.0; 2], &SlipParams::NONE, [0.0; 3], 3.0);
            let out = f.filter(&b, &c, &ob).unwrap();
            if !out.active {
                prop_assert_eq!(out.wheels, c);
            }
            prop_assert!((out.wheels.left - c.left).abs() <= c.left.abs() + 1e-12);
            prop_assert!((out.wheels.right - c.right).abs() <= c.right.abs() + 1e-12);
            let alt = f.filter(&b, &other, &ob).unwrap();
            if out.safe && !alt.active {
                prop_assert!((other.left - c.left).abs() >= (out.wheels.left - c.left).abs() - 1e-9);
                prop_assert!((other.right - c.right).abs() >= (out.wheels.right - c.right).abs() - 1e-9);
            }
        }
    }

    /// Without the braking distance (the next step's travel only), a
    /// sluggish drive at speed runs into the obstacle: the margin is what
    /// makes the set invariant.
    #[test]
    fn without_the_braking_margin_the_robot_collides() {
        let drive = Actuator {
            time_constant: 0.05,
            accel_limit: Some(40.0),
        };
        let full = SafetyFilter::new(drive, 0.02, 40.0, ROBOT.r, SafetyMargins::default()).unwrap();
        let ob = Obstacle::circle(0.0, 0.0, 1.0, 2.0).unwrap();
        let w0 = WheelSpeeds {
            left: 32.0,
            right: 32.0,
        };
        let ahead = vec![w0; 200];
        // Start 6 m from the avoidance circle, at 4 m/s, straight at it.
        let start = (-7.0, 0.0, 0.0);
        let slip = SlipParams::NONE;
        let with = run(&full, &drive, start, w0, slip, &ahead, &ob).unwrap();
        assert!(with >= 0.05 - 2e-9, "{with}");
        let bare = full.without_braking();
        let without = run_unchecked(&bare, &drive, start, w0, &ahead, &ob);
        assert!(without < 0.0, "{without}");
    }

    fn run_unchecked(
        f: &SafetyFilter,
        drive: &Actuator,
        start: (f64, f64, f64),
        w0: WheelSpeeds,
        cmds: &[WheelSpeeds],
        ob: &Obstacle,
    ) -> f64 {
        let (mut pose, mut w) = (
            Pose {
                x: start.0,
                y: start.1,
                theta: start.2,
            },
            w0,
        );
        let mut least = f64::INFINITY;
        for c in cmds {
            let b = Belief::new(
                pose.x,
                pose.y,
                w,
                [0.0; 2],
                &SlipParams::NONE,
                [0.0; 3],
                0.0,
            );
            let out = f.filter(&b, c, &[*ob]).unwrap();
            (pose, w) = plant(drive, &pose, &w, &out.wheels, &SlipParams::NONE, f.ts);
            least = least.min(ob.distance(pose.x, pose.y) - ob.l);
        }
        least
    }

    /// `S` in closed form equals the braking sum stepped with the drive.
    #[test]
    fn the_closed_form_braking_sum_matches_the_stepped_one() {
        for (tau, a) in [
            (0.05, Some(40.0)),
            (0.0, Some(20.0)),
            (0.1, None),
            (0.0, None),
            (0.1, Some(20.0)),
        ] {
            let drive = Actuator {
                time_constant: tau,
                accel_limit: a,
            };
            let f = SafetyFilter::new(drive, 0.02, 40.0, 0.125, SafetyMargins::default()).unwrap();
            for w0 in [0.0, 0.3, 0.8, 5.0, 17.3, 40.0] {
                let (mut w, mut sum) = (
                    WheelSpeeds {
                        left: w0,
                        right: w0,
                    },
                    0.0,
                );
                for _ in 0..20_000 {
                    sum += w.left;
                    w = drive.step(&w, &WheelSpeeds::default(), 0.02).unwrap();
                }
                let closed = f.speed_sum(w0);
                assert!(
                    (closed - sum).abs() <= 1e-9 * sum.max(1.0),
                    "{tau} {a:?} {w0}: {closed} vs {sum}"
                );
            }
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let ok = SafetyFilter::new(Actuator::IDEAL, 0.02, 40.0, 0.125, SafetyMargins::default())
            .unwrap();
        let b = Belief::new(
            f64::NAN,
            0.0,
            WheelSpeeds::default(),
            [0.0; 2],
            &SlipParams::NONE,
            [0.0; 3],
            3.0,
        );
        assert!(matches!(
            ok.filter(&b, &WheelSpeeds::default(), &[]),
            Err(ControlError::NonFinite(_))
        ));
        for bad in [
            SafetyFilter::new(Actuator::IDEAL, 0.0, 40.0, 0.125, SafetyMargins::default()),
            SafetyFilter::new(Actuator::IDEAL, 0.02, -1.0, 0.125, SafetyMargins::default()),
            SafetyFilter::new(
                Actuator {
                    time_constant: -1.0,
                    accel_limit: None,
                },
                0.02,
                40.0,
                0.125,
                SafetyMargins::default(),
            ),
            SafetyFilter::new(
                Actuator::IDEAL,
                0.02,
                40.0,
                0.125,
                SafetyMargins {
                    margin: f64::NAN,
                    sigmas: 3.0,
                },
            ),
        ] {
            assert!(matches!(bad, Err(ControlError::InvalidConfig(_))));
        }
    }
}
