//! The robot-log reader on arbitrary bytes: no panic. A log that parses
//! writes back to text that parses to the same log, and runs through the
//! estimator of `paper-line` (filter and smoother) without a panic (an
//! error is fine), giving finite estimates when it succeeds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use wmr_logs::robotlog::RobotLog;
use wmr_scenario::{Estimator, Scenario};

fuzz_target!(|data: &[u8]| {
    let Ok(log) = RobotLog::parse(data, "fuzz.csv") else {
        return;
    };
    let mut text = Vec::new();
    log.write(&mut text).expect("writing to a Vec cannot fail");
    let again = RobotLog::parse(text.as_slice(), "again.csv").expect("a written log parses");
    assert_eq!(again, log);
    // A short prefix through the estimator.
    let mut short = log;
    short.samples.truncate(50);
    let sc = Scenario::builtin("paper-line").expect("built-in");
    if let Ok(e) = wmr_logs::estimate::estimate(&sc, Estimator::Ukf, &short, &mut |_| {}) {
        for r in &e.rows {
            assert!(r.filtered.iter().chain(&r.smoothed).all(|v| v.is_finite()));
        }
    }
});
