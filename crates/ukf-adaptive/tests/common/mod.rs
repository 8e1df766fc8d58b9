//! A linear-Gaussian random walk with known Q and R, for the convergence
//! tests (F = I, H full rank: both Q and R are identifiable).
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use ukf_adaptive::{
    AdaptOptions, CovarianceMatching, ForgettingFactor, InnovationMatching, NoiseAdapter,
    Observation, ResidualMatching, SageHusa, adapt_filter,
};
use ukf_core::SigmaFilter;
use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, Ukf};

pub const N: usize = 2;
pub const M: usize = 2;

#[derive(Clone, Copy, Debug)]
pub struct Linear;
impl Manifold<M> for Linear {}
impl ProcessModel<N, 1> for Linear {
    fn transition(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, N> {
        *x
    }
}
impl MeasurementModel<N, M, 1> for Linear {
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>) -> SVector<f64, M> {
        h() * x
    }
}

pub fn h() -> SMatrix<f64, M, N> {
    SMatrix::<f64, M, N>::new(1.0, 0.0, 0.5, 1.0)
}
pub fn true_q() -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::new(0.02, 0.005, 0.005, 0.01)
}
pub fn true_r() -> SMatrix<f64, M, M> {
    SMatrix::<f64, M, M>::new(0.5, 0.1, 0.1, 0.3)
}

/// The schemes under test, each with a window / memory of about 500 steps.
pub fn schemes(
    q0: SMatrix<f64, N, N>,
    r0: SMatrix<f64, M, M>,
    o: AdaptOptions,
) -> Vec<Box<dyn NoiseAdapter<N, M>>> {
    vec![
        Box::new(CovarianceMatching::<N, M, 500>::new(500, q0, r0, o).unwrap()),
        Box::new(InnovationMatching::<N, M, 500>::new(500, q0, r0, o).unwrap()),
        Box::new(ResidualMatching::<N, M, 500>::new(500, q0, r0, o).unwrap()),
        Box::new(ForgettingFactor::<N, M>::new(0.998, q0, r0, o).unwrap()),
        Box::new(SageHusa::<N, M>::new(0.998, q0, r0, o).unwrap()),
    ]
}

/// Final state of one adaptive run.
#[derive(Clone, Copy, Debug)]
pub struct Outcome {
    pub q: SMatrix<f64, N, N>,
    pub r: SMatrix<f64, M, M>,
    /// `H (P⁻ − P⁺) Hᵀ` at the last step (the paper scheme's R bias).
    pub r_bias: SMatrix<f64, M, M>,
    /// `K (R − H P⁺ Hᵀ) Kᵀ` with the true R (the paper scheme's Q target).
    pub q_target: SMatrix<f64, N, N>,
}

/// Run `adapter` on `steps` samples of the random walk with `seed`, the
/// filter starting from noise `q0`, `r0`.
pub fn run(
    adapter: &mut dyn NoiseAdapter<N, M>,
    q0: SMatrix<f64, N, N>,
    r0: SMatrix<f64, M, M>,
    seed: u64,
    steps: usize,
) -> Outcome {
    let mut ukf = Ukf::<N, M, 1, 5>::new(
        SVector::zeros(),
        SMatrix::identity(),
        q0,
        r0,
        FilterOptions::default(),
    )
    .unwrap();
    let lq = true_q().cholesky().unwrap().l();
    let lr = true_r().cholesky().unwrap().l();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = SVector::<f64, N>::zeros();
    let u = SVector::<f64, 1>::zeros();
    let mut last = None;
    for _ in 0..steps {
        let w = SVector::<f64, N>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        let v = SVector::<f64, M>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        x += lq * w;
        let z = h() * x + lr * v;
        ukf.predict(&Linear, &u, 1.0).unwrap();
        let rec = *ukf.update(&Linear, &z, &u).unwrap();
        let spread = ukf.measurement_spread(&Linear, &u).unwrap();
        adapt_filter(
            &mut ukf,
            adapter,
            &Observation::with_posterior_spread(&rec, &spread),
        )
        .unwrap();
        last = Some((rec, spread));
    }
    let (rec, post) = last.unwrap();
    let noise = *adapter.noise();
    let r_bias = rec.measurement_spread - post;
    let q_target = rec.gain * (true_r() - post) * rec.gain.transpose();
    Outcome {
        q: noise.q,
        r: noise.r,
        r_bias,
        q_target,
    }
}

pub fn rel<const D: usize>(a: &SMatrix<f64, D, D>, b: &SMatrix<f64, D, D>) -> f64 {
    (a - b).norm() / b.norm()
}
