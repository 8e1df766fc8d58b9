//! One predict+update at n = 6, m = 3 on a nonlinear unicycle-like model, for
//! the additive, square-root and augmented forms.
//!
//! `cargo bench -p ukf-core --bench ukf_step`

#[path = "../tests/common/mod.rs"]
mod common;

use common::{PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;
use ukf_core::{AdditiveNoise, AugmentedUkf, FilterOptions, SquareRootUkf, Ukf};

fn bench(c: &mut Criterion) {
    let u = SVector::<f64, 2>::new(1.0, 0.3);
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.3);
    let opts = FilterOptions::default();
    let mut g = c.benchmark_group("ukf_step_n6_m3");
    {
        let mut f =
            Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x0(0.3), p0(), q(), r(), opts)
                .unwrap();
        g.bench_function("additive", |b| {
            b.iter(|| {
                f.predict(&Unicycle, black_box(&u), 0.02).unwrap();
                black_box(f.update(&PoseSensor, black_box(&z), &u).unwrap().nis)
            })
        });
    }
    {
        let mut f = SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(
            PoseSpace,
            x0(0.3),
            p0(),
            q(),
            r(),
            opts,
        )
        .unwrap();
        g.bench_function("square_root", |b| {
            b.iter(|| {
                f.predict(&Unicycle, black_box(&u), 0.02).unwrap();
                black_box(f.update(&PoseSensor, black_box(&z), &u).unwrap().nis)
            })
        });
    }
    {
        let mut f = AugmentedUkf::<6, 3, 2, 6, 3, 15, 31, PoseSpace>::with_space(
            PoseSpace,
            x0(0.3),
            p0(),
            q(),
            r(),
            opts,
        )
        .unwrap();
        g.bench_function("augmented", |b| {
            b.iter(|| {
                f.predict(&AdditiveNoise(Unicycle), black_box(&u), 0.02)
                    .unwrap();
                black_box(
                    f.update(&AdditiveNoise(PoseSensor), black_box(&z), &u)
                        .unwrap()
                        .nis,
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
