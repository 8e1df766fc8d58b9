//! How the estimated slip may change between two filter steps
//! ([`SlipDynamics`]), and the bounds that keep it physical
//! ([`SlipBounds`]).
//!
//! The paper models the slip states as a random walk with a fixed
//! per-step noise (eq 10). On a real robot that makes the slip drift
//! whenever it is unobservable: standing still, the wheels do not turn,
//! nothing in the pose readings depends on the slip, and the filter's
//! slip variance still grows every step. Slip is a property of the wheels
//! rolling on the ground, so the dynamics here let it change with the
//! distance the wheels roll ([`wheel_travel`]), not with time.

use nalgebra::{SMatrix, SVector};

use crate::params::{Robot, SlipParams};

/// The distance the wheels roll over one step, `d = r (|ω_L| + |ω_R|) dt / 2`
/// (m): the mean of the two wheels' arcs. It is positive whenever either
/// wheel turns, also when the robot turns on the spot.
///
/// # Example
///
/// ```
/// use wmr_slip::{wheel_travel, Robot};
/// assert_eq!(wheel_travel(&Robot::PAPER, [8.0, 8.0], 0.1), 0.1);
/// assert_eq!(wheel_travel(&Robot::PAPER, [-8.0, 8.0], 0.1), 0.1);
/// assert_eq!(wheel_travel(&Robot::PAPER, [0.0, 0.0], 0.1), 0.0);
/// ```
pub fn wheel_travel(robot: &Robot, wheels: [f64; 2], dt: f64) -> f64 {
    0.5 * robot.r * (wheels[0].abs() + wheels[1].abs()) * dt
}

/// The wheel speeds with a standstill deadband: both zero when the
/// wheels' mean surface speed `r (|ω_L| + |ω_R|) / 2` is below `threshold`
/// (m/s), as they are. Odometry that reads a small speed while the robot
/// stands still (an encoder or a velocity estimate with a bias) would
/// otherwise drive phantom motion that only a slip ratio near 1 explains.
///
/// # Example
///
/// ```
/// use wmr_slip::{standstill, Robot};
/// assert_eq!(standstill(&Robot::PAPER, [-0.2, -0.15], 0.03), [0.0, 0.0]);
/// assert_eq!(standstill(&Robot::PAPER, [0.4, 0.4], 0.03), [0.4, 0.4]);
/// assert_eq!(standstill(&Robot::PAPER, [-0.2, -0.15], 0.0), [-0.2, -0.15]);
/// ```
pub fn standstill(robot: &Robot, wheels: [f64; 2], threshold: f64) -> [f64; 2] {
    if wheel_travel(robot, wheels, 1.0) < threshold {
        [0.0, 0.0]
    } else {
        wheels
    }
}

/// How the slip states evolve in the filter's process model (eq 10 and
/// its alternatives). `q` is the diagonal of the process noise the
/// scenario gives the slip states.
///
/// # Example
///
/// ```
/// use wmr_slip::SlipDynamics;
/// // Standing still (no wheel travel), only the paper's random walk drifts.
/// assert_eq!(SlipDynamics::RandomWalk.noise_factor(0.0), 1.0);
/// assert_eq!(SlipDynamics::Travel.noise_factor(0.0), 0.0);
/// let gm = SlipDynamics::GaussMarkov { length: 20.0 };
/// assert_eq!(gm.noise_factor(0.0), 0.0);
/// assert_eq!(gm.decay(0.0), 1.0);
/// // For a short travel d, Gauss–Markov noise is the travel random walk's.
/// assert!((gm.noise_factor(1e-4) - 1e-4).abs() < 1e-9);
/// ```
///
/// # References
///
/// - Cui et al., eq 10 (the random walk).
/// - A. Gelb (ed.), *Applied Optimal Estimation*, MIT Press 1974, §3.8
///   (the first-order Gauss–Markov process).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)
)]
#[non_exhaustive]
pub enum SlipDynamics {
    /// The paper's random walk (eq 10): `s_{k+1} = s_k + w_k`, `w_k ~ N(0,
    /// q)` every step, whatever the wheels do.
    RandomWalk,
    /// A random walk in the distance rolled: `w_k ~ N(0, q d_k)` with
    /// `d_k` the step's [`wheel_travel`], so `q` is a variance per metre.
    /// Nothing drifts while the wheels stand still.
    Travel,
    /// A first-order Gauss–Markov process in the distance rolled, reverting
    /// to the scenario's initial slip `s̄` over a correlation length `L`
    /// (m): `s_{k+1} = s̄ + φ (s_k − s̄)`, `φ = e^{−d_k/L}`, with noise
    /// `q (L/2)(1 − φ²)`, so that `q` is the variance per metre of short
    /// travels (as in [`Travel`](Self::Travel)) and the stationary variance
    /// is `q L / 2`.
    GaussMarkov {
        /// The correlation length `L` (m), > 0; omitted:
        /// [`DEFAULT_LENGTH`](SlipDynamics::DEFAULT_LENGTH).
        #[cfg_attr(feature = "serde", serde(default = "default_length"))]
        length: f64,
    },
}

#[cfg(feature = "serde")]
fn default_length() -> f64 {
    SlipDynamics::DEFAULT_LENGTH
}

impl Default for SlipDynamics {
    /// The library default (chosen by measurement, `docs/reproduction.md`
    /// R27): the Gauss–Markov slip with the default length.
    fn default() -> Self {
        SlipDynamics::GaussMarkov {
            length: Self::DEFAULT_LENGTH,
        }
    }
}

impl SlipDynamics {
    /// The default correlation length of the Gauss–Markov slip (m).
    pub const DEFAULT_LENGTH: f64 = 50.0;

    /// The correlation length, if the slip reverts.
    pub fn length(&self) -> Option<f64> {
        match *self {
            SlipDynamics::RandomWalk | SlipDynamics::Travel => None,
            SlipDynamics::GaussMarkov { length } => Some(length),
        }
    }

    /// How much of the slip's offset from its mean survives a travel of
    /// `d` metres: `φ = e^{−d/L}` (1 for the random walks).
    pub fn decay(&self, d: f64) -> f64 {
        match self.length() {
            Some(l) => libm::exp(-d / l),
            None => 1.0,
        }
    }

    /// The factor on the scenario's slip noise `q` for a step that rolls
    /// `d` metres: 1 (random walk), `d` (travel), `(L/2)(1 − e^{−2d/L})`
    /// (Gauss–Markov).
    pub fn noise_factor(&self, d: f64) -> f64 {
        match (self, self.length()) {
            (SlipDynamics::RandomWalk, _) => 1.0,
            (_, Some(l)) => -0.5 * l * libm::expm1(-2.0 * d / l),
            (_, None) => d,
        }
    }

    /// Whether the dynamics are the paper's (the filter's `Q` is used as
    /// it is, every step).
    pub fn is_random_walk(&self) -> bool {
        matches!(self, SlipDynamics::RandomWalk)
    }

    /// The slip after a step that rolled `d` metres, reverting towards
    /// `mean` (unchanged for the random walks).
    pub fn advance(&self, slip: [f64; 3], mean: [f64; 3], d: f64) -> [f64; 3] {
        if self.length().is_none() {
            return slip;
        }
        let phi = self.decay(d);
        core::array::from_fn(|i| mean[i] + phi * (slip[i] - mean[i]))
    }
}

/// Bounds that keep the estimated slip physical: both slip ratios in
/// `[−ratio_max, ratio_max]` and `|δ| ≤ delta_max`.
///
/// Kept by estimate projection (Simon 2010, §2.3): after every prediction
/// and update, a mean outside the bounds is moved onto them by the
/// projection that is closest in the metric of the filter's own covariance
/// (`W = P⁻¹`), `x̃ = x − P Aᵀ (A P Aᵀ)⁻¹ (A x − c)` over the active
/// bounds, so the pose moves with the slip as their correlation says; the
/// covariance is kept.
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use wmr_slip::SlipBounds;
/// let b = SlipBounds::default();
/// let mut x = SVector::<f64, 6>::from([0.0, 0.0, 0.0, 1.3, 0.1, 0.0]);
/// let p = SMatrix::<f64, 6, 6>::identity();
/// assert!(b.project(&mut x, &p));
/// assert_eq!(x[3], b.ratio_max);
/// assert!(!b.project(&mut x, &p)); // inside: nothing to do
/// ```
///
/// # References
///
/// - D. Simon, "Kalman filtering with state constraints: a survey of
///   linear and nonlinear algorithms", IET Control Theory & Applications
///   4(8), 2010.
/// - Cui et al., Assumption 1 (`i < 1`) and Assumption 2 (`|α| < π/2`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct SlipBounds {
    /// The largest |i_L|, |i_R| (in (0, 1)); the default 0.9.
    pub ratio_max: f64,
    /// The largest |δ| (> 0); the default 1 (α = 45°).
    pub delta_max: f64,
}

impl Default for SlipBounds {
    fn default() -> Self {
        Self {
            ratio_max: 0.9,
            delta_max: 1.0,
        }
    }
}

/// The slip states' indices in the joint state, with their bounds' kind.
const SLIP_STATES: [(usize, bool); 3] = [(3, true), (4, true), (5, false)];

impl SlipBounds {
    /// The bound on state `i` (3, 4: a ratio; 5: δ).
    fn limit(&self, ratio: bool) -> f64 {
        if ratio {
            self.ratio_max
        } else {
            self.delta_max
        }
    }

    /// Whether the slip of `x` is within the bounds.
    pub fn contains(&self, x: &SVector<f64, 6>) -> bool {
        SLIP_STATES
            .iter()
            .all(|&(i, ratio)| x[i].abs() <= self.limit(ratio))
    }

    /// Whether slip parameters are within the bounds.
    pub fn contains_slip(&self, s: &SlipParams) -> bool {
        s.i_l.abs() <= self.ratio_max
            && s.i_r.abs() <= self.ratio_max
            && s.delta.abs() <= self.delta_max
    }

    /// Project the mean `x` onto the bounds in the metric `P⁻¹` (see the
    /// type's documentation); returns whether it moved. One bound at a
    /// time, each onto its face; a final clamp keeps every bound exactly
    /// against rounding and a covariance too ill-conditioned to use.
    pub fn project(&self, x: &mut SVector<f64, 6>, p: &SMatrix<f64, 6, 6>) -> bool {
        if self.contains(x) {
            return false;
        }
        for &(i, ratio) in &SLIP_STATES {
            let c = self.limit(ratio);
            let excess = x[i] - x[i].clamp(-c, c);
            if excess != 0.0 && p[(i, i)] > 0.0 && p[(i, i)].is_finite() {
                let gain = p.column(i) / p[(i, i)];
                *x -= gain * excess;
            }
        }
        for &(i, ratio) in &SLIP_STATES {
            let c = self.limit(ratio);
            x[i] = x[i].clamp(-c, c);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_markov_noise_keeps_the_stationary_variance() {
        // Variance recursion v' = φ² v + q (L/2)(1 − φ²) has the fixed
        // point q L / 2 for any step length.
        let gm = SlipDynamics::GaussMarkov { length: 8.0 };
        let q = 3e-3;
        for d in [1e-3, 0.05, 0.7, 5.0] {
            let phi = gm.decay(d);
            let v = q * 8.0 / 2.0;
            let next = phi * phi * v + q * gm.noise_factor(d);
            approx::assert_relative_eq!(next, v, max_relative = 1e-12);
        }
    }

    #[test]
    fn the_projection_moves_correlated_states_and_lands_on_the_bound() {
        let b = SlipBounds {
            ratio_max: 0.5,
            delta_max: 0.2,
        };
        let mut p = SMatrix::<f64, 6, 6>::identity();
        p[(0, 4)] = 0.5;
        p[(4, 0)] = 0.5;
        let mut x = SVector::<f64, 6>::from([1.0, 0.0, 0.0, 0.1, 0.9, -0.3]);
        assert!(b.project(&mut x, &p));
        assert_eq!(x[4], 0.5);
        assert_eq!(x[5], -0.2);
        // x moves by P[0,4]/P[4,4] times the excess of i_L.
        approx::assert_relative_eq!(x[0], 1.0 - 0.5 * 0.4, epsilon = 1e-15);
        assert_eq!(x[3], 0.1);
        assert!(b.contains(&x));
    }

    #[test]
    fn only_gauss_markov_reverts() {
        let s = [0.3, -0.2, 0.1];
        assert_eq!(SlipDynamics::Travel.advance(s, [0.0; 3], 10.0), s);
        let gm = SlipDynamics::GaussMarkov { length: 10.0 };
        let a = gm.advance(s, [0.0; 3], 10.0);
        approx::assert_relative_eq!(a[0], 0.3 * (-1.0f64).exp(), epsilon = 1e-15);
        assert_eq!(gm.advance(s, [0.0; 3], 0.0), s);
    }
}
