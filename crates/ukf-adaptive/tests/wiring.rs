//! The paper's scheme (eqs 19–20) wired into a `ukf-core` UKF on a joint
//! state/parameter problem: position x driven by an unknown velocity
//! parameter θ (a random walk, eq 10), position measured at 50 Hz. θ jumps
//! from 1 to 2 at a known step; we measure how many steps each filter needs
//! to re-converge (|θ̂ − θ| < 0.1 for 50 steps in a row), against the
//! fixed-noise UKF.

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use ukf_adaptive::{
    AdaptOptions, AdaptTarget, Bounds, CovarianceMatching, ForgettingFactor, InnovationMatching,
    NoiseAdapter, Observation, QStructure, ResidualMatching, SageHusa, adapt_filter,
};
use ukf_core::SigmaFilter;
use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, Ukf};

const DT: f64 = 0.02;
const JUMP: usize = 1000;
const STEPS: usize = 16_000;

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

fn theta(k: usize) -> f64 {
    if k < JUMP { 1.0 } else { 2.0 }
}

fn reconvergence(est: &[f64]) -> Option<usize> {
    let mut run = 0;
    for (k, e) in est.iter().enumerate().skip(JUMP) {
        if (e - theta(k)).abs() < 0.1 {
            run += 1;
            if run == 50 {
                return Some(k + 1 - 50 - JUMP);
            }
        } else {
            run = 0;
        }
    }
    None
}

fn q0() -> SMatrix<f64, 2, 2> {
    SMatrix::from_diagonal(&SVector::<f64, 2>::new(1e-6, 1e-6))
}
fn r0() -> SMatrix<f64, 1, 1> {
    SMatrix::<f64, 1, 1>::new(1e-3)
}

fn opts() -> AdaptOptions {
    AdaptOptions {
        target: AdaptTarget::Both,
        q_structure: QStructure::Diagonal,
        q_bounds: Bounds {
            floor: 1e-7,
            ceiling: 1.0,
        },
        ..AdaptOptions::default()
    }
}

/// Returns θ̂ per step and the peak adapted Q_θθ.
fn simulate(mut adapter: Option<&mut dyn NoiseAdapter<2, 1>>) -> (Vec<f64>, f64) {
    let mut ukf = Ukf::<2, 1, 1, 5>::new(
        SVector::<f64, 2>::new(0.0, 1.0),
        SMatrix::from_diagonal(&SVector::<f64, 2>::new(1e-2, 1e-2)),
        q0(),
        r0(),
        FilterOptions::default(),
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let (mut x, u) = (0.0, SVector::<f64, 1>::zeros());
    let mut est = Vec::with_capacity(STEPS);
    let mut q_peak = 0.0_f64;
    for k in 0..STEPS {
        x += DT * theta(k);
        let n: f64 = StandardNormal.sample(&mut rng);
        let z = SVector::<f64, 1>::new(x + r0()[(0, 0)].sqrt() * n);
        ukf.predict(&Joint, &u, DT).unwrap();
        let rec = *ukf.update(&Joint, &z, &u).unwrap();
        if let Some(a) = adapter.as_deref_mut() {
            let spread = ukf.measurement_spread(&Joint, &u).unwrap();
            adapt_filter(
                &mut ukf,
                a,
                &Observation::with_posterior_spread(&rec, &spread),
            )
            .unwrap();
            q_peak = q_peak.max(a.noise().q[(1, 1)]);
        }
        est.push(ukf.state()[1]);
    }
    (est, q_peak)
}

#[test]
fn reconvergence_after_a_parameter_jump_against_the_fixed_noise_ukf() {
    let (fixed, _) = simulate(None);
    let t_fixed = reconvergence(&fixed).expect("the fixed-noise UKF re-converges");
    let mut schemes: Vec<Box<dyn NoiseAdapter<2, 1>>> = vec![
        Box::new(CovarianceMatching::<2, 1, 100>::new(100, q0(), r0(), opts()).unwrap()),
        Box::new(InnovationMatching::<2, 1, 100>::new(100, q0(), r0(), opts()).unwrap()),
        Box::new(ResidualMatching::<2, 1, 100>::new(100, q0(), r0(), opts()).unwrap()),
        Box::new(ForgettingFactor::<2, 1>::new(0.99, q0(), r0(), opts()).unwrap()),
        Box::new(SageHusa::<2, 1>::new(0.99, q0(), r0(), opts()).unwrap()),
    ];
    println!("| filter | steps to re-converge | peak Q_θθ |");
    println!("|---|---|---|");
    println!("| fixed-noise UKF | {t_fixed} | 1.0e-6 |");
    let mut results = Vec::new();
    for s in schemes.iter_mut() {
        let (est, q_peak) = simulate(Some(s.as_mut()));
        assert!(
            (est[JUMP - 1] - 1.0).abs() < 0.1,
            "{} not converged before the jump",
            s.name()
        );
        let t = reconvergence(&est);
        println!(
            "| {} | {} | {q_peak:.1e} |",
            s.name(),
            t.map_or("never".into(), |t| t.to_string())
        );
        results.push((s.name(), t, q_peak));
    }
    // Measured (seed 42): fixed 145, paper-cm 4598, innovation-cm 8302,
    // residual-cm 438, forgetting 231, Sage–Husa 65 steps.
    assert!((100..=1000).contains(&t_fixed), "fixed: {t_fixed}");
    // Measured, with the paper's default reading (residual E, mean C): the
    // paper's AUKF re-converges, but more than 10x SLOWER than the fixed-noise
    // UKF, because Q = K C Kᵀ shrinks Q_θθ while θ is constant (K_θ is small,
    // so Q_θθ ~ K_θ² C falls towards the floor) and the jump then inflates R
    // as much as Q.
    let (_, t_paper, _) = results[0];
    let t_paper = t_paper.expect("the paper's AUKF re-converges within 15000 steps");
    assert!(t_paper > 10 * t_fixed, "paper {t_paper} vs fixed {t_fixed}");
    // Residual matching, the forgetting factor and Sage–Husa inflate Q_θθ
    // after the jump (peak > 10x nominal) and re-converge within 5x the
    // fixed-noise time; Sage–Husa is faster than the fixed-noise UKF.
    for (name, t, q_peak) in &results[2..] {
        let t = t.unwrap_or(usize::MAX);
        assert!(t <= 5 * t_fixed, "{name}: {t} vs fixed {t_fixed}");
        assert!(*q_peak > 1e-5, "{name}: Q_θθ peak {q_peak}");
    }
    let (_, t_sh, _) = results[4];
    assert!(
        t_sh.unwrap_or(usize::MAX) < t_fixed,
        "Sage–Husa {t_sh:?} vs fixed {t_fixed}"
    );
}

#[test]
fn the_printed_sum_in_eq20_does_not_reconverge() {
    // C = Σ EᵢEᵢᵀ (no 1/L̄) makes R ≈ 100× too large: the filter all but
    // ignores the measurements and θ̂ stays near its pre-jump value.
    let mut sum = CovarianceMatching::<2, 1, 100>::new(100, q0(), r0(), opts())
        .unwrap()
        .with_normalisation(ukf_adaptive::Normalisation::Sum);
    let (est, _) = simulate(Some(&mut sum));
    let last = *est.last().unwrap();
    println!(
        "eq 20 as a sum: θ̂ at the end {last:.3} (true 2.0), re-convergence {:?}",
        reconvergence(&est)
    );
    assert!(reconvergence(&est).is_none());
    assert!(last < 1.5, "{last}");
}
