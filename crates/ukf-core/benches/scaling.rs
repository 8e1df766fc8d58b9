//! One predict+update against the state size n (m = n/2): the static
//! `SMatrix` filter, the faer-backed `DynUkf`, and a nalgebra `DMatrix`
//! implementation of the same additive UKF as the baseline.
//!
//! `cargo bench -p ukf-core --bench scaling` (then `cargo xtask bench-plot`).
//!
//! Model: a chain `x'_i = x_i + dt·g(x_{i+1})`, measuring the first m
//! states. Group `ukf_scaling`: `g = sin` (libm's sine at every entry of
//! every point, the same cost in every backend); group
//! `ukf_scaling_rational`: `g(x) = x / (1 + x²)` (bounded like the sine, a
//! few flops), where the backends' linear algebra is what differs.

mod chain;

use chain::{Chain, DMatrixUkf, DT, Link, Rational, Sine};
use criterion::{BenchmarkId, Criterion};
use faer::Mat;
use nalgebra::{DVector, SMatrix, SVector};
use std::hint::black_box;
use ukf_core::SigmaFilter;
use ukf_core::dynamic::{DynEuclidean, DynUkf};
use ukf_core::{FilterOptions, Ukf};

const SIZES: [usize; 6] = [6, 12, 30, 60, 120, 240];

macro_rules! static_bench {
    ($g:expr, $n:literal, $m:literal, $s:literal) => {{
        let mut f = Ukf::<$n, $m, 1, $s>::new(
            SVector::repeat(0.1),
            SMatrix::identity(),
            SMatrix::identity() * 1e-3,
            SMatrix::identity() * 0.1,
            FilterOptions::default(),
        )
        .unwrap();
        let u = SVector::<f64, 1>::zeros();
        let z = SVector::<f64, $m>::repeat(0.2);
        $g.bench_with_input(BenchmarkId::new("static", $n), &$n, |b, _| {
            b.iter(|| {
                f.predict(&Chain(Sine), &u, DT).unwrap();
                black_box(f.update(&Chain(Sine), black_box(&z), &u).unwrap().nis)
            })
        });
    }};
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("ukf_scaling");
    g.sample_size(20);
    static_bench!(g, 6, 3, 13);
    static_bench!(g, 12, 6, 25);
    static_bench!(g, 30, 15, 61);
    static_bench!(g, 60, 30, 121);
    static_bench!(g, 120, 60, 241);
    for n in SIZES {
        backends(&mut g, n, Chain(Sine));
    }
    g.finish();
    let mut g = c.benchmark_group("ukf_scaling_rational");
    g.sample_size(20);
    for n in [60, 120, 240] {
        backends(&mut g, n, Chain(Rational));
    }
    g.finish();
}

/// The faer and the `DMatrix` filter at size `n` on `model`.
fn backends<L: Link>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
    model: Chain<L>,
) {
    let m = n / 2;
    let eye = |k: usize, v: f64| Mat::from_fn(k, k, |i, j| if i == j { v } else { 0.0 });
    let mut f = DynUkf::new(
        DynEuclidean,
        &vec![0.1; n],
        eye(n, 1.0),
        eye(n, 1e-3),
        eye(m, 0.1),
        1,
        FilterOptions::default(),
    )
    .unwrap();
    let z = vec![0.2; m];
    g.bench_with_input(BenchmarkId::new("faer", n), &n, |b, _| {
        b.iter(|| {
            f.predict(&model, &[0.0], DT).unwrap();
            black_box(f.update(&model, black_box(&z), &[0.0]).unwrap().nis)
        })
    });
    let mut d = DMatrixUkf::new(n, m);
    let zd = DVector::from_element(m, 0.2);
    g.bench_with_input(BenchmarkId::new("nalgebra_dmatrix", n), &n, |b, _| {
        b.iter(|| d.step::<L>(black_box(&zd)))
    });
}

fn main() {
    // The static filter keeps N × (2N + 1) matrices on the stack: give the
    // benchmark thread room for n = 120.
    std::thread::Builder::new()
        .stack_size(512 << 20)
        .spawn(|| {
            let mut c = Criterion::default().configure_from_args();
            bench(&mut c);
            c.final_summary();
        })
        .expect("spawn the benchmark thread")
        .join()
        .expect("benchmark thread");
}
