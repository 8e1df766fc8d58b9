//! One closed-loop step and whole paper scenarios, without plotting; the
//! paper's sensors (pose and velocity, m = 6), a pose-only variant (m = 3)
//! and the sequential Cholesky order (`estimator.factor`; the default is
//! the pipelined one).
//!
//! `cargo bench -p wmr-scenario --bench scenario`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wmr_scenario::{Estimator, Scenario, monte_carlo, simulate};

fn bench(c: &mut Criterion) {
    let line = Scenario::builtin("paper-line").unwrap();
    let circle = Scenario::builtin("paper-circle").unwrap();
    let mut g = c.benchmark_group("scenario");
    g.sample_size(30);
    for kind in [Estimator::Ukf, Estimator::Aukf] {
        g.bench_function(format!("paper_line_20s_{}", kind.name()), |b| {
            b.iter(|| black_box(simulate(&line, kind, 0).unwrap().rows.len()))
        });
    }
    // The same line with a pose-only sensor (m = 3 instead of 6).
    let mut pose_only = line.clone();
    pose_only.sensors.kind = wmr_scenario::SensorKind::Pose;
    g.bench_function("paper_line_20s_aukf_m3", |b| {
        b.iter(|| black_box(simulate(&pose_only, Estimator::Aukf, 0).unwrap().rows.len()))
    });
    // The line with the sequential Cholesky order (`estimator.factor`).
    let mut sequential = line.clone();
    sequential.estimator.factor = ukf_core::FactorOrder::Sequential;
    g.bench_function("paper_line_20s_aukf_sequential", |b| {
        b.iter(|| {
            black_box(
                simulate(&sequential, Estimator::Aukf, 0)
                    .unwrap()
                    .rows
                    .len(),
            )
        })
    });
    g.bench_function("paper_circle_40s_aukf", |b| {
        b.iter(|| black_box(simulate(&circle, Estimator::Aukf, 0).unwrap().rows.len()))
    });
    // One step: the 20 s run has 1000.
    let mut one = line.clone();
    one.duration = one.ts;
    g.bench_function("one_closed_loop_step_aukf", |b| {
        b.iter(|| black_box(simulate(&one, Estimator::Aukf, 0).unwrap().rows.len()))
    });
    g.sample_size(10);
    for threads in [1, 2] {
        g.bench_function(format!("monte_carlo_16_runs_{threads}_threads"), |b| {
            b.iter(|| {
                black_box(
                    monte_carlo(&line, Estimator::Aukf, 0, 16, threads, &|| {})
                        .unwrap()
                        .runs
                        .len(),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
