//! Reference trajectories (eq 25) and what happens to the reference inside
//! the detection region (Assumption 4).

use avoidance_potential::{Obstacle, Obstacles, Region};

use crate::config::Reference;

/// A sample of the reference robot of eq 25.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefSample {
    /// x_r.
    pub x: f64,
    /// y_r.
    pub y: f64,
    /// Reference heading (of the reference robot, not eq 26's θ_r).
    pub theta: f64,
    /// ẋ_r.
    pub xdot: f64,
    /// ẏ_r.
    pub ydot: f64,
    /// ẍ_r.
    pub xddot: f64,
    /// ÿ_r.
    pub yddot: f64,
}

impl From<RefSample> for Reference {
    /// The reference the law sees: position, velocity and acceleration of
    /// the sample (its heading is implied by the velocity).
    fn from(s: RefSample) -> Self {
        Reference {
            x: s.x,
            y: s.y,
            xdot: s.xdot,
            ydot: s.ydot,
            xddot: s.xddot,
            yddot: s.yddot,
        }
    }
}

/// A reference trajectory, sampled by time.
pub trait Trajectory {
    /// The reference at time `t`.
    fn sample(&self, t: f64) -> RefSample;
}

/// The reference robot of eq 25 with constant `v_r`, `ω_r` from a start
/// pose: a straight line for `ω_r = 0`, a circle of radius `v_r/ω_r`
/// otherwise. Closed form.
///
/// # Example
///
/// ```
/// use unified_control::{Trajectory, UnicycleReference};
/// let line = UnicycleReference { x0: 0.0, y0: 0.0, theta0: 0.0, v: 2.0, omega: 0.0 };
/// assert_eq!(line.sample(3.0).x, 6.0);
/// let circle = UnicycleReference { x0: 10.0, y0: 0.0, theta0: core::f64::consts::FRAC_PI_2, v: 2.0, omega: 0.2 };
/// let s = circle.sample(5.0 * core::f64::consts::PI); // half a turn
/// assert!((s.x + 10.0).abs() < 1e-9 && s.y.abs() < 1e-9);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct UnicycleReference {
    /// x_r(0).
    pub x0: f64,
    /// y_r(0).
    pub y0: f64,
    /// θ_r(0) of the reference robot.
    pub theta0: f64,
    /// v_r.
    pub v: f64,
    /// ω_r.
    pub omega: f64,
}

impl Trajectory for UnicycleReference {
    fn sample(&self, t: f64) -> RefSample {
        let th = self.theta0 + self.omega * t;
        // `libm::sincos` gives `sin`'s and `cos`'s bits, one reduction each
        // (one in all on a line, where the heading stays `θ_r(0)`).
        let (s, c) = libm::sincos(th);
        let (s0, c0) = if th.to_bits() == self.theta0.to_bits() {
            (s, c)
        } else {
            libm::sincos(self.theta0)
        };
        let (xdot, ydot) = (self.v * c, self.v * s);
        // z̈_r = ω_r × ż_r.
        let (xddot, yddot) = (-self.omega * ydot, self.omega * xdot);
        let (x, y) = if (self.omega * t).abs() < 1e-12 {
            (self.x0 + self.v * t * c0, self.y0 + self.v * t * s0)
        } else {
            let k = self.v / self.omega;
            (self.x0 + k * (s - s0), self.y0 - k * (c - c0))
        };
        RefSample {
            x,
            y,
            theta: th,
            xdot,
            ydot,
            xddot,
            yddot,
        }
    }
}

/// A trajectory run on its own clock `τ(t)`: at a constant `rate`
/// (`τ̇ = rate ≤ 1` slows the whole reference along the same path, the
/// time scaling that fits a reference to a weak drive), and, with a
/// [`Stop`], slowing smoothly to a standstill. The velocity is `τ̇ ż_r(τ)`
/// and the acceleration `τ̇² z̈_r(τ) + τ̈ ż_r(τ)`.
///
/// # Example
///
/// ```
/// use unified_control::{Stop, TimeScaled, Trajectory, UnicycleReference};
/// let line = UnicycleReference { x0: 0.0, y0: 0.0, theta0: 0.0, v: 2.0, omega: 0.0 };
/// let half = TimeScaled { base: line, rate: 0.5, stop: None };
/// assert_eq!((half.sample(4.0).x, half.sample(4.0).xdot), (4.0, 1.0));
/// // Braking from t = 1 s over 2 s: it covers 2 m more (the mean speed 1 m/s) and stands.
/// let parks = TimeScaled { base: line, rate: 1.0, stop: Some(Stop { at: 1.0, over: 2.0 }) };
/// let end = parks.sample(10.0);
/// assert!((end.x - 4.0).abs() < 1e-12 && end.xdot == 0.0);
/// ```
///
/// # References
///
/// Time scaling of a reference: Hollerbach, "Dynamic scaling of
/// manipulator trajectories", 1984; `docs/reproduction.md` R29.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeScaled<T> {
    /// The trajectory on its own clock.
    pub base: T,
    /// `τ̇` before any stop, in (0, 1].
    pub rate: f64,
    /// Where the reference slows to a standstill, if it does.
    pub stop: Option<Stop>,
}

/// A smooth stop: from time `at` the clock's rate falls as
/// `½(1 + cos(π (t − at)/over))` to zero at `at + over`, then the
/// reference stands.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Stop {
    /// When the braking begins (s, time of the run).
    pub at: f64,
    /// How long it lasts (s, > 0).
    pub over: f64,
}

impl<T: Trajectory> TimeScaled<T> {
    /// `(τ, τ̇, τ̈)` at time `t`.
    fn clock(&self, t: f64) -> (f64, f64, f64) {
        let k = self.rate;
        let Some(Stop { at, over }) = self.stop else {
            return (k * t, k, 0.0);
        };
        if t <= at {
            return (k * t, k, 0.0);
        }
        let u = ((t - at) / over).min(1.0);
        let pi = core::f64::consts::PI;
        let (s, c) = libm::sincos(pi * u);
        // ∫ ½(1 + cos(π u')) over dt = over · (u + sin(π u)/π)/2.
        let tau = k * (at + over * 0.5 * (u + s / pi));
        if u >= 1.0 {
            return (tau, 0.0, 0.0);
        }
        let rate = k * 0.5 * (1.0 + c);
        let accel = -k * 0.5 * pi / over * s;
        (tau, rate, accel)
    }
}

impl<T: Trajectory> Trajectory for TimeScaled<T> {
    fn sample(&self, t: f64) -> RefSample {
        let (tau, rate, accel) = self.clock(t);
        let b = self.base.sample(tau);
        RefSample {
            xdot: rate * b.xdot,
            ydot: rate * b.ydot,
            xddot: rate * rate * b.xddot + accel * b.xdot,
            yddot: rate * rate * b.yddot + accel * b.ydot,
            ..b
        }
    }
}

/// What the reference does while the robot is inside a detection region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum DetectionPolicy {
    /// Assumption 4 as printed: freeze the reference at its value on entry
    /// (`ẋ_r = ẏ_r = 0`); on exit, jump to the time-indexed reference.
    FreezeAndJump,
    /// Freeze on entry; on exit, resume from the frozen point (the reference
    /// clock is paused while inside).
    FreezeAndResume,
    /// Freeze, but at the first point of the reference trajectory that lies
    /// *beyond* the obstacle — outside every detection region and moving
    /// away from the nearest obstacle — searched up to `horizon` seconds
    /// ahead; on exit, resume from that point. Keeps Assumption 4
    /// (`ẋ_r = ẏ_r = 0` inside) without parking the goal at the detection
    /// boundary.
    FreezeBeyond,
    /// Never freeze: the reference keeps moving and the potential alone
    /// deflects the robot. Default (see `docs/reproduction.md`: the
    /// paper's freeze stalls on the paper's straight line).
    #[default]
    Continue,
}

/// How far ahead (s) [`DetectionPolicy::FreezeBeyond`] searches, and its step.
const BEYOND_HORIZON: f64 = 60.0;
const BEYOND_STEP: f64 = 0.02;

/// Applies a [`DetectionPolicy`] to a [`Trajectory`].
///
/// # Example
///
/// ```
/// use avoidance_potential::{Obstacle, Obstacles, Region};
/// use unified_control::{DetectionPolicy, ReferenceGovernor, UnicycleReference};
/// let line = UnicycleReference { x0: 0.0, y0: 0.0, theta0: 0.0, v: 1.0, omega: 0.0 };
/// let mut g = ReferenceGovernor::new(line, DetectionPolicy::FreezeAndResume);
/// assert_eq!(g.reference(1.0, Region::Outside, &[]).x, 1.0);
/// assert_eq!(g.reference(2.0, Region::Detection, &[]).x, 2.0); // frozen here
/// assert_eq!(g.reference(3.0, Region::Detection, &[]).xdot, 0.0);
/// assert_eq!(g.reference(4.0, Region::Outside, &[]).x, 2.0); // resumes from the frozen point
/// ```
#[derive(Clone, Debug)]
pub struct ReferenceGovernor<T> {
    trajectory: T,
    policy: DetectionPolicy,
    frozen: Option<(Reference, f64)>,
    /// Reference-clock offset: the trajectory is sampled at `t − paused`.
    paused: f64,
    /// Trajectory time at which a `FreezeBeyond` freeze resumes.
    resume_at: Option<f64>,
}

impl<T: Trajectory> ReferenceGovernor<T> {
    /// A governor over `trajectory`.
    pub fn new(trajectory: T, policy: DetectionPolicy) -> Self {
        Self {
            trajectory,
            policy,
            frozen: None,
            paused: 0.0,
            resume_at: None,
        }
    }

    /// The policy.
    pub fn policy(&self) -> DetectionPolicy {
        self.policy
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &T {
        &self.trajectory
    }

    /// Whether the reference is frozen now.
    pub fn is_frozen(&self) -> bool {
        self.frozen.is_some()
    }

    /// The reference for time `t`, given the region the robot is in (and
    /// the obstacles, which [`DetectionPolicy::FreezeBeyond`] looks at).
    pub fn reference(&mut self, t: f64, region: Region, obstacles: &[Obstacle]) -> Reference {
        let inside = region != Region::Outside;
        let live = |tau: f64, tr: &T| Reference::from(tr.sample(tau));
        match self.policy {
            DetectionPolicy::Continue => live(t, &self.trajectory),
            DetectionPolicy::FreezeAndJump
            | DetectionPolicy::FreezeAndResume
            | DetectionPolicy::FreezeBeyond => {
                if inside {
                    if self.frozen.is_none() {
                        let tau = t - self.paused;
                        let at = if self.policy == DetectionPolicy::FreezeBeyond {
                            beyond(&self.trajectory, tau, obstacles)
                        } else {
                            tau
                        };
                        self.resume_at = Some(at);
                        let r = live(at, &self.trajectory);
                        self.frozen = Some((
                            Reference {
                                xdot: 0.0,
                                ydot: 0.0,
                                xddot: 0.0,
                                yddot: 0.0,
                                ..r
                            },
                            t,
                        ));
                    }
                    self.frozen
                        .map_or_else(|| live(t - self.paused, &self.trajectory), |(r, _)| r)
                } else {
                    if let Some((_, _since)) = self.frozen.take() {
                        match self.policy {
                            DetectionPolicy::FreezeAndResume | DetectionPolicy::FreezeBeyond => {
                                // Resume the trajectory clock at the frozen point.
                                if let Some(at) = self.resume_at.take() {
                                    self.paused = t - at;
                                }
                            }
                            _ => {}
                        }
                    }
                    live(t - self.paused, &self.trajectory)
                }
            }
        }
    }
}

/// The first trajectory time ≥ `tau` at which the reference is outside
/// every detection region and moving away from the nearest obstacle.
fn beyond<T: Trajectory>(tr: &T, tau: f64, obstacles: &[Obstacle]) -> f64 {
    let field = Obstacles(obstacles);
    let mut k = 0.0;
    while k <= BEYOND_HORIZON {
        let s = tr.sample(tau + k);
        if field.region(s.x, s.y) == Region::Outside {
            let away = field.clearance(s.x, s.y).is_none_or(|(i, _)| {
                let o = &obstacles[i];
                (s.x - o.x) * s.xdot + (s.y - o.y) * s.ydot > 0.0
            });
            if away {
                return tau + k;
            }
        }
        k += BEYOND_STEP;
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed-form velocity and acceleration of the unicycle reference
    /// match central differences of its position and velocity.
    #[test]
    fn the_time_scaled_reference_matches_finite_differences() {
        let circle = UnicycleReference {
            x0: 1.0,
            y0: -2.0,
            theta0: 0.3,
            v: 2.0,
            omega: 0.4,
        };
        let tr = TimeScaled {
            base: circle,
            rate: 0.7,
            stop: Some(Stop { at: 3.0, over: 4.0 }),
        };
        let h = 1e-5;
        for t in [0.5, 3.5, 5.0, 6.9, 8.0] {
            let (a, b, c) = (tr.sample(t - h), tr.sample(t), tr.sample(t + h));
            assert!(((c.x - a.x) / (2.0 * h) - b.xdot).abs() < 1e-7, "{t}");
            assert!(((c.y - a.y) / (2.0 * h) - b.ydot).abs() < 1e-7, "{t}");
            assert!(
                ((c.xdot - a.xdot) / (2.0 * h) - b.xddot).abs() < 1e-6,
                "{t}"
            );
            assert!(
                ((c.ydot - a.ydot) / (2.0 * h) - b.yddot).abs() < 1e-6,
                "{t}"
            );
        }
        let (end, later) = (tr.sample(7.0), tr.sample(30.0));
        assert_eq!(
            (end.x, end.y, end.xdot, end.ydot),
            (later.x, later.y, 0.0, 0.0)
        );
    }

    #[test]
    fn velocity_and_acceleration_match_finite_differences() {
        let c = UnicycleReference {
            x0: 1.0,
            y0: -2.0,
            theta0: 0.3,
            v: 2.0,
            omega: 0.2,
        };
        let h = 1e-5;
        for t in [0.0, 1.0, 7.5, 30.0] {
            let (a, b, m) = (c.sample(t - h), c.sample(t + h), c.sample(t));
            let fd = |p: f64, q: f64| (q - p) / (2.0 * h);
            assert!((fd(a.x, b.x) - m.xdot).abs() < 1e-8);
            assert!((fd(a.y, b.y) - m.ydot).abs() < 1e-8);
            assert!((fd(a.xdot, b.xdot) - m.xddot).abs() < 1e-8);
            assert!((fd(a.ydot, b.ydot) - m.yddot).abs() < 1e-8);
        }
    }

    proptest::proptest! {
        /// The laws take a sine and a cosine of one angle from
        /// `libm::sincos`, and the committed results were computed with
        /// `libm::sin` and `libm::cos`: the two give the same bits, for any
        /// bits of the angle (a `libm` upgrade that broke this would move
        /// every committed result).
        #[test]
        fn libm_sincos_is_sin_and_cos_bit_for_bit(
            x in proptest::prop_oneof![
                proptest::num::f64::ANY,
                -10.0..10.0f64,
                -1e-7..1e-7f64,
                -1e9..1e9f64,
            ],
        ) {
            let (s, c) = libm::sincos(x);
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            proptest::prop_assert!(same(s, libm::sin(x)) && same(c, libm::cos(x)), "{}", x);
        }
    }
}
