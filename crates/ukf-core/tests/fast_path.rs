//! The compile-time linear fast path (`Manifold::LINEAR`) against the hook
//! path it replaces: the same nonlinear filter on a space that declares
//! itself linear and on one that keeps the (identical) default hooks.

mod common;

use common::{Hooks, PaperSlip, p0, q};
use nalgebra::{SMatrix, SVector};
use ukf_core::{
    Euclidean, FilterOptions, Manifold, MeasurementModel, SigmaFamily, SigmaFilter, SigmaRedraw,
    SquareRootUkf, Ukf,
};

/// A position fix `[x, y]` with a declared linear measurement space.
struct FixLinear;
impl Manifold<2> for FixLinear {
    const LINEAR: bool = true;
}
impl MeasurementModel<6, 2, 2> for FixLinear {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[0], x[1])
    }
}

/// The same fix through the default hooks.
struct FixHooks;
impl Manifold<2> for FixHooks {}
impl MeasurementModel<6, 2, 2> for FixHooks {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[0], x[1])
    }
}

fn r() -> SMatrix<f64, 2, 2> {
    SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(0.01, 0.02))
}

fn x0() -> SVector<f64, 6> {
    SVector::<f64, 6>::new(0.0, 0.0, 0.3, 0.05, 0.02, 0.01)
}

/// Run `fast` and `slow` side by side; the largest relative difference of
/// the states and covariances, and whether any step differed at all.
fn compare<A, B>(mut fast: A, mut slow: B) -> (f64, bool)
where
    A: SigmaFilter<6, 2, 2>,
    B: SigmaFilter<6, 2, 2>,
{
    let (mut worst, mut differed) = (0.0_f64, false);
    for k in 0..300 {
        let t = f64::from(k) * 0.02;
        let u = SVector::<f64, 2>::new(16.0 + t.sin(), 17.0 - t.cos());
        let z = SVector::<f64, 2>::new(0.5 * t, 0.1 * t * t);
        fast.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
        slow.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
        fast.update(&FixLinear, &z, &u).unwrap();
        slow.update(&FixHooks, &z, &u).unwrap();
        let dx = (fast.state() - slow.state()).amax() / slow.state().amax().max(1.0);
        let dp = (fast.covariance() - slow.covariance()).amax() / slow.covariance().amax();
        worst = worst.max(dx).max(dp);
        differed |= fast.state() != slow.state() || fast.covariance() != slow.covariance();
    }
    (worst, differed)
}

#[test]
fn the_linear_fast_path_agrees_with_the_hooks_to_rounding() {
    for family in [
        SigmaFamily::PAPER,
        SigmaFamily::SphericalCubature,
        SigmaFamily::Simplex,
    ] {
        let opts = FilterOptions {
            family,
            ..FilterOptions::default()
        };
        let fast = Ukf::<6, 2, 2, 13>::new(x0(), p0(), q(), r(), opts).unwrap();
        let slow =
            Ukf::<6, 2, 2, 13, Hooks>::with_space(Hooks, x0(), p0(), q(), r(), opts).unwrap();
        let (worst, differed) = compare(fast, slow);
        assert!(worst < 1e-11, "{family:?}: relative difference {worst:e}");
        // The redraw update takes the offsets ±γLₖ as its deviations instead
        // of (x + γLₖ) − x, so the two paths round differently: the fast
        // path really ran.
        assert!(
            differed,
            "{family:?}: the fast path computed the hook path's bits"
        );
        let fast = SquareRootUkf::<6, 2, 2, 13>::new(x0(), p0(), q(), r(), opts).unwrap();
        let slow =
            SquareRootUkf::<6, 2, 2, 13, Hooks>::with_space(Hooks, x0(), p0(), q(), r(), opts)
                .unwrap();
        let (worst, _) = compare(fast, slow);
        assert!(worst < 1e-11, "{family:?} square root: {worst:e}");
    }
}

#[test]
fn reused_points_take_the_hook_path_bit_for_bit() {
    // Propagated points are not x ± γLₖ, so the reuse update subtracts on
    // both paths; the linear deviations are the default residual's bits.
    let opts = FilterOptions {
        redraw: SigmaRedraw::Reuse,
        ..FilterOptions::default()
    };
    let fast = Ukf::<6, 2, 2, 13, Euclidean>::new(x0(), p0(), q(), r(), opts).unwrap();
    let slow = Ukf::<6, 2, 2, 13, Hooks>::with_space(Hooks, x0(), p0(), q(), r(), opts).unwrap();
    let (worst, differed) = compare(fast, slow);
    assert_eq!(worst, 0.0);
    assert!(!differed);
}

#[test]
fn the_square_root_filter_hands_out_s_s_transpose_bit_for_bit() {
    // The square-root filter forms `S Sᵀ` once per change of `S`; every
    // covariance it reports (its own, the records', a skipped update's) is
    // that product of the factor it holds, to the last bit.
    let mut f =
        SquareRootUkf::<6, 2, 2, 13>::new(x0(), p0(), q(), r(), FilterOptions::default()).unwrap();
    let gram = |f: &SquareRootUkf<6, 2, 2, 13>| {
        let s = *f.sqrt_covariance();
        s * s.transpose()
    };
    assert_eq!(f.covariance(), gram(&f));
    for k in 0..50 {
        let t = f64::from(k) * 0.02;
        let u = SVector::<f64, 2>::new(16.0 + t.sin(), 17.0 - t.cos());
        let prior = f.predict(&PaperSlip::PAPER, &u, 0.02).unwrap().prior_cov;
        assert_eq!(prior, gram(&f), "step {k}: the prediction's P⁻");
        assert_eq!(f.covariance(), prior);
        let z = SVector::<f64, 2>::new(0.5 * t, 0.1 * t * t);
        let rec = if k % 7 == 3 {
            *f.update_with(&FixLinear, None, &u, None).unwrap()
        } else {
            *f.update(&FixLinear, &z, &u).unwrap()
        };
        assert_eq!(rec.prior_cov, prior, "step {k}: the update's P⁻");
        assert_eq!(rec.posterior_cov, gram(&f), "step {k}: P⁺");
        assert_eq!(f.covariance(), rec.posterior_cov);
    }
    let p = SMatrix::<f64, 6, 6>::from_diagonal_element(0.3) + SMatrix::repeat(0.01);
    f.set_state(x0(), p).unwrap();
    assert_eq!(f.covariance(), gram(&f));
    assert!((f.covariance() - p).amax() < 1e-15);
}
