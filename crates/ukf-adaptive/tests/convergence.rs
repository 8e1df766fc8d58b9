//! Convergence of the adapted noise on a linear-Gaussian random walk with
//! known Q and R (`common.rs`), fixed seeds.
//!
//! - R (Q known): every scheme within 10 % (relative Frobenius) of the true R
//!   after 5000 steps; the paper's scheme within 10 % of its documented
//!   biased target `R + H (P⁻ − P⁺) Hᵀ`.
//! - Q (R known): the residual, forgetting-factor and Sage–Husa schemes
//!   within 25 % of the true Q after 20000 steps; the documented biases of
//!   the paper's scheme (Q too small) and of innovation matching (large
//!   variance) are asserted.
//! - Both at once from a far start: documented drift (see `docs/reproduction.md`).

mod common;

use common::{rel, run, schemes, true_q, true_r};
use ukf_adaptive::{AdaptOptions, AdaptTarget};

#[test]
fn r_converges_to_the_true_r() {
    let o = AdaptOptions {
        target: AdaptTarget::R,
        ..AdaptOptions::default()
    };
    let (q0, r0) = (true_q(), true_r() / 4.0);
    for mut s in schemes(q0, r0, o) {
        let out = run(s.as_mut(), q0, r0, 1, 5000);
        let err = rel(&out.r, &true_r());
        if s.name() == "paper-cm" {
            let biased = true_r() + out.r_bias;
            let err_b = rel(&out.r, &biased);
            assert!(err_b < 0.10, "paper-cm: R vs R + H(P⁻−P⁺)Hᵀ: {err_b:.3}");
            assert!(
                err > err_b,
                "the documented bias must show: {err:.3} vs {err_b:.3}"
            );
        } else {
            assert!(err < 0.10, "{}: R error {err:.3}", s.name());
        }
    }
}

#[test]
fn q_converges_or_has_its_documented_bias() {
    let o = AdaptOptions {
        target: AdaptTarget::Q,
        ..AdaptOptions::default()
    };
    for seed in [1, 2, 3] {
        let (q0, r0) = (true_q() * 10.0, true_r());
        for mut s in schemes(q0, r0, o) {
            let out = run(s.as_mut(), q0, r0, seed, 20_000);
            let err = rel(&out.q, &true_q());
            let ratio = out.q.trace() / true_q().trace();
            println!(
                "seed {seed} {:14} Q error {err:.3}, trace ratio {ratio:.3}",
                s.name()
            );
            match s.name() {
                // Q = K C_ε Kᵀ with C_ε ≈ R − H P⁺ Hᵀ < P_yy: too small.
                "paper-cm" => assert!(
                    ratio < 0.75,
                    "seed {seed}: paper-cm Q trace ratio {ratio:.3}"
                ),
                // K C_ν Kᵀ from a 500-sample window: right order, large spread.
                "innovation-cm" => assert!(
                    err < 1.0 && ratio > 0.5 && ratio < 2.0,
                    "seed {seed}: {err:.3} {ratio:.3}"
                ),
                name => assert!(err < 0.25, "seed {seed}: {name}: Q error {err:.3}"),
            }
        }
    }
}

#[test]
fn joint_adaptation_from_a_far_start_drifts() {
    // Q × 10 and R / 4 at the start, both adapted: the lag-0 statistics do
    // not separate Q from R well enough and every scheme ends with Q far too
    // large after 5000 steps. Recorded, not hidden.
    let o = AdaptOptions {
        target: AdaptTarget::Both,
        ..AdaptOptions::default()
    };
    let (q0, r0) = (true_q() * 10.0, true_r() / 4.0);
    for mut s in schemes(q0, r0, o) {
        let out = run(s.as_mut(), q0, r0, 1, 5000);
        let q_err = rel(&out.q, &true_q());
        let r_err = rel(&out.r, &true_r());
        assert!(
            q_err > 0.5 || r_err > 0.3,
            "{}: unexpectedly converged ({q_err:.3}, {r_err:.3})",
            s.name()
        );
    }
}

/// `cargo test --release -p ukf-adaptive --test convergence -- --ignored --nocapture`
#[test]
#[ignore = "Monte Carlo over 50 seeds; run in release"]
fn monte_carlo_r_error_over_50_seeds() {
    let o = AdaptOptions {
        target: AdaptTarget::R,
        ..AdaptOptions::default()
    };
    let (q0, r0) = (true_q(), true_r() / 4.0);
    let names: Vec<&str> = schemes(q0, r0, o).iter().map(|s| s.name()).collect();
    println!("| scheme | mean rel. R error | std | max |");
    println!("|---|---|---|---|");
    for (i, name) in names.iter().enumerate() {
        let errs: Vec<f64> = (0..50u64)
            .map(|seed| {
                let mut s = schemes(q0, r0, o).swap_remove(i);
                let out = run(s.as_mut(), q0, r0, seed, 5000);
                rel(&out.r, &true_r())
            })
            .collect();
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let var = errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (errs.len() - 1) as f64;
        let max = errs.iter().copied().fold(0.0, f64::max);
        println!("| {name} | {mean:.4} | {:.4} | {max:.4} |", var.sqrt());
        if *name != "paper-cm" {
            assert!(mean < 0.10, "{name}: mean R error {mean:.3}");
        }
    }
}
