//! Terrain: slip that depends on where the robot is.
//!
//! The paper's experiments (section 5.2) make the wheels slip "by laying
//! sand on the ground" at a place. A [`Patch`] is such a place: a circle or
//! a polygon with its own [`SlipProfile`] (constant or a profile of time,
//! with its own noise). [`Terrain`] picks the slip at a position: the first
//! patch that contains it, else the base profile.

use alloc::vec::Vec;

use rand::Rng;

use crate::error::SlipError;
use crate::params::SlipParams;
use crate::profile::SlipProfile;

/// The outline of a patch.
///
/// # Example
///
/// ```
/// use wmr_slip::Shape;
/// let sand = Shape::Circle { x: 2.5, y: 2.5, radius: 0.5 };
/// assert!(sand.contains(2.6, 2.4) && !sand.contains(3.1, 2.5));
/// let square = Shape::Polygon { points: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] };
/// assert!((square.area() - 1.0).abs() < 1e-15 && square.contains(0.5, 0.5));
/// ```
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)
)]
#[non_exhaustive]
pub enum Shape {
    /// A disc of centre `(x, y)` (m) and `radius` (m); its boundary is
    /// inside.
    Circle {
        /// Centre x (m).
        x: f64,
        /// Centre y (m).
        y: f64,
        /// Radius (m).
        radius: f64,
    },
    /// A simple polygon through `points` (m), in either orientation, closed
    /// implicitly; containment by the even–odd rule (a point exactly on an
    /// edge may fall on either side).
    Polygon {
        /// The vertices `[x, y]`.
        points: Vec<[f64; 2]>,
    },
}

impl Shape {
    /// The enclosed area (m²); the shoelace formula for a polygon.
    pub fn area(&self) -> f64 {
        match self {
            Shape::Circle { radius, .. } => core::f64::consts::PI * radius * radius,
            Shape::Polygon { points } => {
                let n = points.len();
                let twice: f64 = (0..n)
                    .map(|i| {
                        let (a, b) = (points[i], points[(i + 1) % n]);
                        a[0] * b[1] - b[0] * a[1]
                    })
                    .sum();
                0.5 * libm::fabs(twice)
            }
        }
    }

    /// Whether `(x, y)` is inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Circle {
                x: cx,
                y: cy,
                radius,
            } => {
                let (dx, dy) = (x - cx, y - cy);
                dx * dx + dy * dy <= radius * radius
            }
            Shape::Polygon { points } => {
                let n = points.len();
                let mut inside = false;
                let mut j = n.wrapping_sub(1);
                for i in 0..n {
                    let (a, b) = (points[i], points[j]);
                    if (a[1] > y) != (b[1] > y)
                        && x < (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]) + a[0]
                    {
                        inside = !inside;
                    }
                    j = i;
                }
                inside
            }
        }
    }

    /// Check finite coordinates and a positive area.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidTerrain`]: a non-finite coordinate, a radius
    /// ≤ 0, fewer than three vertices, or a polygon of zero area.
    pub fn validate(&self) -> Result<(), SlipError> {
        match self {
            Shape::Circle { x, y, radius } => {
                if !(x.is_finite() && y.is_finite()) {
                    return Err(SlipError::InvalidTerrain("circle centre must be finite"));
                }
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(SlipError::InvalidTerrain(
                        "circle radius must be finite and > 0 (a patch needs an area)",
                    ));
                }
            }
            Shape::Polygon { points } => {
                if points.len() < 3 {
                    return Err(SlipError::InvalidTerrain(
                        "a polygon needs at least three vertices (a patch needs an area)",
                    ));
                }
                if points.iter().flatten().any(|v| !v.is_finite()) {
                    return Err(SlipError::InvalidTerrain("polygon vertices must be finite"));
                }
            }
        }
        let a = self.area();
        if !(a.is_finite() && a > 0.0) {
            return Err(SlipError::InvalidTerrain(
                "the patch has no area (collinear or repeated vertices)",
            ));
        }
        Ok(())
    }

    /// A closed outline of the shape (for plots): 121 points on a circle,
    /// the vertices and the first again for a polygon.
    pub fn outline(&self) -> Vec<(f64, f64)> {
        match self {
            Shape::Circle { x, y, radius } => (0..=120)
                .map(|k| {
                    let a = k as f64 * core::f64::consts::TAU / 120.0;
                    (x + radius * libm::cos(a), y + radius * libm::sin(a))
                })
                .collect(),
            Shape::Polygon { points } => points
                .iter()
                .chain(points.first())
                .map(|p| (p[0], p[1]))
                .collect(),
        }
    }
}

/// A region of the ground with its own slip (for example sand).
///
/// # Example
///
/// ```
/// use wmr_slip::{Patch, Shape, SlipParams, SlipProfile};
/// let sand = Patch {
///     name: "sand".into(),
///     shape: Shape::Circle { x: 2.5, y: 2.5, radius: 0.5 },
///     slip: SlipProfile::constant(SlipParams { i_l: 0.15, i_r: 0.15, delta: 0.1 }),
/// };
/// assert!(sand.validate().is_ok());
/// ```
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Patch {
    /// A label (for plots and messages).
    #[cfg_attr(feature = "serde", serde(default))]
    pub name: alloc::string::String,
    /// Where the patch is.
    pub shape: Shape,
    /// The slip inside it, as a profile of absolute time, with its own
    /// noise.
    pub slip: SlipProfile,
}

impl Patch {
    /// Validate the shape and the slip profile.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidTerrain`], [`SlipError::InvalidProfile`].
    pub fn validate(&self) -> Result<(), SlipError> {
        self.shape.validate()?;
        self.slip.validate()
    }
}

/// The slip everywhere: the first [`Patch`] containing the position, else
/// the base profile.
///
/// # Example
///
/// ```
/// use rand::SeedableRng;
/// use wmr_slip::{Patch, Shape, SlipParams, SlipProfile, Terrain};
/// let base = SlipProfile::constant(SlipParams::NONE);
/// let sand = Patch {
///     name: "sand".into(),
///     shape: Shape::Circle { x: 2.5, y: 2.5, radius: 0.5 },
///     slip: SlipProfile::constant(SlipParams { i_l: 0.15, i_r: 0.15, delta: 0.1 }),
/// };
/// let patches = [sand];
/// let ground = Terrain { base: &base, patches: &patches };
/// assert_eq!(ground.nominal(1.0, 2.5, 2.5).i_l, 0.15);
/// assert_eq!(ground.nominal(1.0, 0.0, 0.0), SlipParams::NONE);
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// assert_eq!(ground.sample(1.0, 2.5, 2.5, &mut rng).delta, 0.1);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Terrain<'a> {
    /// The slip outside every patch.
    pub base: &'a SlipProfile,
    /// The patches; the first that contains a position wins.
    pub patches: &'a [Patch],
}

impl Terrain<'_> {
    /// The profile in force at `(x, y)`.
    pub fn profile_at(&self, x: f64, y: f64) -> &SlipProfile {
        self.patches
            .iter()
            .find(|p| p.shape.contains(x, y))
            .map_or(self.base, |p| &p.slip)
    }

    /// Index of the patch containing `(x, y)`, if any.
    pub fn patch_at(&self, x: f64, y: f64) -> Option<usize> {
        self.patches.iter().position(|p| p.shape.contains(x, y))
    }

    /// The noise-free slip at time `t` and position `(x, y)`.
    pub fn nominal(&self, t: f64, x: f64, y: f64) -> SlipParams {
        self.profile_at(x, y).nominal(t)
    }

    /// The slip with the noise of the profile in force (three draws from
    /// `rng` whatever the profile, as [`SlipProfile::sample`]).
    pub fn sample<R: Rng + ?Sized>(&self, t: f64, x: f64, y: f64, rng: &mut R) -> SlipParams {
        self.profile_at(x, y).sample(t, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::{Profile, SlipNoise};
    use alloc::vec;
    use rand::SeedableRng;

    fn sand() -> Patch {
        Patch {
            name: "sand".into(),
            shape: Shape::Polygon {
                points: vec![[1.0, -1.0], [3.0, -1.0], [3.0, 1.0], [1.0, 1.0]],
            },
            slip: SlipProfile {
                i_l: Profile::constant(0.2),
                i_r: Profile::constant(0.1),
                delta: Profile::Sinusoid {
                    offset: 0.0,
                    amplitude: 0.05,
                    omega: 1.0,
                    phase: 0.0,
                },
                noise: None,
            },
        }
    }

    #[test]
    fn a_robot_crossing_a_patch_sees_exactly_its_slip_inside_and_the_base_outside() {
        let base = SlipProfile::constant(SlipParams {
            i_l: 0.01,
            i_r: -0.01,
            delta: 0.0,
        });
        let patches = [sand()];
        let ground = Terrain {
            base: &base,
            patches: &patches,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // Along the x axis at 1 m/s: inside for 1 ≤ x ≤ 3.
        for k in 0..=400 {
            let t = k as f64 * 0.01;
            let x = t;
            let s = ground.sample(t, x, 0.0, &mut rng);
            if x == 1.0 || x == 3.0 {
                continue; // on the polygon's edge: either side (documented)
            }
            let expect = if (1.0..=3.0).contains(&x) {
                SlipParams {
                    i_l: 0.2,
                    i_r: 0.1,
                    delta: 0.05 * libm::sin(t),
                }
            } else {
                base.nominal(t)
            };
            assert_eq!(s, expect, "t = {t}, x = {x}");
        }
    }

    #[test]
    fn the_first_patch_wins_and_the_patch_noise_is_its_own() {
        let base = SlipProfile::constant(SlipParams::NONE);
        let mut noisy = sand();
        noisy.slip.noise = Some(SlipNoise {
            std: 0.01,
            clip: 0.02,
        });
        let inner = Patch {
            name: "inner".into(),
            shape: Shape::Circle {
                x: 2.0,
                y: 0.0,
                radius: 0.1,
            },
            slip: SlipProfile::constant(SlipParams {
                i_l: 0.3,
                i_r: 0.3,
                delta: 0.0,
            }),
        };
        let patches = [inner, noisy];
        let g = Terrain {
            base: &base,
            patches: &patches,
        };
        assert_eq!(g.patch_at(2.0, 0.0), Some(0));
        assert_eq!(g.patch_at(1.5, 0.0), Some(1));
        assert_eq!(g.patch_at(0.0, 0.0), None);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let s = g.sample(0.0, 1.5, 0.0, &mut rng);
        assert!(s.i_l != 0.2 && (s.i_l - 0.2).abs() <= 0.02);
        assert_eq!(g.sample(0.0, 0.0, 0.0, &mut rng), SlipParams::NONE);
    }

    #[test]
    fn patches_without_area_are_rejected() {
        let line = Shape::Polygon {
            points: vec![[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],
        };
        assert!(matches!(line.validate(), Err(SlipError::InvalidTerrain(_))));
        let two = Shape::Polygon {
            points: vec![[0.0, 0.0], [1.0, 1.0]],
        };
        assert!(two.validate().is_err());
        for radius in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let c = Shape::Circle {
                x: 0.0,
                y: 0.0,
                radius,
            };
            assert!(c.validate().is_err(), "radius {radius}");
        }
        assert!(sand().validate().is_ok());
    }

    #[test]
    fn polygon_containment_matches_a_triangle_by_barycentric_coordinates() {
        // An independent test of the even–odd rule: barycentric signs.
        let (a, b, c) = ([0.0, 0.0], [4.0, 1.0], [1.0, 3.0]);
        let tri = Shape::Polygon {
            points: vec![a, b, c],
        };
        let cross = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
            (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
        };
        for i in 0..50 {
            for j in 0..50 {
                let p = [i as f64 * 0.1 - 0.3, j as f64 * 0.1 - 0.3];
                let (d1, d2, d3) = (cross(a, b, p), cross(b, c, p), cross(c, a, p));
                if d1.abs() < 1e-9 || d2.abs() < 1e-9 || d3.abs() < 1e-9 {
                    continue; // on an edge: either answer
                }
                let inside = (d1 > 0.0) == (d2 > 0.0) && (d2 > 0.0) == (d3 > 0.0);
                assert_eq!(tri.contains(p[0], p[1]), inside, "{p:?}");
            }
        }
        assert!((tri.area() - 5.5).abs() < 1e-12);
    }
}
