//! Whole passes for instruction counts: `cargo run --release -p wmr-logs
//! --example pass_loop -- <passes> <case>` runs one case `<passes>` times
//! (`cargo xtask callgrind` runs it under valgrind twice and divides the
//! difference by the extra passes, so the set-up is not counted).
//!
//! Cases, all on the built-in `paper-line` (20 s, 1000 control steps):
//! - `aukf_line`: the closed loop with the AUKF, the paper's sensors (m = 6);
//! - `aukf_line_m3`: the same with a pose-only sensor (m = 3);
//! - `aukf_line_sequential`: `aukf_line` with the sequential Cholesky order
//!   (`estimator.factor = "sequential"`, the default before issue 27's
//!   twelfth stop);
//! - `ukf_line`: the closed loop with the fixed-noise UKF;
//! - `oracle_line`: the closed loop with the controller given the true
//!   pose and slip (no filter: what the loop costs besides the estimate);
//! - `likelihood`: one `wmr tune` likelihood evaluation on a 1000-row log;
//! - `estimate`: one `wmr estimate` forward pass and smoother on that log.

use std::hint::black_box;
use wmr_scenario::{Estimator, Scenario, SensorKind, simulate};

/// The cases, in the order `cargo xtask callgrind` prints them.
const CASES: [&str; 7] = [
    "aukf_line",
    "aukf_line_m3",
    "aukf_line_sequential",
    "ukf_line",
    "oracle_line",
    "likelihood",
    "estimate",
];

fn main() {
    let mut args = std::env::args().skip(1);
    let passes: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(10);
    let case = args.next().unwrap_or_else(|| CASES[0].to_owned());
    let line = Scenario::builtin("paper-line").expect("the built-in paper-line");
    let mut pose_only = line.clone();
    pose_only.sensors.kind = SensorKind::Pose;
    let mut sequential = line.clone();
    sequential.estimator.factor = ukf_core::FactorOrder::Sequential;
    let (_, log) =
        wmr_logs::simulate_with_log(&line, Estimator::Ukf, 0).expect("a log of the line");
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..passes {
        acc += match case.as_str() {
            "aukf_line" => rows(&line, Estimator::Aukf),
            "aukf_line_m3" => rows(&pose_only, Estimator::Aukf),
            "aukf_line_sequential" => rows(&sequential, Estimator::Aukf),
            "ukf_line" => rows(&line, Estimator::Ukf),
            "oracle_line" => rows(&line, Estimator::Oracle),
            "likelihood" => wmr_logs::estimate::log_likelihood(&line, Estimator::Ukf, &log)
                .expect("the likelihood pass"),
            "estimate" => {
                let e = wmr_logs::estimate::estimate(&line, Estimator::Ukf, &log, &mut |_| {})
                    .expect("the estimate pass");
                e.rows.len() as f64
            }
            other => panic!("unknown case `{other}` ({})", CASES.join(", ")),
        };
    }
    let per = t.elapsed().as_secs_f64() * 1e3 / passes.max(1) as f64;
    println!("{case}: {passes} passes, {per:.3} ms/pass (checksum {acc})");
}

/// One closed-loop run; its final estimate's x, to keep the run alive.
fn rows(sc: &Scenario, kind: Estimator) -> f64 {
    let run = black_box(simulate(sc, kind, 0).expect("the closed loop"));
    run.rows.last().map_or(0.0, |r| r.est_x)
}
