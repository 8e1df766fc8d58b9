//! The schemes hand the filter proofs of their noise
//! (`NoiseAdapter::checked_noise`), which `adapt_filter` installs without a
//! second test. Installed either way, the filter steps with the same bits,
//! and the proofs are the matrices the scheme proposes.

mod common;

use common::{Linear, M, N, h, schemes, true_q, true_r};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use ukf_adaptive::{AdaptOptions, AdaptTarget, Observation, PsdGuard, QStructure, adapt_filter};
use ukf_core::{FilterOptions, SigmaFilter, Ukf};

/// Steps per scheme: the window schemes (L = 500) adapt in the last 200.
const STEPS: usize = 700;

/// Steps both paths side by side; returns how many steps had proofs.
fn both_paths_agree(o: AdaptOptions, seed: u64) -> usize {
    let (q0, r0) = (true_q() * 4.0, true_r() * 0.25);
    let mk = || {
        Ukf::<N, M, 1, 5>::new(
            SVector::zeros(),
            SMatrix::identity(),
            q0,
            r0,
            FilterOptions::default(),
        )
        .unwrap()
    };
    let mut proofs = 0;
    for (mut a, mut b) in schemes(q0, r0, o).into_iter().zip(schemes(q0, r0, o)) {
        let (mut fa, mut fb) = (mk(), mk());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut x = SVector::<f64, N>::zeros();
        let u = SVector::<f64, 1>::zeros();
        let (lq, lr) = (
            true_q().cholesky().unwrap().l(),
            true_r().cholesky().unwrap().l(),
        );
        for k in 0..STEPS {
            let w = SVector::<f64, N>::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let v = SVector::<f64, M>::from_fn(|_, _| StandardNormal.sample(&mut rng));
            x += lq * w;
            let z = h() * x + lr * v;
            for f in [&mut fa, &mut fb] {
                f.predict(&Linear, &u, 1.0).unwrap();
                f.update(&Linear, &z, &u).unwrap();
            }
            let spread = fa.measurement_spread(&Linear, &u).unwrap();
            let rec = *fa.last_step();
            adapt_filter(
                &mut fa,
                a.as_mut(),
                &Observation::with_posterior_spread(&rec, &spread),
            )
            .unwrap();
            if let Some((cq, cr)) = a.checked_noise() {
                assert_eq!(
                    (cq.matrix(), cr.matrix()),
                    (&a.noise().q, &a.noise().r),
                    "{} step {k}",
                    a.name()
                );
                proofs += 1;
            }
            let noise = *b
                .observe(&Observation::with_posterior_spread(fb.last_step(), &spread))
                .unwrap();
            fb.set_noise(noise.q, noise.r).unwrap();
            assert_eq!(
                fa.process_noise(),
                fb.process_noise(),
                "{} step {k}",
                a.name()
            );
            assert_eq!(
                fa.measurement_noise(),
                fb.measurement_noise(),
                "{} step {k}",
                a.name()
            );
            assert_eq!(
                (fa.state(), fa.covariance()),
                (fb.state(), fb.covariance()),
                "{} step {k}",
                a.name()
            );
        }
    }
    proofs
}

#[test]
fn the_checked_path_steps_with_the_same_bits() {
    let d = AdaptOptions {
        target: AdaptTarget::Both,
        ..AdaptOptions::default()
    };
    // Both adapted, full Q, the lift: proofs nearly every step of the five
    // schemes.
    let with_lift = both_paths_agree(d, 7);
    assert!(
        with_lift > 5 * STEPS - 50,
        "{with_lift} of {} steps had proofs",
        5 * STEPS
    );
    // R adapted alone: the nominal Q's proof stands in.
    let r_only = AdaptOptions {
        target: AdaptTarget::R,
        ..d
    };
    assert!(both_paths_agree(r_only, 8) > 5 * STEPS - 50);
    // No lift or a diagonal Q: proofs only in the warm-up (500 steps of the
    // three window schemes, 10 of the two recursive ones); after it the
    // filter checks the noise, with the same bits.
    let clip = AdaptOptions {
        guard: PsdGuard::Clip,
        ..d
    };
    let diagonal = AdaptOptions {
        q_structure: QStructure::Diagonal,
        ..d
    };
    for o in [clip, diagonal] {
        let warm = both_paths_agree(o, 9);
        assert_eq!(warm, 3 * 499 + 2 * 9, "with {o:?}");
    }
}
