//! `K C Kᵀ` has rank at most m < n. Without a floor, the adapted Q is
//! singular and the directions it cannot see get no process noise, so a
//! random-walk parameter's variance collapses and it stops adapting. The Q
//! floor keeps every eigenvalue at or above it.

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use ukf_adaptive::{
    AdaptOptions, AdaptTarget, Bounds, CovarianceMatching, NoiseAdapter, Observation, adapt_filter,
};
use ukf_core::SigmaFilter;
use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, Ukf};

/// x' = x + dt θ, θ' = θ (random walk); z = x.
struct Joint;
impl Manifold<1> for Joint {}
impl ProcessModel<2, 1> for Joint {
    fn transition(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[0] + dt * x[1], x[1])
    }
}
impl MeasurementModel<2, 1, 1> for Joint {
    fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(x[0])
    }
}

/// Returns (min over steps of λ_min(Q)/λ_max(Q), final P_θθ).
fn run(floor: f64) -> (f64, f64) {
    let q = SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(1e-5, 1e-5));
    let r = SMatrix::<f64, 1, 1>::new(1e-2);
    let mut ukf = Ukf::<2, 1, 1, 5>::new(
        SVector::<f64, 2>::new(0.0, 1.0),
        SMatrix::identity() * 0.1,
        q,
        r,
        FilterOptions::default(),
    )
    .unwrap();
    let opts = AdaptOptions {
        target: AdaptTarget::Q,
        q_bounds: Bounds {
            floor,
            ceiling: 1.0,
        },
        ..AdaptOptions::default()
    };
    let mut cm = CovarianceMatching::<2, 1, 100>::new(100, q, r, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut x, u) = (0.0, SVector::<f64, 1>::zeros());
    let mut worst = f64::INFINITY;
    for k in 0..5000 {
        x += 0.02;
        let n: f64 = StandardNormal.sample(&mut rng);
        ukf.predict(&Joint, &u, 0.02).unwrap();
        let rec = *ukf
            .update(&Joint, &SVector::<f64, 1>::new(x + 0.1 * n), &u)
            .unwrap();
        adapt_filter(&mut ukf, &mut cm, &Observation::new(&rec)).unwrap();
        if k > 100 {
            let e = cm.noise().q.symmetric_eigen().eigenvalues;
            assert!(
                e.min() >= floor - 1e-15,
                "eigenvalue {} below the floor {floor}",
                e.min()
            );
            worst = worst.min(e.min() / e.max());
        }
    }
    (worst, ukf.covariance()[(1, 1)])
}

#[test]
fn floor_keeps_the_unseen_directions_alive() {
    let (ratio_none, p_none) = run(0.0);
    let (ratio_floor, p_floor) = run(1e-6);
    println!(
        "no floor: min λ ratio {ratio_none:.2e}, P_θθ {p_none:.2e}; floor 1e-6: ratio {ratio_floor:.2e}, P_θθ {p_floor:.2e}"
    );
    // Without a floor Q is (numerically) rank one: K C Kᵀ.
    assert!(ratio_none < 1e-12, "{ratio_none}");
    // With it, every eigenvalue is at least the floor ...
    assert!(ratio_floor > 1e-6, "{ratio_floor}");
    // ... and the parameter's variance stays open for adaptation.
    assert!(
        p_floor > 10.0 * p_none,
        "P_θθ with floor {p_floor:.2e}, without {p_none:.2e}"
    );
}
