//! The ROS 2 bag reader on arbitrary bytes: no panic. The first byte picks
//! the storage (even: MCAP, odd: sqlite3); the rest is the file, read with
//! a TurtleBot-style mapping. A bag that reads gives a log whose times
//! increase and whose values are finite.
//!
//! The `mcap` crate (0.26) panics on some malformed chunk records;
//! `wmr-bag` catches that panic around the reader's step and reports the
//! file as corrupt. libfuzzer's panic hook aborts before any unwinding, so
//! this target lets panics located in the `mcap` crate unwind to that
//! guard; every other panic aborts as usual.
#![no_main]

use libfuzzer_sys::fuzz_target;
use wmr_bag::{Mapping, read};

fn tolerate_mcap_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let fuzzer = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let upstream = info.location().is_some_and(|l| l.file().contains("/mcap-0."));
            if !upstream {
                fuzzer(info);
            }
        }));
    });
}

fuzz_target!(|data: &[u8]| {
    tolerate_mcap_panics();
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    let ext = if pick % 2 == 0 { "mcap" } else { "db3" };
    let path = std::env::temp_dir().join(format!("wmr-fuzz-bag-{}.{ext}", std::process::id()));
    if std::fs::write(&path, bytes).is_err() {
        return;
    }
    let m = Mapping {
        wheels: Some("/joint_states:left_wheel_joint,right_wheel_joint".parse().unwrap()),
        pose: Some("/mocap/pose".parse().unwrap()),
        ..Mapping::default()
    };
    if let Ok(log) = read(&path, &m) {
        assert!(log.samples.windows(2).all(|w| w[0].t < w[1].t));
        for s in &log.samples {
            assert!(s.wheels.iter().flatten().all(|v| v.is_finite()));
        }
    }
    let _ = std::fs::remove_file(&path);
});
