//! The ROS 2 bag reader on arbitrary bytes: no panic. The first byte picks
//! the storage (even: MCAP, odd: sqlite3); the rest is the file, read with
//! a TurtleBot-style mapping. A bag that reads gives a log whose times
//! increase and whose values are finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use wmr_bag::{Mapping, read};

fuzz_target!(|data: &[u8]| {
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
