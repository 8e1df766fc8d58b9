//! Whatever finite sequence a scheme is fed — including adversarial bursts,
//! zero and huge gains — Q and R stay symmetric, finite and PSD with every
//! eigenvalue in [floor, ceiling]. Bad observations are rejected without
//! changing the scheme.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use ukf_adaptive::{
    AdaptError, AdaptOptions, AdaptTarget, Bounds, CovarianceMatching, ForgettingFactor,
    InnovationMatching, NoiseAdapter, Observation, ResidualMatching, SageHusa,
};
use ukf_core::SigmaFilter;
use ukf_core::StepRecord;

const N: usize = 3;
const M: usize = 2;

fn bounds() -> (Bounds, Bounds) {
    (
        Bounds {
            floor: 1e-8,
            ceiling: 1e4,
        },
        Bounds {
            floor: 1e-6,
            ceiling: 1e4,
        },
    )
}

fn schemes() -> Vec<Box<dyn NoiseAdapter<N, M>>> {
    let (qb, rb) = bounds();
    let o = AdaptOptions {
        q_bounds: qb,
        r_bounds: rb,
        warmup: Some(0),
        target: AdaptTarget::Both,
        ..AdaptOptions::default()
    };
    let q = SMatrix::<f64, N, N>::identity() * 1e-3;
    let r = SMatrix::<f64, M, M>::identity() * 1e-2;
    vec![
        Box::new(CovarianceMatching::<N, M, 8>::new(8, q, r, o).unwrap()),
        Box::new(InnovationMatching::<N, M, 8>::new(8, q, r, o).unwrap()),
        Box::new(ResidualMatching::<N, M, 8>::new(8, q, r, o).unwrap()),
        Box::new(ForgettingFactor::<N, M>::new(0.9, q, r, o).unwrap()),
        Box::new(SageHusa::<N, M>::new(0.9, q, r, o).unwrap()),
    ]
}

fn check<const D: usize>(m: &SMatrix<f64, D, D>, b: Bounds) -> Result<(), TestCaseError> {
    prop_assert!(m.iter().all(|v| v.is_finite()), "non-finite: {m}");
    prop_assert!((m - m.transpose()).abs().max() <= 1e-12 * m.abs().max().max(1.0));
    let e = ukf_core::symmetric_eigen(m).0;
    let tol = 1e-9 * b.ceiling;
    prop_assert!(
        e.min() >= b.floor - tol,
        "λmin {} < floor {}",
        e.min(),
        b.floor
    );
    prop_assert!(
        e.max() <= b.ceiling + tol,
        "λmax {} > ceiling {}",
        e.max(),
        b.ceiling
    );
    Ok(())
}

prop_compose! {
    fn record()(
        nu in prop::collection::vec(-1.0..1.0f64, M),
        eps in prop::collection::vec(-1.0..1.0f64, M),
        burst in prop_oneof![3 => Just(1.0), 1 => Just(1e3), 1 => Just(1e6), 1 => Just(0.0)],
        gain in prop::collection::vec(-5.0..5.0f64, N * M),
        gscale in prop_oneof![Just(0.0), Just(1.0), Just(1e3)],
        spread in prop::collection::vec(-1.0..1.0f64, M * M),
        p in prop::collection::vec(-1.0..1.0f64, N * N),
    ) -> StepRecord<N, M> {
        let a = SMatrix::<f64, M, M>::from_iterator(spread);
        let pa = SMatrix::<f64, N, N>::from_iterator(p);
        let mut rec = *ukf_core::Ukf::<N, M, 1, 7>::new(
            SVector::zeros(), SMatrix::identity(), SMatrix::identity() * 1e-3,
            SMatrix::identity() * 1e-2, ukf_core::FilterOptions::default()).unwrap().last_step();
        rec.innovation = SVector::from_iterator(nu) * burst;
        rec.residual = SVector::from_iterator(eps) * burst;
        rec.gain = SMatrix::from_iterator(gain) * gscale;
        rec.measurement_spread = a * a.transpose();
        rec.prior_cov = pa * pa.transpose() + SMatrix::identity() * 1e-3;
        rec.posterior_cov = pa * pa.transpose() * 0.5;
        rec.process_noise = SMatrix::identity() * 1e-3;
        rec.measured = true;
        rec
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 96,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn noise_stays_bounded_psd(recs in prop::collection::vec(record(), 1..40)) {
        let (qb, rb) = bounds();
        for mut s in schemes() {
            for rec in &recs {
                let hph = rec.measurement_spread * 0.5;
                let out = *s.observe(&Observation::with_posterior_spread(rec, &hph)).unwrap();
                check(&out.q, qb)?;
                check(&out.r, rb)?;
            }
        }
    }

    #[test]
    fn bad_observations_change_nothing(rec in record(), which in 0usize..3) {
        for mut s in schemes() {
            let hph = rec.measurement_spread * 0.5;
            s.observe(&Observation::with_posterior_spread(&rec, &hph)).unwrap();
            let before = (*s.noise(), s.steps());
            let mut bad = rec;
            match which {
                0 => bad.innovation[0] = f64::NAN,
                1 => bad.residual[1] = f64::INFINITY,
                _ => bad.gain[(0, 0)] = f64::NAN,
            }
            prop_assert!(matches!(s.observe(&Observation::with_posterior_spread(&bad, &hph)), Err(AdaptError::NonFinite(_))));
            if s.needs_posterior_spread() {
                prop_assert_eq!(s.observe(&Observation::new(&rec)).unwrap_err(), AdaptError::MissingPosteriorSpread);
            }
            prop_assert_eq!((*s.noise(), s.steps()), before);
        }
    }
}

#[test]
fn constructors_reject_bad_parameters() {
    let q = SMatrix::<f64, N, N>::identity();
    let r = SMatrix::<f64, M, M>::identity();
    let o = AdaptOptions::default();
    assert_eq!(
        CovarianceMatching::<N, M, 8>::new(0, q, r, o).unwrap_err(),
        AdaptError::ZeroWindow
    );
    assert!(matches!(
        InnovationMatching::<N, M, 8>::new(9, q, r, o),
        Err(AdaptError::WindowTooLarge {
            len: 9,
            capacity: 8
        })
    ));
    for a in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
        assert!(
            matches!(
                ForgettingFactor::<N, M>::new(a, q, r, o),
                Err(AdaptError::FactorOutOfRange { .. })
            ),
            "{a}"
        );
        assert!(
            matches!(
                SageHusa::<N, M>::new(a, q, r, o),
                Err(AdaptError::FactorOutOfRange { .. })
            ),
            "{a}"
        );
    }
    let floors_above = AdaptOptions {
        q_bounds: Bounds {
            floor: 1.0,
            ceiling: 0.1,
        },
        ..o
    };
    assert!(matches!(
        ResidualMatching::<N, M, 8>::new(4, q, r, floors_above),
        Err(AdaptError::FloorAboveCeiling { which: "Q", .. })
    ));
    let zero_r_floor = AdaptOptions {
        r_bounds: Bounds {
            floor: 0.0,
            ceiling: 1.0,
        },
        ..o
    };
    assert!(matches!(
        ResidualMatching::<N, M, 8>::new(4, q, r, zero_r_floor),
        Err(AdaptError::InvalidBound { which: "R", .. })
    ));
    let block = AdaptOptions {
        q_structure: ukf_adaptive::QStructure::Block { start: 2, len: 2 },
        ..o
    };
    assert!(matches!(
        CovarianceMatching::<N, M, 8>::new(4, q, r, block),
        Err(AdaptError::InvalidBlock { .. })
    ));
    let mut bad_q = q;
    bad_q[(0, 0)] = -1.0;
    assert!(matches!(
        CovarianceMatching::<N, M, 8>::new(4, bad_q, r, o),
        Err(AdaptError::InvalidCovariance(_))
    ));
}

#[test]
fn structure_and_target_are_respected() {
    use ukf_adaptive::{AdaptTarget, QStructure};
    let q = SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::new(1.0, 2.0, 3.0));
    let r = SMatrix::<f64, M, M>::identity();
    let mut rec = *ukf_core::Ukf::<N, M, 1, 7>::new(
        SVector::zeros(),
        SMatrix::identity(),
        q,
        r,
        ukf_core::FilterOptions::default(),
    )
    .unwrap()
    .last_step();
    rec.measured = true;
    rec.innovation = SVector::<f64, M>::new(1.0, -2.0);
    rec.residual = rec.innovation;
    rec.gain = SMatrix::<f64, N, M>::from_element(0.5);
    let o = AdaptOptions {
        target: AdaptTarget::Q,
        q_structure: QStructure::Block { start: 1, len: 2 },
        warmup: Some(0),
        ..AdaptOptions::default()
    };
    let mut s = InnovationMatching::<N, M, 4>::new(4, q, r, o).unwrap();
    let out = *s.observe(&Observation::new(&rec)).unwrap();
    // Outside the block Q is nominal; R is untouched (target Q only).
    assert_eq!(out.q[(0, 0)], 1.0);
    assert_eq!(out.q[(0, 1)], 0.0);
    assert_eq!(out.r, r);
    // Inside the block: K C Kᵀ with C = ννᵀ, K = 0.5: every entry
    // 0.5²·(1 − 2)² = 0.25 (rank one: the 1e-9 floor lifts its zero
    // eigenvalue, moving entries by 5e-10).
    assert!((out.q[(1, 2)] - 0.25).abs() < 1e-8 && (out.q[(2, 2)] - 0.25).abs() < 1e-8);
}
