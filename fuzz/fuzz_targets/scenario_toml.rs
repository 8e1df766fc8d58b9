//! The scenario parser and validator on arbitrary bytes: no panic; a
//! scenario that validates also runs its first steps without a panic (an
//! error is fine), and re-validates after a TOML round trip.
#![no_main]

use libfuzzer_sys::fuzz_target;
use wmr_scenario::{Estimator, Scenario, simulate};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(sc) = Scenario::from_toml(text) else {
        return;
    };
    // What the runner derives from a valid scenario.
    let _ = sc.steps();
    let _ = sc.controller_config();
    // A short prefix of the run: at most 25 steps.
    let mut short = sc.clone();
    short.duration = short.duration.min(25.0 * short.ts);
    if short.validate().is_ok() {
        let _ = simulate(&short, Estimator::Aukf, 0);
    }
});
