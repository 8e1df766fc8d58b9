//! Bags read as robot logs: CDR against rosbags' bytes, both storages and
//! every chunk codec, and every bad input (`docs/reliability.md`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use wmr_bag::msgs::{self, Header, JointState, Kind, PoseStamped, Time};
use wmr_bag::{BagError, Mapping, read};
use wmr_logs::robotlog::Channel;

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

/// `rosbags` 0.11.9 (Jazzy typestore) `serialize_cdr` of a JointState with
/// stamp (12 s, 500 ns), frame `base`, joints `l`, `right`, positions
/// 1.5, −2.25 and no velocities or efforts.
const JS: &str = "000100000c000000f401000005000000626173650000000002000000020000006c00000006000000726967687400000002000000000000000000f83f00000000000002c00000000000000000";
/// Its TFMessage: one transform world → robot at (3, 4), identity rotation.
const TF: &str = "0001000001000000050000000000000006000000776f726c6400000006000000726f626f7400000000000000000000000000084000000000000010400000000000000000000000000000000000000000000000000000000000000000000000000000f03f";

fn header(ns: i64, frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        },
        frame_id: frame.into(),
    }
}

fn joint_state(ns: i64, names: &[&str], position: Vec<f64>, velocity: Vec<f64>) -> JointState {
    JointState {
        header: header(ns, "base"),
        name: names.iter().map(|s| s.to_string()).collect(),
        position,
        velocity,
        effort: Vec::new(),
    }
}

#[test]
fn cdr_decodes_and_encodes_rosbags_bytes() {
    let js: JointState = msgs::decode(&hex(JS)).unwrap();
    assert_eq!(
        js,
        joint_state(12_000_000_500, &["l", "right"], vec![1.5, -2.25], vec![])
    );
    assert_eq!(msgs::encode(&js).unwrap(), hex(JS));
    let tf: msgs::TfMessage = msgs::decode(&hex(TF)).unwrap();
    assert_eq!(tf.transforms[0].child_frame_id, "robot");
    assert_eq!(tf.transforms[0].transform.translation.y, 4.0);
    assert_eq!(msgs::encode(&tf).unwrap(), hex(TF));
    // Truncated: an error, not a panic.
    let cut = &hex(JS)[..30];
    assert!(msgs::decode::<JointState>(cut).is_err());
    assert!(msgs::decode::<JointState>(&[0, 1]).is_err());
    assert!(msgs::decode::<JointState>(&[0, 7, 0, 0]).is_err());
}

/// The `ros2msg` schema text of a kind (its field names, which the reader
/// checks; types as the `.msg` files spell them).
fn schema(kind: Kind) -> String {
    kind.fields()
        .iter()
        .map(|f| format!("any_type {f}\n"))
        .collect()
}

/// One message to write: topic, kind, receive time (ns), CDR bytes.
type Msg = (&'static str, Kind, u64, Vec<u8>);

fn write_mcap(path: &Path, msgs: &[Msg], compression: Option<mcap::Compression>) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let mut channels: BTreeMap<&str, u16> = BTreeMap::new();
    for (topic, kind, t, data) in msgs {
        let id = match channels.get(topic) {
            Some(&id) => id,
            None => {
                let sid = w
                    .add_schema(kind.name(), "ros2msg", schema(*kind).as_bytes())
                    .unwrap();
                let id = w.add_channel(sid, topic, "cdr", &BTreeMap::new()).unwrap();
                channels.insert(topic, id);
                id
            }
        };
        let h = mcap::records::MessageHeader {
            channel_id: id,
            sequence: 0,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&h, data).unwrap();
    }
    w.finish().unwrap();
}

fn write_sqlite(path: &Path, msgs: &[Msg]) {
    let db = rusqlite::Connection::open(path).unwrap();
    db.execute_batch(
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
         serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, \
         timestamp INTEGER NOT NULL, data BLOB NOT NULL);",
    )
    .unwrap();
    let mut ids: Vec<&str> = Vec::new();
    for (topic, kind, t, data) in msgs {
        let id = match ids.iter().position(|x| x == topic) {
            Some(i) => i + 1,
            None => {
                ids.push(topic);
                db.execute(
                    "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                    (ids.len() as i64, topic, kind.name()),
                )
                .unwrap();
                ids.len()
            }
        };
        db.execute(
            "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
            (id as i64, *t as i64, data),
        )
        .unwrap();
    }
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wmr-bag-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Ten rows at 50 Hz: wheel speeds every row, a pose every other row.
fn robot(positions_only: bool) -> Vec<Msg> {
    let mut out = Vec::new();
    for k in 0..10i64 {
        let ns = 1_000_000_000_000 + k * 20_000_000;
        let (w, p) = (8.0 + 0.1 * k as f64, 0.16 * k as f64);
        let js = if positions_only {
            joint_state(
                ns,
                &["caster", "left", "right"],
                vec![0.0, p, 2.0 * p],
                vec![],
            )
        } else {
            joint_state(
                ns,
                &["caster", "left", "right"],
                vec![0.0, p, 2.0 * p],
                vec![0.0, w, 2.0 * w],
            )
        };
        out.push((
            "/joint_states",
            Kind::JointState,
            ns as u64 + 5,
            msgs::encode(&js).unwrap(),
        ));
        if k % 2 == 0 {
            let pose = PoseStamped {
                header: header(ns, "map"),
                pose: msgs::Pose {
                    position: msgs::Vector3 {
                        x: k as f64,
                        y: -1.0,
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
            out.push((
                "/mocap/pose",
                Kind::PoseStamped,
                ns as u64 + 9,
                msgs::encode(&pose).unwrap(),
            ));
        }
    }
    out
}

fn mapping() -> Mapping {
    Mapping {
        wheels: Some("/joint_states:left,right".parse().unwrap()),
        pose: Some("/mocap/pose".parse().unwrap()),
        ..Mapping::default()
    }
}

#[test]
fn every_storage_and_codec_reads_the_same_log() {
    let d = dir("storages");
    let msgs = robot(false);
    write_mcap(&d.join("plain.mcap"), &msgs, None);
    write_mcap(&d.join("zstd.mcap"), &msgs, Some(mcap::Compression::Zstd));
    write_mcap(&d.join("lz4.mcap"), &msgs, Some(mcap::Compression::Lz4));
    write_sqlite(&d.join("bag.db3"), &msgs);
    let logs: Vec<_> = ["plain.mcap", "zstd.mcap", "lz4.mcap", "bag.db3"]
        .iter()
        .map(|f| read(&d.join(f), &mapping()).unwrap())
        .collect();
    let log = &logs[0];
    assert!(logs.iter().all(|l| l == log));
    assert_eq!(log.samples.len(), 10);
    assert_eq!(log.channels, vec![Channel::Pose]);
    // Times from the first stamp, exact to the nanosecond.
    assert_eq!(log.samples[3].t, 0.06);
    assert_eq!(log.samples[3].wheels, Some([8.3, 16.6]));
    assert_eq!(
        log.samples[4].reading(Channel::Pose),
        Some(&[4.0, -1.0, 0.0][..])
    );
    assert!(log.samples[3].reading(Channel::Pose).is_none());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn positions_are_differenced_and_late_stamps_are_filed_in_order() {
    let d = dir("positions");
    let mut msgs = robot(true);
    // The pose of row 4 recorded last (a late message): filed by its stamp.
    let late = msgs.remove(
        msgs.iter()
            .position(|m| m.0 == "/mocap/pose" && m.2 % 1_000 == 9 && m.2 > 1_000_060_000_000)
            .unwrap(),
    );
    msgs.push(late);
    write_mcap(&d.join("bag.mcap"), &msgs, None);
    let log = read(&d.join("bag.mcap"), &mapping()).unwrap();
    assert_eq!(log.samples[0].wheels, None);
    for s in &log.samples[1..] {
        let [l, r] = s.wheels.unwrap();
        approx::assert_relative_eq!(l, 8.0, max_relative = 1e-9);
        approx::assert_relative_eq!(r, 16.0, max_relative = 1e-9);
    }
    let t: Vec<f64> = log.samples.iter().map(|s| s.t).collect();
    assert!(t.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(
        log.samples
            .iter()
            .filter(|s| s.reading(Channel::Pose).is_some())
            .count(),
        5
    );
    // By receive time instead: the late pose gets its own row.
    let m = Mapping {
        time: wmr_bag::TimeSource::Receive,
        ..mapping()
    };
    let by_receipt = read(&d.join("bag.mcap"), &m).unwrap();
    assert!(by_receipt.samples.len() > log.samples.len());
    std::fs::remove_dir_all(&d).unwrap();
}

fn err(bag: &Path, m: &Mapping) -> BagError {
    read(bag, m).unwrap_err()
}

#[test]
fn every_bad_input_is_a_typed_error() {
    let d = dir("bad");
    let bag = d.join("bag.mcap");
    write_mcap(&bag, &robot(false), None);
    let e = err(
        &bag,
        &Mapping {
            pose: Some("/camera".parse().unwrap()),
            ..mapping()
        },
    );
    assert!(
        matches!(&e, BagError::NoSuchTopic { available, .. } if available.len() == 2),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("/joint_states (sensor_msgs/msg/JointState)"),
        "{e}"
    );
    let e = err(
        &bag,
        &Mapping {
            heading: Some("/joint_states".parse().unwrap()),
            ..mapping()
        },
    );
    assert!(matches!(e, BagError::WrongType { .. }), "{e}");
    let e = err(
        &bag,
        &Mapping {
            wheels: Some("/joint_states:left,rear".parse().unwrap()),
            ..mapping()
        },
    );
    assert!(
        matches!(&e, BagError::NoSuchJoint { joint, names, .. } if joint == "rear" && names.len() == 3),
        "{e}"
    );
    let e = err(
        &bag,
        &Mapping {
            wheels: Some("/joint_states".parse().unwrap()),
            ..mapping()
        },
    );
    assert!(matches!(e, BagError::BadMapping { .. }), "{e}");
    let e = err(
        &bag,
        &Mapping {
            wheels: None,
            ..mapping()
        },
    );
    assert!(matches!(e, BagError::BadMapping { .. }), "{e}");
    // Truncated MCAP, garbage sqlite, not a bag at all.
    let bytes = std::fs::read(&bag).unwrap();
    std::fs::write(d.join("cut.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(
        err(&d.join("cut.mcap"), &mapping()),
        BagError::Corrupt { .. }
    ));
    let mut db = b"SQLite format 3\0".to_vec();
    db.extend_from_slice(&[0xAB; 600]);
    std::fs::write(d.join("bad.db3"), &db).unwrap();
    assert!(matches!(
        err(&d.join("bad.db3"), &mapping()),
        BagError::Corrupt { .. }
    ));
    std::fs::write(d.join("notes.txt"), b"hello").unwrap();
    assert!(matches!(
        err(&d.join("notes.txt"), &mapping()),
        BagError::NotABag { .. }
    ));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_messages_and_schemas_are_named() {
    let d = dir("messages");
    // A message that does not decode: the topic and its index.
    let mut msgs = robot(false);
    msgs[2].3.truncate(12);
    write_sqlite(&d.join("bag.db3"), &msgs);
    let e = err(&d.join("bag.db3"), &mapping());
    assert!(
        matches!(&e, BagError::Decode { topic, index: 1, .. } if topic == "/joint_states"),
        "{e}"
    );
    // A schema that is not its type's.
    let bag = d.join("schema.mcap");
    let file = std::fs::File::create(&bag).unwrap();
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .create(file)
        .unwrap();
    let sid = w
        .add_schema(
            Kind::JointState.name(),
            "ros2msg",
            b"float64 x\nfloat64 y\n",
        )
        .unwrap();
    let id = w
        .add_channel(sid, "/joint_states", "cdr", &BTreeMap::new())
        .unwrap();
    let h = mcap::records::MessageHeader {
        channel_id: id,
        sequence: 0,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(&h, &robot(false)[0].3).unwrap();
    w.finish().unwrap();
    drop(w);
    let m = Mapping {
        pose: None,
        ..mapping()
    };
    assert!(matches!(err(&bag, &m), BagError::SchemaMismatch { .. }));
    // A measurement before any wheel speed, past the first row.
    let late_wheels: Vec<Msg> = robot(false)
        .into_iter()
        .filter(|m| m.0 != "/joint_states" || m.2 > 1_000_050_000_000)
        .collect();
    write_mcap(&d.join("late.mcap"), &late_wheels, None);
    let e = err(&d.join("late.mcap"), &mapping());
    assert!(
        matches!(e, BagError::NoInputBeforeMeasurement { .. }),
        "{e}"
    );
    // A non-finite wheel speed.
    let mut nan = robot(false);
    let js = joint_state(
        1_000_000_000_000,
        &["left", "right"],
        vec![0.0, 0.0],
        vec![f64::NAN, 1.0],
    );
    nan[0].3 = msgs::encode(&js).unwrap();
    write_mcap(&d.join("nan.mcap"), &nan, None);
    assert!(matches!(
        err(&d.join("nan.mcap"), &mapping()),
        BagError::NotFinite { index: 0, .. }
    ));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bag_over_the_limit_is_refused_before_it_is_read() {
    let d = dir("large");
    let big = d.join("big.mcap");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(wmr_bag::MAX_BAG_BYTES + 1).unwrap();
    assert!(matches!(err(&big, &mapping()), BagError::TooLarge { .. }));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_record_the_mcap_reader_panics_on_is_a_corrupt_file() {
    // Found by the fuzz target `bag`: mcap 0.26's linear reader indexes past
    // a malformed chunk record's end. The reader's panic is caught.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap-reader-panic.mcap");
    let e = err(&path, &mapping());
    assert!(matches!(e, BagError::Corrupt { .. }), "{e}");
}

#[test]
fn a_length_past_its_record_is_refused_before_it_is_allocated() {
    // Found by the fuzz target `bag`: a record whose length field claims
    // 3.3 GB, which mcap 0.26 would allocate before reading. Only schema,
    // channel and message records are parsed, after their lengths are
    // checked against the record.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap-huge-length.mcap");
    assert!(read(&path, &mapping()).is_err());
}
