//! One predict+update at n = 6, m = 3, for every filter form:
//!
//! - `paper_slip_n6_m3`: the paper's slip kinematics (eq 9, Euler) on
//!   `[x, y, θ, i_R, i_L, δ]` with a pose measurement, the paper's sigma
//!   points (α = 1, β = 2, κ = 0): the setting of the performance targets;
//! - `ukf_step_n6_m3`: the earlier unicycle stand-in, kept for continuity.
//!
//! `cargo bench -p ukf-core --bench ukf_step`; instruction counts of the
//! same steps: `cargo xtask callgrind`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::{PaperSlip, PoseSensor, PoseSpace, Unicycle, p0, paper_x0, q, r, x0};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;
use ukf_core::dynamic::{DynAngles, Fixed};
use ukf_core::{
    AugmentedUkf, FilterOptions, ProcessModel, SigmaFilter, SigmaRedraw, SquareRootUkf, Ukf,
};

/// Time one predict+update of `f`.
fn step<F: SigmaFilter<6, 3, 2>, P: ProcessModel<6, 2>>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    mut f: F,
    model: &P,
    u: &SVector<f64, 2>,
) {
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.8);
    c.bench_function(name, |b| {
        b.iter(|| {
            f.predict(model, black_box(u), 0.02).unwrap();
            black_box(f.update(&PoseSensor, black_box(&z), u).unwrap().nis)
        })
    });
}

fn forms<P: ProcessModel<6, 2>>(
    c: &mut Criterion,
    group: &str,
    model: &P,
    x: SVector<f64, 6>,
    u: SVector<f64, 2>,
) {
    let opts = FilterOptions::default();
    let reuse = FilterOptions {
        redraw: SigmaRedraw::Reuse,
        ..opts
    };
    let mut g = c.benchmark_group(group);
    let add =
        |o| Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), o).unwrap();
    step(&mut g, "additive", add(opts), model, &u);
    step(&mut g, "additive_reuse", add(reuse), model, &u);
    let sr =
        SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x, p0(), q(), r(), opts)
            .unwrap();
    step(&mut g, "square_root", sr, model, &u);
    let aug = AugmentedUkf::<6, 3, 2, 6, 3, 15, 31, PoseSpace>::with_space(
        PoseSpace,
        x,
        p0(),
        q(),
        r(),
        opts,
    )
    .unwrap();
    step(&mut g, "augmented", aug, model, &u);
    let dynamic =
        Fixed::<6, 3, 2, _>::from_static(DynAngles(&[2]), x, p0(), q(), r(), opts).unwrap();
    step(&mut g, "dynamic", dynamic, model, &u);
    g.finish();
}

/// The unscented RTS smoother's backward pass over 1000 recorded steps of
/// the paper's slip model (per pass; divide by 999 for one backward step).
fn smoother(c: &mut Criterion) {
    let model = PaperSlip::PAPER;
    let u = SVector::<f64, 2>::new(16.0, 17.0);
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.8);
    let opts = FilterOptions::default();
    let mut f =
        Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, paper_x0(), p0(), q(), r(), opts)
            .unwrap();
    let mut pass = Vec::with_capacity(1000);
    for _ in 0..1000 {
        f.predict(&model, &u, 0.02).unwrap();
        f.update(&PoseSensor, &z, &u).unwrap();
        pass.push(ukf_core::RtsStep {
            mean: f.state(),
            cov: f.covariance(),
            u,
            dt: 0.02,
            q: f.process_noise(),
        });
    }
    let rts = ukf_core::UnscentedRts::<6, 13, _>::new(PoseSpace, opts).unwrap();
    let mut work = pass.clone();
    c.bench_function("paper_slip_n6_rts_pass_1000", |b| {
        b.iter(|| {
            work.copy_from_slice(&pass);
            rts.smooth(&model, black_box(&mut work)).unwrap();
            black_box(work[0].mean[0])
        })
    });
}

fn bench(c: &mut Criterion) {
    smoother(c);
    forms(
        c,
        "paper_slip_n6_m3",
        &PaperSlip::PAPER,
        paper_x0(),
        SVector::<f64, 2>::new(16.0, 17.0),
    );
    forms(
        c,
        "ukf_step_n6_m3",
        &Unicycle,
        x0(0.3),
        SVector::<f64, 2>::new(1.0, 0.3),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
