//! The additive n = 6, m = 3 filter's steps on the paper's slip model,
//! recorded, then the unscented RTS smoother over them, for instruction
//! counts: `cargo run --release -p ukf-core --example rts_loop -- <steps>`
//! (`cargo xtask callgrind` runs it under valgrind; minus `step_loop`'s
//! `additive`, the smoother's cost per step). Kept apart from `step_loop` so
//! that the smoother's code does not change how that binary is inlined.

#[path = "../tests/common/mod.rs"]
mod common;

use common::{PaperSlip, PoseSensor, PoseSpace, p0, paper_x0, q, r};
use nalgebra::SVector;
use ukf_core::{FilterOptions, RtsStep, SigmaFilter, Ukf, UnscentedRts};

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let opts = FilterOptions::default();
    let mut f =
        Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, paper_x0(), p0(), q(), r(), opts)
            .expect("filter");
    let u = SVector::<f64, 2>::new(16.0, 17.0);
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.8);
    let mut pass = Vec::with_capacity(steps);
    let t = std::time::Instant::now();
    for _ in 0..steps {
        f.predict(&PaperSlip::PAPER, &u, 0.02).expect("predict");
        f.update(&PoseSensor, &z, &u).expect("update");
        pass.push(RtsStep {
            mean: f.state(),
            cov: f.covariance(),
            u,
            dt: 0.02,
            q: f.process_noise(),
        });
    }
    let rts = UnscentedRts::<6, 13, _>::new(PoseSpace, opts).expect("smoother");
    rts.smooth(&PaperSlip::PAPER, &mut pass).expect("smooth");
    let el = t.elapsed();
    println!(
        "filter + smoother: {steps} steps, {:.3} µs/step (checksum {:.6})",
        el.as_secs_f64() * 1e6 / steps.max(1) as f64,
        pass.first().map_or(0.0, |s| s.mean[0])
    );
}
