//! The potential against its closed forms: zero outside L, unbounded as
//! d → l⁺, gradient and Hessian against central finite differences.

use approx::assert_relative_eq;
use avoidance_potential::{Obstacle, Obstacles, PotentialError, Region};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

fn obstacle() -> impl Strategy<Value = Obstacle> {
    (
        -5.0..5.0f64,
        -5.0..5.0f64,
        0.3..2.0f64,
        1.2..3.0f64,
        0.5..2.0f64,
        0.5..2.0f64,
    )
        .prop_map(|(x, y, l, ratio, a, b)| Obstacle::new(x, y, l, l * ratio, a, b).unwrap())
}

/// A point strictly inside the detection region, away from both boundaries.
fn inside(o: &Obstacle, frac: f64, ang: f64) -> (f64, f64) {
    let d = o.l + (o.big_l - o.l) * frac;
    (
        o.x + o.alpha_c * d * ang.cos(),
        o.y + o.beta_c * d * ang.sin(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn gradient_matches_central_differences(o in obstacle(), frac in 0.1..0.9f64, ang in -3.2..3.2f64) {
        let (x, y) = inside(&o, frac, ang);
        let g = o.gradient(x, y).unwrap();
        let h = 1e-6 * o.l;
        let gx = (o.value(x + h, y) - o.value(x - h, y)) / (2.0 * h);
        let gy = (o.value(x, y + h) - o.value(x, y - h)) / (2.0 * h);
        let scale = g[0].abs().max(g[1].abs()).max(1.0);
        prop_assert!((g[0] - gx).abs() <= 1e-5 * scale, "{} vs {}", g[0], gx);
        prop_assert!((g[1] - gy).abs() <= 1e-5 * scale, "{} vs {}", g[1], gy);
    }

    #[test]
    fn hessian_matches_central_differences(o in obstacle(), frac in 0.1..0.9f64, ang in -3.2..3.2f64) {
        let (x, y) = inside(&o, frac, ang);
        let hs = o.hessian(x, y).unwrap();
        let h = 1e-6 * o.l;
        let gxp = o.gradient(x + h, y).unwrap();
        let gxm = o.gradient(x - h, y).unwrap();
        let gyp = o.gradient(x, y + h).unwrap();
        let gym = o.gradient(x, y - h).unwrap();
        let fd = [[(gxp[0] - gxm[0]) / (2.0 * h), (gyp[0] - gym[0]) / (2.0 * h)],
                  [(gxp[1] - gxm[1]) / (2.0 * h), (gyp[1] - gym[1]) / (2.0 * h)]];
        let scale = hs.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
        for r in 0..2 { for c in 0..2 {
            prop_assert!((hs[r][c] - fd[r][c]).abs() <= 1e-4 * scale, "H[{r}][{c}] {} vs {}", hs[r][c], fd[r][c]);
        }}
        prop_assert!((hs[0][1] - hs[1][0]).abs() <= 1e-12 * scale);
    }

    #[test]
    fn zero_outside_detection(o in obstacle(), extra in 0.0..10.0f64, ang in -3.2..3.2f64) {
        let d = o.big_l + extra;
        let (x, y) = (o.x + o.alpha_c * d * ang.cos(), o.y + o.beta_c * d * ang.sin());
        prop_assert_eq!(o.region(x, y), Region::Outside);
        prop_assert_eq!(o.value(x, y), 0.0);
        prop_assert_eq!(o.gradient(x, y).unwrap(), [0.0, 0.0]);
    }

    /// The closed-form segment distance is the minimum of `distance` over a
    /// dense sampling of the segment (an independent computation), and
    /// never more than either end point's.
    #[test]
    fn segment_distance_is_the_sampled_minimum(
        o in obstacle(), ax in -8.0..8.0f64, ay in -8.0..8.0f64, bx in -8.0..8.0f64, by in -8.0..8.0f64,
    ) {
        let closed = o.segment_distance(ax, ay, bx, by);
        let sampled = (0..=20_000)
            .map(|k| { let t = k as f64 / 20_000.0; o.distance(ax + t * (bx - ax), ay + t * (by - ay)) })
            .fold(f64::INFINITY, f64::min);
        prop_assert!(closed <= sampled + 1e-12, "{closed} > {sampled}");
        // The sampling is within half a sample spacing of the true minimum.
        let spacing = (bx - ax).hypot(by - ay) / 20_000.0 / o.alpha_c.min(o.beta_c);
        prop_assert!(sampled - closed <= spacing + 1e-12, "{closed} vs sampled {sampled}");
        prop_assert!(closed <= o.distance(ax, ay) + 1e-12 && closed <= o.distance(bx, by) + 1e-12);
    }
}

#[test]
fn grows_without_bound_towards_l() {
    let o = Obstacle::circle(8.0, 10.0, 2.0, 4.0).unwrap();
    let mut last = 0.0;
    for k in 1..12 {
        let eps = 10f64.powi(-k);
        let v = o.value(8.0 + 2.0 + eps, 10.0);
        assert!(v > last, "not increasing at eps = {eps}");
        last = v;
    }
    assert!(last > 1e20, "{last}");
    // Closed form at d = 3: ((9 − 16)/(9 − 4))² = 1.96.
    assert_relative_eq!(o.value(11.0, 10.0), 1.96, epsilon = 1e-12);
    // Eq 23 at d = 3 on the x axis: 4·12·(9−16)/(5³)·3 = −8.064.
    assert_relative_eq!(o.gradient(11.0, 10.0).unwrap()[0], -8.064, epsilon = 1e-12);
    // The gradient points towards the obstacle (V grows as the robot nears it).
    assert!(o.gradient(11.0, 10.0).unwrap()[0] < 0.0);
}

#[test]
fn collision_and_validation_are_typed() {
    let o = Obstacle::circle(0.0, 0.0, 2.0, 4.0).unwrap();
    assert_eq!(o.region(1.0, 1.0), Region::Avoidance);
    assert_eq!(o.value(1.0, 1.0), f64::INFINITY);
    assert!(matches!(
        o.gradient(1.0, 1.0),
        Err(PotentialError::Collision { .. })
    ));
    assert!(matches!(
        o.gradient(f64::NAN, 1.0),
        Err(PotentialError::NonFinite(_))
    ));
    assert!(matches!(
        Obstacle::circle(0.0, 0.0, 4.0, 4.0),
        Err(PotentialError::InvalidRadii { .. })
    ));
    assert!(matches!(
        Obstacle::circle(0.0, 0.0, 0.0, 4.0),
        Err(PotentialError::InvalidRadii { .. })
    ));
    assert!(matches!(
        Obstacle::new(0.0, 0.0, 1.0, 2.0, 0.0, 1.0),
        Err(PotentialError::InvalidShape { .. })
    ));
    assert!(matches!(
        Obstacle::circle(f64::NAN, 0.0, 1.0, 2.0),
        Err(PotentialError::NonFinite(_))
    ));
}

#[test]
fn ellipse_shapes_the_regions() {
    let o = Obstacle::new(0.0, 0.0, 1.0, 2.0, 2.0, 1.0).unwrap();
    // Along x the detection boundary is at 2·α_c = 4, along y at 2·β_c = 2.
    assert_eq!(o.region(3.9, 0.0), Region::Detection);
    assert_eq!(o.region(0.0, 1.9), Region::Detection);
    assert_eq!(o.region(0.0, 2.1), Region::Outside);
    let obs = [o, Obstacle::circle(10.0, 0.0, 1.0, 2.0).unwrap()];
    let f = Obstacles(&obs);
    assert_relative_eq!(f.value(3.0, 0.0), o.value(3.0, 0.0));
    assert_eq!(f.clearance(3.0, 0.0).unwrap().0, 0);
}
