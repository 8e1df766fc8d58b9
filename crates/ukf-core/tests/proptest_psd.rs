//! For random SPD P, Q, R and random (smooth, nonlinear) models the
//! posterior of every filter form stays symmetric, PSD and finite.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use ukf_core::SigmaFilter;
use ukf_core::{
    AdditiveNoise, AugmentedUkf, FilterOptions, Manifold, MeasurementModel, ProcessModel,
    SigmaFamily, SquareRootUkf, Ukf,
};

const N: usize = 3;
const M: usize = 2;

/// x' = A x + c sin(x) ; z = H x + d x∘x, with random A, c, H, d.
#[derive(Clone, Copy, Debug)]
struct RandomModel {
    a: SMatrix<f64, N, N>,
    c: SVector<f64, N>,
    h: SMatrix<f64, M, N>,
    d: SVector<f64, M>,
}
impl Manifold<M> for RandomModel {}
impl ProcessModel<N, 1> for RandomModel {
    fn transition(&self, x: &SVector<f64, N>, u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, N> {
        self.a * x + self.c.component_mul(&x.map(f64::sin)) + SVector::repeat(u[0])
    }
}
impl MeasurementModel<N, M, 1> for RandomModel {
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>) -> SVector<f64, M> {
        self.h * x + self.d * (x[0] * x[1])
    }
}

fn spd<const D: usize>() -> impl Strategy<Value = SMatrix<f64, D, D>> {
    (prop::collection::vec(-1.0..1.0f64, D * D), 0.01..2.0f64).prop_map(|(v, eps)| {
        let a = SMatrix::<f64, D, D>::from_iterator(v);
        a * a.transpose() + SMatrix::<f64, D, D>::identity() * eps
    })
}

fn model() -> impl Strategy<Value = RandomModel> {
    (
        prop::collection::vec(-1.2..1.2f64, N * N),
        prop::collection::vec(-0.5..0.5f64, N),
        prop::collection::vec(-2.0..2.0f64, M * N),
        prop::collection::vec(-0.5..0.5f64, M),
    )
        .prop_map(|(a, c, h, d)| RandomModel {
            a: SMatrix::from_iterator(a),
            c: SVector::from_iterator(c),
            h: SMatrix::from_iterator(h),
            d: SVector::from_iterator(d),
        })
}

fn check_psd(p: &SMatrix<f64, N, N>) -> Result<(), TestCaseError> {
    prop_assert!(p.iter().all(|v| v.is_finite()), "non-finite P: {p}");
    let asym = (p - p.transpose()).abs().max();
    prop_assert!(
        asym <= 1e-12 * p.abs().max().max(1.0),
        "asymmetric P: {asym}"
    );
    let min_eig = p.symmetric_eigen().eigenvalues.min();
    prop_assert!(
        min_eig >= -1e-9 * p.abs().max().max(1.0),
        "not PSD: λmin = {min_eig}"
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// A lifted covariance passes the filters' own test, so installing it
    /// unchecked installs nothing the checked path would refuse. The
    /// matrices are nearly singular (`a aᵀ` of a random rank-deficient `a`,
    /// plus at most 1e-10 · I) so the proof is tested where it is weakest.
    #[test]
    fn a_lifted_covariance_passes_the_filters_test(
        v in prop::collection::vec(-1.0..1.0f64, 6 * 4),
        eps in 0.0..1e-10f64,
        lift in prop_oneof![Just(0.0), 0.0..1e-9f64, 0.0..1.0f64],
    ) {
        let a = SMatrix::<f64, 6, 4>::from_iterator(v);
        let sym = ukf_core::symmetrize(&(a * a.transpose() + SMatrix::<f64, 6, 6>::identity() * eps));
        if let Some(c) = ukf_core::CheckedCovariance::lifted(&sym, lift) {
            prop_assert!(ukf_core::is_positive_definite(&sym));
            prop_assert!(
                ukf_core::CheckedCovariance::new(c.matrix(), ukf_core::Quantity::ProcessNoise).is_ok(),
                "lifted {lift} but refused: {}", c.matrix()
            );
            prop_assert_eq!(*c.matrix(), sym + SMatrix::<f64, 6, 6>::identity() * lift);
        } else {
            prop_assert!(!ukf_core::is_positive_definite(&sym));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn posterior_stays_symmetric_psd_finite(
        m in model(),
        p0 in spd::<N>(),
        q in spd::<N>(),
        r in spd::<M>(),
        zs in prop::collection::vec((-3.0..3.0f64, -3.0..3.0f64), 1..12),
        fam in 0usize..4,
    ) {
        let family = [
            SigmaFamily::PAPER,
            SigmaFamily::Julier { kappa: 0.0 },
            SigmaFamily::Simplex,
            SigmaFamily::SphericalCubature,
        ][fam];
        let opts = FilterOptions { family, ..FilterOptions::default() };
        let mut add = Ukf::<N, M, 1, 7>::new(SVector::zeros(), p0, q, r, opts).unwrap();
        let mut sr = SquareRootUkf::<N, M, 1, 7>::new(SVector::zeros(), p0, q, r, opts).unwrap();
        let mut aug = AugmentedUkf::<N, M, 1, N, M, 8, 17>::new(SVector::zeros(), p0, q, r, opts).unwrap();
        let u = SVector::<f64, 1>::new(0.1);
        for (a, b) in zs {
            let z = SVector::<f64, M>::new(a, b);
            // Each step either succeeds with a PSD posterior or fails cleanly.
            if add.predict(&m, &u, 0.1).is_ok() && add.update(&m, &z, &u).is_ok() {
                check_psd(&add.covariance())?;
            }
            if sr.predict(&m, &u, 0.1).is_ok() && sr.update(&m, &z, &u).is_ok() {
                check_psd(&sr.covariance())?;
            }
            if aug.predict_noisy(&AdditiveNoise(m), &u, 0.1).is_ok() && aug.update_noisy(&AdditiveNoise(m), &z, &u).is_ok() {
                check_psd(&aug.covariance())?;
            }
            prop_assert!(add.state().iter().all(|v| v.is_finite()));
            prop_assert!(sr.state().iter().all(|v| v.is_finite()));
            prop_assert!(aug.state().iter().all(|v| v.is_finite()));
        }
    }
}
