//! The copy of the paper's slip kinematics that `ukf-core`'s benchmarks use
//! (`crates/ukf-core/tests/common/mod.rs`, which cannot depend on
//! `wmr-slip`) is the model the scenarios run: equal to
//! `wmr_slip::filter::SlipProcess` (explicit Euler) on arbitrary states.

#[path = "../crates/ukf-core/tests/common/mod.rs"]
mod common;

use nalgebra::SVector;
use proptest::prelude::*;
use ukf_core::ProcessModel;
use wmr_slip::filter::SlipProcess;
use wmr_slip::{Integrator, Robot};

proptest! {
    #[test]
    fn bench_model_equals_the_slip_process(
        x in prop::array::uniform6(-3.0f64..3.0),
        u in prop::array::uniform2(-40.0f64..40.0),
        dt in 0.001f64..0.1,
    ) {
        let mut x = SVector::<f64, 6>::from(x);
        x[3] *= 0.1; x[4] *= 0.1; x[5] *= 0.1; // slip within Assumptions 1–2
        let u = SVector::<f64, 2>::from(u);
        let ours = common::PaperSlip::PAPER.transition(&x, &u, dt);
        let theirs = SlipProcess::paper(Robot::PAPER, Integrator::Euler)
            .transition(&x, &u, dt);
        for i in 0..6 {
            prop_assert!((ours[i] - theirs[i]).abs() <= 1e-12 * (1.0 + theirs[i].abs()),
                "component {i}: {} vs {}", ours[i], theirs[i]);
        }
    }
}
