//! Many predict+update(+adaptation) steps on the paper's slip model
//! (n = 6, m = 3, window 100), for instruction counts of the adaptation
//! overhead: `cargo run --release -p ukf-adaptive --example adapt_loop -- <steps> [none|paper|innovation|residual|forgetting|sage-husa]`
//! (`cargo xtask callgrind` runs it under valgrind).

#[path = "../../ukf-core/tests/common/mod.rs"]
mod common;

use common::{PaperSlip, PoseSensor, PoseSpace, p0, paper_x0, q, r};
use nalgebra::SVector;
use ukf_adaptive::{
    AdaptOptions, AdaptTarget, CovarianceMatching, ForgettingFactor, InnovationMatching,
    NoiseAdapter, ResidualMatching, SageHusa, adapt_step,
};
use ukf_core::{FilterOptions, SigmaFilter, Ukf};

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let scheme = args.next().unwrap_or_else(|| "paper".into());
    // The paper's scheme adapts both Q and R.
    let o = AdaptOptions {
        target: AdaptTarget::Both,
        ..AdaptOptions::default()
    };
    let mut adapter: Option<Box<dyn NoiseAdapter<6, 3>>> = match scheme.as_str() {
        "none" => None,
        "paper" => Some(Box::new(
            CovarianceMatching::<6, 3, 100>::new(100, q(), r(), o).expect("scheme"),
        )),
        "innovation" => Some(Box::new(
            InnovationMatching::<6, 3, 100>::new(100, q(), r(), o).expect("scheme"),
        )),
        "residual" => Some(Box::new(
            ResidualMatching::<6, 3, 100>::new(100, q(), r(), o).expect("scheme"),
        )),
        "forgetting" => Some(Box::new(
            ForgettingFactor::<6, 3>::new(0.99, q(), r(), o).expect("scheme"),
        )),
        "sage-husa" => Some(Box::new(
            SageHusa::<6, 3>::new(0.99, q(), r(), o).expect("scheme"),
        )),
        other => {
            eprintln!("unknown scheme `{other}`");
            std::process::exit(2);
        }
    };
    let mut f = Ukf::<6, 3, 2, 13, PoseSpace>::with_space(
        PoseSpace,
        paper_x0(),
        p0(),
        q(),
        r(),
        FilterOptions::default(),
    )
    .expect("filter");
    let u = SVector::<f64, 2>::new(16.0, 17.0);
    let mut acc = 0.0;
    let mut truth = paper_x0();
    let t = std::time::Instant::now();
    for k in 0..steps {
        // The true pose along the model, with a deterministic wobble so the
        // windows see varied innovations.
        truth = ukf_core::ProcessModel::transition(&PaperSlip::PAPER, &truth, &u, 0.02);
        let s = k as f64 * 0.37;
        let z = SVector::<f64, 3>::new(
            truth[0] + 0.05 * s.sin(),
            truth[1] + 0.05 * (1.7 * s).cos(),
            ukf_core::wrap_angle(truth[2] + 0.02 * (2.3 * s).sin()),
        );
        f.predict(&PaperSlip::PAPER, &u, 0.02).expect("predict");
        acc += f.update(&PoseSensor, &z, &u).expect("update").nis;
        if let Some(a) = adapter.as_mut() {
            let spread = if a.needs_posterior_spread() {
                Some(f.measurement_spread(&PoseSensor, &u).expect("spread"))
            } else {
                None
            };
            adapt_step(&mut f, a.as_mut(), spread.as_ref()).expect("adapt");
        }
    }
    println!(
        "{scheme}: {steps} steps, {:.3} µs/step (checksum {acc:.6})",
        t.elapsed().as_secs_f64() * 1e6 / steps.max(1) as f64
    );
}
