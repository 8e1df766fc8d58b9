//! The robot-log passes of `wmr estimate` and `wmr tune` on a log of the
//! paper's line (criterion group `scenario`, as before the crate split).
//!
//! `cargo bench -p wmr-logs --bench logs`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wmr_scenario::{Estimator, Scenario};

fn bench(c: &mut Criterion) {
    let line = Scenario::builtin("paper-line").unwrap();
    let mut g = c.benchmark_group("scenario");
    g.sample_size(30);
    // A robot log of the line (1000 rows, pose and velocity): the forward
    // pass and smoother of `wmr estimate`, and one likelihood evaluation of
    // `wmr tune` (the fit is a few thousand of them).
    let (_, log) = wmr_logs::simulate_with_log(&line, Estimator::Ukf, 0).unwrap();
    g.bench_function("estimate_paper_line_log_1000_rows", |b| {
        b.iter(|| {
            let e = wmr_logs::estimate::estimate(&line, Estimator::Ukf, &log, &mut |_| {});
            black_box(e.unwrap().rows.len())
        })
    });
    g.bench_function("log_likelihood_paper_line_log_1000_rows", |b| {
        b.iter(|| {
            black_box(wmr_logs::estimate::log_likelihood(&line, Estimator::Ukf, &log).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
