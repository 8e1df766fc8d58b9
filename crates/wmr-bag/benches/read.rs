//! A 10-minute bag (JointState at 50 Hz: 30 000 messages; PoseStamped at
//! 20 Hz), zstd-chunked MCAP: read as a robot log, and read then estimated
//! (`wmr estimate`'s pass: the UKF and the RTS smoother). Target: ≤ 1 s
//! for both (docs/performance.md).

use std::collections::BTreeMap;

use criterion::{Criterion, criterion_group, criterion_main};
use wmr_bag::msgs::{self, Header, JointState, Kind, PoseStamped, Time};
use wmr_bag::{Mapping, read};

fn header(ns: i64) -> Header {
    Header {
        stamp: Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        },
        frame_id: "base".into(),
    }
}

fn write_bag(path: &std::path::Path) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(file)
        .unwrap();
    let schema = |k: Kind| {
        k.fields()
            .iter()
            .map(|f| format!("t {f}\n"))
            .collect::<String>()
    };
    let js = w
        .add_schema(
            Kind::JointState.name(),
            "ros2msg",
            schema(Kind::JointState).as_bytes(),
        )
        .unwrap();
    let ps = w
        .add_schema(
            Kind::PoseStamped.name(),
            "ros2msg",
            schema(Kind::PoseStamped).as_bytes(),
        )
        .unwrap();
    let (cj, cp) = (
        w.add_channel(js, "/joint_states", "cdr", &BTreeMap::new())
            .unwrap(),
        w.add_channel(ps, "/mocap/pose", "cdr", &BTreeMap::new())
            .unwrap(),
    );
    for k in 0..30_000i64 {
        let ns = k * 20_000_000;
        let t = k as f64 * 0.02;
        let m = JointState {
            header: header(ns),
            name: vec!["left_wheel_joint".into(), "right_wheel_joint".into()],
            position: vec![0.0, 0.0],
            velocity: vec![8.0 + (0.1 * t).sin(), 8.0 + (0.1 * t).cos()],
            effort: vec![],
        };
        let h = |c| mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: ns as u64,
            publish_time: ns as u64,
        };
        w.write_to_known_channel(&h(cj), &msgs::encode(&m).unwrap())
            .unwrap();
        if k % 5 == 0 || k % 5 == 2 {
            let p = PoseStamped {
                header: header(ns),
                pose: msgs::Pose {
                    position: msgs::Vector3 {
                        x: t,
                        y: 0.5 * t,
                        z: 0.0,
                    },
                    orientation: msgs::Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    },
                },
            };
            w.write_to_known_channel(&h(cp), &msgs::encode(&p).unwrap())
                .unwrap();
        }
    }
    w.finish().unwrap();
}

fn bench(c: &mut Criterion) {
    let path = std::env::temp_dir().join(format!("wmr-bag-bench-{}.mcap", std::process::id()));
    write_bag(&path);
    let m = Mapping {
        wheels: Some(
            "/joint_states:left_wheel_joint,right_wheel_joint"
                .parse()
                .unwrap(),
        ),
        pose: Some("/mocap/pose".parse().unwrap()),
        ..Mapping::default()
    };
    let sc = wmr_scenario::Scenario::builtin("paper-line").unwrap();
    let mut g = c.benchmark_group("bag_10_minutes");
    g.sample_size(10);
    g.bench_function("read", |b| b.iter(|| read(&path, &m).unwrap()));
    g.bench_function("read_and_estimate", |b| {
        b.iter(|| {
            let log = read(&path, &m).unwrap();
            wmr_logs::estimate::estimate(&sc, wmr_scenario::Estimator::Ukf, &log, &mut |_| {})
                .unwrap()
        })
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, bench);
criterion_main!(benches);
