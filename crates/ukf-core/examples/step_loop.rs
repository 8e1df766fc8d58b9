//! Runs many predict+update steps of the n = 6, m = 3 unicycle filter; for
//! profiling: `cargo run --release -p ukf-core --example step_loop -- 1000000 [sr]`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::{PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use nalgebra::SVector;
use ukf_core::{FilterOptions, SquareRootUkf, Ukf};

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let u = SVector::<f64, 2>::new(1.0, 0.3);
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.3);
    let square_root = std::env::args().nth(2).is_some_and(|s| s == "sr");
    let mut f = Ukf::<6, 3, 2, 13, PoseSpace>::with_space(
        PoseSpace,
        x0(0.3),
        p0(),
        q(),
        r(),
        FilterOptions::default(),
    )
    .expect("valid filter");
    let mut g = SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(
        PoseSpace,
        x0(0.3),
        p0(),
        q(),
        r(),
        FilterOptions::default(),
    )
    .expect("valid filter");
    let mut acc = 0.0;
    let t = std::time::Instant::now();
    for _ in 0..steps {
        if square_root {
            g.predict(&Unicycle, &u, 0.02).expect("predict");
            acc += g.update(&PoseSensor, &z, &u).expect("update").nis;
        } else {
            f.predict(&Unicycle, &u, 0.02).expect("predict");
            acc += f.update(&PoseSensor, &z, &u).expect("update").nis;
        }
    }
    let el = t.elapsed();
    println!(
        "{steps} steps, {:.3} µs/step (checksum {acc:.6})",
        el.as_secs_f64() * 1e6 / steps as f64
    );
}
