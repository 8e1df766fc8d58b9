//! One UKF predict+update at n = 6, m = 3 with and without each adaptation
//! scheme (window L = 100), on the unicycle model of `ukf-core`'s tests.
//!
//! `cargo bench -p ukf-adaptive --bench adaptive_step`

#[path = "../../ukf-core/tests/common/mod.rs"]
mod common;

use common::{PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;
use ukf_adaptive::{
    AdaptOptions, CovarianceMatching, ForgettingFactor, InnovationMatching, NoiseAdapter,
    ResidualMatching, SageHusa, adapt_step,
};
use ukf_core::SigmaFilter;
use ukf_core::{FilterOptions, Ukf};

type Filter = Ukf<6, 3, 2, 13, PoseSpace>;

fn filter() -> Filter {
    Filter::with_space(PoseSpace, x0(0.3), p0(), q(), r(), FilterOptions::default()).unwrap()
}

fn bench(c: &mut Criterion) {
    let u = SVector::<f64, 2>::new(1.0, 0.3);
    let mut g = c.benchmark_group("adaptive_step_n6_m3_L100");
    let mut k = 0usize;
    // Measurements that wobble so the windows see varied innovations.
    let mut z = move || {
        k += 1;
        let t = k as f64 * 0.02;
        SVector::<f64, 3>::new(0.02 * t.sin(), 0.01 * (3.0 * t).cos(), 0.3 + 0.01 * t.sin())
    };
    {
        let mut f = filter();
        g.bench_function("none", |b| {
            b.iter(|| {
                f.predict(&Unicycle, black_box(&u), 0.02).unwrap();
                black_box(f.update(&PoseSensor, &z(), &u).unwrap().nis)
            })
        });
    }
    // The paper's scheme adapts both Q and R.
    let o = AdaptOptions {
        target: ukf_adaptive::AdaptTarget::Both,
        ..AdaptOptions::default()
    };
    let schemes: Vec<Box<dyn NoiseAdapter<6, 3>>> = vec![
        Box::new(CovarianceMatching::<6, 3, 100>::new(100, q(), r(), o).unwrap()),
        Box::new(InnovationMatching::<6, 3, 100>::new(100, q(), r(), o).unwrap()),
        Box::new(ResidualMatching::<6, 3, 100>::new(100, q(), r(), o).unwrap()),
        Box::new(ForgettingFactor::<6, 3>::new(0.99, q(), r(), o).unwrap()),
        Box::new(SageHusa::<6, 3>::new(0.99, q(), r(), o).unwrap()),
    ];
    for mut s in schemes {
        let mut f = filter();
        let needs = s.needs_posterior_spread();
        g.bench_function(s.name(), |b| {
            b.iter(|| {
                f.predict(&Unicycle, black_box(&u), 0.02).unwrap();
                f.update(&PoseSensor, &z(), &u).unwrap();
                if needs {
                    let hph = f.measurement_spread(&PoseSensor, &u).unwrap();
                    adapt_step(&mut f, s.as_mut(), Some(&hph)).unwrap();
                } else {
                    adapt_step(&mut f, s.as_mut(), None).unwrap();
                }
                black_box(f.process_noise()[(0, 0)])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
