//! Many predict+update steps of the n = 6, m = 3 filter on the paper's slip
//! model, for profiling and instruction counts:
//! `cargo run --release -p ukf-core --example step_loop -- <steps> [additive|reuse|square_root|augmented|linear|linear_hooks|sequential|reuse_sequential|selecting]`
//! (`cargo xtask callgrind` runs it under valgrind). `linear` is the
//! additive filter with an unwrapped pose fix on spaces declared
//! `Manifold::LINEAR` (the fast path), `linear_hooks` the same through the
//! default hooks; `sequential` and `reuse_sequential` are `additive` and
//! `reuse` with `FactorOrder::Sequential` (the default order before issue
//! 27's twelfth stop; the default is `Pipelined`); `selecting` is `additive` with a
//! pose sensor declaring `MeasurementModel::SELECTS` (the closed-form update).

#[path = "../tests/common/mod.rs"]
mod common;

use common::{
    Hooks, PaperSlip, PoseFixHooks, PoseFixLinear, PoseSelect, PoseSensor, PoseSpace, p0, paper_x0,
    q, r,
};
use nalgebra::SVector;
use ukf_core::{
    AugmentedUkf, FactorOrder, FilterOptions, MeasurementModel, SigmaFilter, SigmaRedraw,
    SquareRootUkf, Ukf,
};

fn run<F: SigmaFilter<6, 3, 2>>(f: F, steps: usize) -> f64 {
    run_with(f, &PoseSensor, steps)
}

// Not inlined into `main`: each form's loop is then compiled on its own, so
// its count does not move with the other forms' code (inlined, the square-
// root form's count moved by 700 instructions with no change of its own).
#[inline(never)]
fn run_with<F: SigmaFilter<6, 3, 2>, H: MeasurementModel<6, 3, 2>>(
    mut f: F,
    h: &H,
    steps: usize,
) -> f64 {
    let u = SVector::<f64, 2>::new(16.0, 17.0);
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.8);
    let mut acc = 0.0;
    for _ in 0..steps {
        f.predict(&PaperSlip::PAPER, &u, 0.02).expect("predict");
        acc += f.update(h, &z, &u).expect("update").nis;
    }
    acc
}

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: usize = args
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let form = args.next().unwrap_or_else(|| "additive".into());
    let (x, opts) = (paper_x0(), FilterOptions::default());
    let t = std::time::Instant::now();
    let acc = match form.as_str() {
        "additive" => run(
            Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), opts)
                .expect("filter"),
            steps,
        ),
        "reuse" => {
            let o = FilterOptions {
                redraw: SigmaRedraw::Reuse,
                ..opts
            };
            run(
                Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), o)
                    .expect("filter"),
                steps,
            )
        }
        "sequential" | "reuse_sequential" => {
            let redraw = if form == "sequential" {
                SigmaRedraw::Redraw
            } else {
                SigmaRedraw::Reuse
            };
            let o = FilterOptions {
                redraw,
                factor: FactorOrder::Sequential,
                ..opts
            };
            run(
                Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), o)
                    .expect("filter"),
                steps,
            )
        }
        "selecting" => run_with(
            Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), opts)
                .expect("filter"),
            &PoseSelect,
            steps,
        ),
        "square_root" => run(
            SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), opts)
                .expect("filter"),
            steps,
        ),
        "augmented" => run(
            AugmentedUkf::<6, 3, 2, 6, 3, 15, 31, PoseSpace>::with_space(
                PoseSpace,
                x,
                p0(),
                q(),
                r(),
                opts,
            )
            .expect("filter"),
            steps,
        ),
        "linear" => run_with(
            Ukf::<6, 3, 2, 13>::new(x, p0(), q(), r(), opts).expect("filter"),
            &PoseFixLinear,
            steps,
        ),
        "linear_hooks" => run_with(
            Ukf::<6, 3, 2, 13, Hooks>::with_space(Hooks, x, p0(), q(), r(), opts).expect("filter"),
            &PoseFixHooks,
            steps,
        ),
        other => {
            eprintln!(
                "unknown form `{other}` (additive, reuse, square_root, augmented, linear, linear_hooks, sequential, reuse_sequential, selecting)"
            );
            std::process::exit(2);
        }
    };
    let el = t.elapsed();
    println!(
        "{form}: {steps} steps, {:.3} µs/step (checksum {acc})",
        el.as_secs_f64() * 1e6 / steps.max(1) as f64
    );
}
