//! # avoidance-potential
//!
//! The avoidance potential of Cui et al. (section 4.1):
//!
//! - elliptical distance (eq 22) `d = √((x − x_o)²/α_c² + (y − y_o)²/β_c²)`;
//! - potential (eq 21) `V_ob = (min{0, (d² − L²)/(d² − l²)})²`;
//! - gradient (eqs 23–24) and Hessian (needed for the exact `θ̇_r` of eq 27);
//! - which region a point is in ([`Region`]);
//! - several obstacles, whose potentials add (beyond the paper).
//!
//! Eq 21 as printed is also zero *inside* the avoidance region (`d < l`
//! makes the ratio positive); this crate returns `+∞` there instead, the
//! value eq 48 relies on, and reports the point as a collision.
//!
//! `no_std`, no allocation.
//!
//! # Example
//!
//! ```
//! use avoidance_potential::{Obstacle, Region};
//! let ob = Obstacle::circle(8.0, 10.0, 2.0, 4.0)?; // the paper's: l = 2 m, L = 4 m
//! assert_eq!(ob.region(0.0, 0.0), Region::Outside);
//! assert_eq!(ob.value(0.0, 0.0), 0.0);
//! assert_eq!(ob.region(8.0, 7.0), Region::Detection);
//! assert!(ob.value(8.0, 7.99) > 1e3); // d → l⁺
//! assert_eq!(ob.region(8.0, 9.0), Region::Avoidance);
//! # Ok::<(), avoidance_potential::PotentialError>(())
//! ```

#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

use core::fmt;

/// Errors of `avoidance-potential`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PotentialError {
    /// `L > l > 0` does not hold.
    InvalidRadii {
        /// Avoidance radius l.
        l: f64,
        /// Detection radius L.
        big_l: f64,
    },
    /// An ellipse coefficient α_c or β_c that is not > 0.
    InvalidShape {
        /// α_c.
        alpha_c: f64,
        /// β_c.
        beta_c: f64,
    },
    /// A non-finite obstacle position or query point.
    NonFinite(&'static str),
    /// The query point is inside the avoidance region (`d ≤ l`): a
    /// collision, where the potential is infinite and has no gradient.
    Collision {
        /// The elliptical distance.
        distance: f64,
    },
}

impl fmt::Display for PotentialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PotentialError::InvalidRadii { l, big_l } => {
                write!(f, "radii must satisfy L > l > 0, got l = {l}, L = {big_l}")
            }
            PotentialError::InvalidShape { alpha_c, beta_c } => write!(
                f,
                "ellipse coefficients must be > 0, got alpha_c = {alpha_c}, beta_c = {beta_c}"
            ),
            PotentialError::NonFinite(w) => write!(f, "{w} is NaN or infinite"),
            PotentialError::Collision { distance } => write!(
                f,
                "point is inside the avoidance region (distance {distance} <= l): collision"
            ),
        }
    }
}

impl core::error::Error for PotentialError {}

/// Which region a point is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// `d ≥ L`: the potential and its gradient are zero; tracking.
    Outside,
    /// `l < d < L`: avoidance acts.
    Detection,
    /// `d ≤ l`: a collision.
    Avoidance,
}

/// One static obstacle with its avoidance (`l`) and detection (`L`) radii
/// and ellipse coefficients `α_c`, `β_c` (eq 22).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Obstacle {
    /// x_o.
    pub x: f64,
    /// y_o.
    pub y: f64,
    /// Avoidance radius l.
    pub l: f64,
    /// Detection radius L.
    pub big_l: f64,
    /// α_c.
    pub alpha_c: f64,
    /// β_c.
    pub beta_c: f64,
}

/// The gradient `[∂V/∂x, ∂V/∂y]`.
pub type Gradient = [f64; 2];
/// The Hessian `[[V_xx, V_xy], [V_xy, V_yy]]`.
pub type Hessian = [[f64; 2]; 2];

impl Obstacle {
    /// A validated obstacle.
    ///
    /// # Errors
    ///
    /// [`PotentialError::InvalidRadii`] unless `L > l > 0`,
    /// [`PotentialError::InvalidShape`] unless `α_c, β_c > 0`,
    /// [`PotentialError::NonFinite`] for a non-finite position.
    pub fn new(
        x: f64,
        y: f64,
        l: f64,
        big_l: f64,
        alpha_c: f64,
        beta_c: f64,
    ) -> Result<Self, PotentialError> {
        let o = Self {
            x,
            y,
            l,
            big_l,
            alpha_c,
            beta_c,
        };
        o.validate()?;
        Ok(o)
    }

    /// A circular obstacle (`α_c = β_c = 1`).
    ///
    /// # Errors
    ///
    /// As [`new`](Self::new).
    pub fn circle(x: f64, y: f64, l: f64, big_l: f64) -> Result<Self, PotentialError> {
        Self::new(x, y, l, big_l, 1.0, 1.0)
    }

    /// Check the invariants.
    ///
    /// # Errors
    ///
    /// As [`new`](Self::new).
    pub fn validate(&self) -> Result<(), PotentialError> {
        if !(self.x.is_finite() && self.y.is_finite()) {
            return Err(PotentialError::NonFinite("obstacle position"));
        }
        if !(self.l.is_finite() && self.big_l.is_finite() && self.l > 0.0 && self.big_l > self.l) {
            return Err(PotentialError::InvalidRadii {
                l: self.l,
                big_l: self.big_l,
            });
        }
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(self.alpha_c) && ok(self.beta_c)) {
            return Err(PotentialError::InvalidShape {
                alpha_c: self.alpha_c,
                beta_c: self.beta_c,
            });
        }
        Ok(())
    }

    /// `d²` of eq 22.
    pub fn distance_squared(&self, x: f64, y: f64) -> f64 {
        let dx = (x - self.x) / self.alpha_c;
        let dy = (y - self.y) / self.beta_c;
        dx * dx + dy * dy
    }

    /// The elliptical distance `d_ro` of eq 22.
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        sqrt(self.distance_squared(x, y))
    }

    /// The smallest elliptical distance `d_ro` (eq 22) over the straight
    /// segment from `(ax, ay)` to `(bx, by)`, in closed form: in the
    /// coordinates scaled by `α_c`, `β_c`, `d²` is a quadratic along the
    /// segment, minimised at its clamped vertex. A discrete step can then not
    /// jump across the avoidance region unseen.
    ///
    /// # Example
    ///
    /// ```
    /// use avoidance_potential::Obstacle;
    /// let o = Obstacle::circle(0.0, 0.0, 1.0, 2.0)?;
    /// // Both end points are 3 m away, but the segment passes through the centre.
    /// assert_eq!(o.segment_distance(-3.0, 0.0, 3.0, 0.0), 0.0);
    /// assert_eq!(o.segment_distance(-3.0, 2.0, 3.0, 2.0), 2.0);
    /// # Ok::<(), avoidance_potential::PotentialError>(())
    /// ```
    ///
    /// # References
    ///
    /// Eq 22 of Cui et al.
    pub fn segment_distance(&self, ax: f64, ay: f64, bx: f64, by: f64) -> f64 {
        let (px, py) = ((ax - self.x) / self.alpha_c, (ay - self.y) / self.beta_c);
        let (dx, dy) = ((bx - ax) / self.alpha_c, (by - ay) / self.beta_c);
        let dd = dx * dx + dy * dy;
        let t = if dd > 0.0 {
            (-(px * dx + py * dy) / dd).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (qx, qy) = (px + t * dx, py + t * dy);
        sqrt(qx * qx + qy * qy)
    }

    /// The region of `(x, y)`.
    pub fn region(&self, x: f64, y: f64) -> Region {
        let d2 = self.distance_squared(x, y);
        if d2 <= self.l * self.l {
            Region::Avoidance
        } else if d2 < self.big_l * self.big_l {
            Region::Detection
        } else {
            Region::Outside
        }
    }

    /// `V_ob` (eq 21): 0 for `d ≥ L`, `((d² − L²)/(d² − l²))²` for
    /// `l < d < L`, `+∞` for `d ≤ l` (see the crate docs) and for NaN input.
    pub fn value(&self, x: f64, y: f64) -> f64 {
        let d2 = self.distance_squared(x, y);
        let (l2, big2) = (self.l * self.l, self.big_l * self.big_l);
        if d2.is_nan() || d2 <= l2 {
            return f64::INFINITY;
        }
        if d2 >= big2 {
            return 0.0;
        }
        let g = (d2 - big2) / (d2 - l2);
        g * g
    }

    /// The gradient of eqs 23–24:
    /// `∂V/∂x = 4 (L² − l²)(d² − L²) / (α_c² (d² − l²)³) · (x − x_o)`, and the
    /// same with `β_c`, `y`; zero outside the detection region.
    ///
    /// # Errors
    ///
    /// [`PotentialError::Collision`] for `d ≤ l`, [`PotentialError::NonFinite`]
    /// for a NaN/∞ point.
    pub fn gradient(&self, x: f64, y: f64) -> Result<Gradient, PotentialError> {
        let (c, _) = self.coefficients(x, y)?;
        Ok([
            c * (x - self.x) / (self.alpha_c * self.alpha_c),
            c * (y - self.y) / (self.beta_c * self.beta_c),
        ])
    }

    /// The Hessian of `V_ob`.
    ///
    /// With `u = d²` and `c(u) = 4 (L² − l²)(u − L²)/(u − l²)³`, the gradient
    /// is `[c (x − x_o)/α_c², c (y − y_o)/β_c²]`, and
    /// `∂c/∂u = 4 (L² − l²)(−2u + 3L² − l²)/(u − l²)⁴`, `∂u/∂x = 2 (x − x_o)/α_c²`.
    ///
    /// # Errors
    ///
    /// As [`gradient`](Self::gradient).
    pub fn hessian(&self, x: f64, y: f64) -> Result<Hessian, PotentialError> {
        let (c, dc) = self.coefficients(x, y)?;
        let (a2, b2) = (self.alpha_c * self.alpha_c, self.beta_c * self.beta_c);
        let (px, py) = ((x - self.x) / a2, (y - self.y) / b2);
        // ∂u/∂x = 2 px, ∂u/∂y = 2 py.
        let hxx = c / a2 + dc * 2.0 * px * px;
        let hyy = c / b2 + dc * 2.0 * py * py;
        let hxy = dc * 2.0 * px * py;
        Ok([[hxx, hxy], [hxy, hyy]])
    }

    /// `(c(u), ∂c/∂u)` at the point, zero outside the detection region.
    fn coefficients(&self, x: f64, y: f64) -> Result<(f64, f64), PotentialError> {
        if !(x.is_finite() && y.is_finite()) {
            return Err(PotentialError::NonFinite("query point"));
        }
        let u = self.distance_squared(x, y);
        let (l2, big2) = (self.l * self.l, self.big_l * self.big_l);
        if u <= l2 {
            return Err(PotentialError::Collision { distance: sqrt(u) });
        }
        if u >= big2 {
            return Ok((0.0, 0.0));
        }
        let k = 4.0 * (big2 - l2);
        let w = u - l2;
        let c = k * (u - big2) / (w * w * w);
        let dc = k * (-2.0 * u + 3.0 * big2 - l2) / (w * w * w * w);
        Ok((c, dc))
    }
}

/// Several obstacles: their potentials, gradients and Hessians add.
///
/// # Example
///
/// ```
/// use avoidance_potential::{Obstacle, Obstacles, Region};
/// let obs = [Obstacle::circle(0.0, 0.0, 1.0, 2.0)?, Obstacle::circle(3.0, 0.0, 1.0, 2.0)?];
/// let field = Obstacles(&obs);
/// assert_eq!(field.region(1.5, 0.0), Region::Detection);
/// let g = field.gradient(1.5, 0.0)?;
/// assert!(g[0].abs() < 1e-12); // symmetric between the two
/// # Ok::<(), avoidance_potential::PotentialError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Obstacles<'a>(pub &'a [Obstacle]);

impl Obstacles<'_> {
    /// `Σ V_ob`.
    pub fn value(&self, x: f64, y: f64) -> f64 {
        self.0.iter().map(|o| o.value(x, y)).sum()
    }

    /// `Σ ∇V_ob`.
    ///
    /// # Errors
    ///
    /// [`PotentialError::Collision`] if any obstacle is hit.
    pub fn gradient(&self, x: f64, y: f64) -> Result<Gradient, PotentialError> {
        let mut g = [0.0; 2];
        for o in self.0 {
            let gi = o.gradient(x, y)?;
            g[0] += gi[0];
            g[1] += gi[1];
        }
        Ok(g)
    }

    /// `Σ ∇²V_ob`.
    ///
    /// # Errors
    ///
    /// [`PotentialError::Collision`] if any obstacle is hit.
    pub fn hessian(&self, x: f64, y: f64) -> Result<Hessian, PotentialError> {
        let mut h = [[0.0; 2]; 2];
        for o in self.0 {
            let hi = o.hessian(x, y)?;
            for (r, row) in h.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v += hi[r][c];
                }
            }
        }
        Ok(h)
    }

    /// The most severe region over all obstacles (avoidance > detection >
    /// outside).
    pub fn region(&self, x: f64, y: f64) -> Region {
        let mut worst = Region::Outside;
        for o in self.0 {
            match o.region(x, y) {
                Region::Avoidance => return Region::Avoidance,
                Region::Detection => worst = Region::Detection,
                Region::Outside => {}
            }
        }
        worst
    }

    /// The smallest `d_ro − l` over all obstacles (the clearance to the
    /// nearest avoidance boundary, in elliptical-distance units), and its
    /// obstacle index; `None` without obstacles.
    pub fn clearance(&self, x: f64, y: f64) -> Option<(usize, f64)> {
        self.0
            .iter()
            .enumerate()
            .map(|(i, o)| (i, o.distance(x, y) - o.l))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// The square root, correctly rounded, encoded for the target CPU, as
/// `ukf_core::math::sqrt` (this crate stays a leaf): libm's x86 `sqrt` is
/// inline assembly emitting the legacy SSE `sqrtsd`, which in an AVX build
/// (`-C target-cpu=native`) paid a transition on every distance
/// (`docs/performance.md`). Every path gives the same bits.
#[inline]
fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(all(not(feature = "std"), target_arch = "x86_64"))]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_sd, _mm_sqrt_pd};
        // SAFETY: SSE2 is part of the x86-64 baseline; no memory is touched.
        unsafe { _mm_cvtsd_f64(_mm_sqrt_pd(_mm_set_sd(x))) }
    }
    #[cfg(all(not(feature = "std"), not(target_arch = "x86_64")))]
    {
        libm::sqrt(x)
    }
}

#[cfg(test)]
mod tests {
    /// The square root gives libm's bits (both are correctly rounded), so
    /// the switch away from libm's assembly moved no result.
    #[test]
    fn the_square_root_is_libms_bit_for_bit() {
        let mut x = 1e-300_f64;
        while x < 1e300 {
            for y in [x, x * 1.000_000_1, x * 3.7, x * 9.999] {
                assert_eq!(super::sqrt(y).to_bits(), libm::sqrt(y).to_bits(), "{y}");
            }
            x *= 7.3;
        }
        assert!(super::sqrt(-1.0).is_nan());
    }
}
