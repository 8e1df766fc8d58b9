//! The estimate back as a rosbag2 bag (`wmr estimate --bag-out DIR`): an
//! MCAP file in the `ros2` profile (`ros2msg` schemas, CDR, the QoS
//! metadata rosbag2 writes) and its `metadata.yaml`, which `ros2 bag play`
//! reads.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use wmr_logs::estimate::Estimation;
use wmr_logs::robotlog::RobotLog;
use wmr_scenario::output::{Overwrite, build_dir_atomically};

use crate::error::BagError;
use crate::msgs::{self, Fixed, Header, Odometry, Pose, PoseWithCovariance, Quaternion, Time};
use crate::msgs::{Kind, Twist, TwistWithCovariance, Vector3};

/// The slip message's type: `wmr_msgs/msg/SlipEstimate`.
pub const SLIP_TYPE: &str = "wmr_msgs/msg/SlipEstimate";

/// `wmr_msgs/msg/SlipEstimate`: the slip states of Cui et al. (i_L, i_R, δ)
/// with their standard deviations. Its definition is embedded in the bag.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SlipEstimate {
    /// Header (the estimate's stamp, frame `base_link`).
    pub header: Header,
    /// i_L.
    pub i_l: f64,
    /// i_R.
    pub i_r: f64,
    /// δ.
    pub delta: f64,
    /// σ of i_L.
    pub sd_i_l: f64,
    /// σ of i_R.
    pub sd_i_r: f64,
    /// σ of δ.
    pub sd_delta: f64,
}

const SEP: &str =
    "================================================================================\n";

fn section(name: &str, body: &str) -> String {
    format!("{SEP}MSG: {name}\n{body}")
}

fn header_sections() -> String {
    section(
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ) + &section("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n")
}

/// The `ros2msg` text of [`SLIP_TYPE`].
fn slip_schema() -> String {
    "# The slip of Cui et al. (eq 5): i_L, i_R and delta, with their standard\n\
     # deviations, as estimated by wmr (github: the AUKF slip-estimating WMR workspace).\n\
     std_msgs/Header header\nfloat64 i_l\nfloat64 i_r\nfloat64 delta\n\
     float64 sd_i_l\nfloat64 sd_i_r\nfloat64 sd_delta\n"
        .to_string()
        + &header_sections()
}

/// An input topic's messages as recorded, passed through into the
/// estimate's bag.
#[derive(Clone, Debug, PartialEq)]
pub struct Passthrough {
    /// The topic.
    pub topic: String,
    /// Its type.
    pub type_name: String,
    /// Its `ros2msg` definition: the bag's own (MCAP), or the built-in one
    /// of its type ([`Kind::definition`]).
    pub schema: Vec<u8>,
    /// Receive time (ns) and CDR bytes of each message.
    pub messages: Vec<(u64, Vec<u8>)>,
}

/// The mapped topics of `bag`, message for message as recorded.
///
/// # Errors
///
/// As [`read`](crate::read)'s storage errors.
pub fn inputs(bag: &Path, mapping: &crate::Mapping) -> Result<Vec<Passthrough>, BagError> {
    let wanted = mapping.topics();
    let mut out: Vec<Passthrough> = Vec::new();
    crate::storage::for_each(bag, &mut |raw| {
        if !wanted.contains(&raw.topic) {
            return Ok(());
        }
        let i = match out.iter().position(|p| p.topic == raw.topic) {
            Some(i) => i,
            None => {
                let schema = match (raw.schema, Kind::of_type(raw.type_name)) {
                    (Some(s), _) => s.to_vec(),
                    (None, Some(k)) => k.definition().into_bytes(),
                    (None, None) => Vec::new(),
                };
                out.push(Passthrough {
                    topic: raw.topic.to_string(),
                    type_name: raw.type_name.to_string(),
                    schema,
                    messages: Vec::new(),
                });
                out.len() - 1
            }
        };
        out[i].messages.push((raw.log_time, raw.data.to_vec()));
        Ok(())
    })?;
    Ok(out)
}

/// The QoS rosbag2 records for a reliable, volatile topic (what `ros2 bag
/// play` offers when it replays it).
const QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// The topics written, with their types.
pub const TOPICS: [(&str, &str); 4] = [
    ("/wmr/odometry/filtered", "nav_msgs/msg/Odometry"),
    ("/wmr/odometry/smoothed", "nav_msgs/msg/Odometry"),
    ("/wmr/slip/filtered", SLIP_TYPE),
    ("/wmr/slip/smoothed", SLIP_TYPE),
];

fn stamp(ns: i64) -> Time {
    Time {
        sec: ns.div_euclid(1_000_000_000) as i32,
        nanosec: ns.rem_euclid(1_000_000_000) as u32,
    }
}

fn odometry(h: &Header, x: &[f64; 6], sd: &[f64; 6], body: [f64; 2]) -> Odometry {
    let (s, c) = (0.5 * x[2]).sin_cos();
    let mut cov = [0.0; 36];
    for (i, j) in [(0, 0), (1, 1), (5, 2)] {
        cov[i * 6 + i] = sd[j] * sd[j];
    }
    let v3 = |x, y, z| Vector3 { x, y, z };
    Odometry {
        header: h.clone(),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: v3(x[0], x[1], 0.0),
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: s,
                    w: c,
                },
            },
            covariance: Fixed(cov),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: v3(body[0], 0.0, 0.0),
                angular: v3(0.0, 0.0, body[1]),
            },
            covariance: Fixed([0.0; 36]),
        },
    }
}

fn slip(h: &Header, x: &[f64; 6], sd: &[f64; 6]) -> SlipEstimate {
    SlipEstimate {
        header: h.clone(),
        i_l: x[4],
        i_r: x[3],
        delta: x[5],
        sd_i_l: sd[4],
        sd_i_r: sd[3],
        sd_delta: sd[5],
    }
}

fn encode<T: Serialize>(m: &T) -> Result<Vec<u8>, BagError> {
    msgs::encode(m).map_err(|detail| BagError::Write {
        path: "message".into(),
        detail,
    })
}

/// Write `est` (of `log`, whose t = 0 is `origin_ns` after the epoch) as a
/// rosbag2 bag in the directory `dir` (atomically; a directory `wmr` did not
/// write is replaced only with `overwrite`): `nav_msgs/Odometry` of the
/// filtered and the smoothed pose (covariance: the σ of x, y, θ) with the
/// body twist of eq 6 from the log's input and the estimated slip, and
/// [`SLIP_TYPE`] of the filtered and the smoothed slip with its σ; and the
/// `inputs` topics as they were recorded.
///
/// # Errors
///
/// [`BagError::Write`], or the output's refusal.
pub fn write_estimate(
    dir: &Path,
    overwrite: Overwrite,
    est: &Estimation,
    log: &RobotLog,
    robot: &wmr_slip::Robot,
    origin_ns: i64,
    inputs: &[Passthrough],
) -> Result<(), BagError> {
    let wheels = log.in_wheel_speeds(robot);
    build_dir_atomically(dir, overwrite, |tmp| {
        let name = dir
            .file_name()
            .map_or("estimate".into(), |n| n.to_string_lossy().into_owned());
        let file = format!("{name}_0.mcap");
        let path = tmp.join(&file);
        let counts = write_mcap(&path, est, &wheels, robot, origin_ns, inputs)?;
        let meta = metadata(&file, &counts, est, origin_ns, inputs);
        wmr_scenario::output::write_atomic(&tmp.join("metadata.yaml"), meta.as_bytes())?;
        Ok(())
    })
}

fn write_mcap(
    path: &Path,
    est: &Estimation,
    log: &RobotLog,
    robot: &wmr_slip::Robot,
    origin_ns: i64,
    inputs: &[Passthrough],
) -> Result<[usize; 4], BagError> {
    let e = |x: mcap::McapError| BagError::Write {
        path: path.to_path_buf(),
        detail: x.to_string(),
    };
    let file = std::fs::File::create(path).map_err(|cause| BagError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library(wmr_scenario::output::GENERATOR)
        .create(std::io::BufWriter::new(file))
        .map_err(e)?;
    let odo = w
        .add_schema(
            "nav_msgs/msg/Odometry",
            "ros2msg",
            Kind::Odometry.definition().as_bytes(),
        )
        .map_err(e)?;
    let sl = w
        .add_schema(SLIP_TYPE, "ros2msg", slip_schema().as_bytes())
        .map_err(e)?;
    let meta = BTreeMap::from([("offered_qos_profiles".to_string(), QOS.to_string())]);
    let mut ids = [0u16; 4];
    for (i, (topic, ty)) in TOPICS.iter().enumerate() {
        let sid = if *ty == SLIP_TYPE { sl } else { odo };
        ids[i] = w.add_channel(sid, topic, "cdr", &meta).map_err(e)?;
    }
    let mut counts = [0usize; 4];
    let mut u = [0.0; 2];
    for (row, s) in est.rows.iter().zip(&log.samples) {
        u = s.wheels.unwrap_or(u);
        let ns = origin_ns + (row.t * 1e9).round() as i64;
        let data = row_messages(row, u, robot, ns)?;
        for (i, d) in data.iter().enumerate() {
            counts[i] += 1;
            let header = mcap::records::MessageHeader {
                channel_id: ids[i],
                sequence: counts[i] as u32,
                log_time: ns.max(0) as u64,
                publish_time: ns.max(0) as u64,
            };
            w.write_to_known_channel(&header, d).map_err(e)?;
        }
    }
    write_inputs(&mut w, inputs, &meta).map_err(e)?;
    w.finish().map_err(e)?;
    Ok(counts)
}

/// The passed-through topics, each with its schema and its messages.
fn write_inputs<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    inputs: &[Passthrough],
    meta: &BTreeMap<String, String>,
) -> Result<(), mcap::McapError> {
    for p in inputs {
        let sid = w.add_schema(&p.type_name, "ros2msg", &p.schema)?;
        let id = w.add_channel(sid, &p.topic, "cdr", meta)?;
        for (k, (t, data)) in p.messages.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: k as u32 + 1,
                log_time: *t,
                publish_time: *t,
            };
            w.write_to_known_channel(&header, data)?;
        }
    }
    Ok(())
}

/// One row's four messages, in [`TOPICS`] order.
fn row_messages(
    row: &wmr_logs::estimate::EstimateRow,
    u: [f64; 2],
    robot: &wmr_slip::Robot,
    ns: i64,
) -> Result<[Vec<u8>; 4], BagError> {
    let h = Header {
        stamp: stamp(ns),
        frame_id: "odom".into(),
    };
    let body = |x: &[f64; 6]| {
        let slip = wmr_slip::SlipParams {
            i_r: x[3],
            i_l: x[4],
            delta: x[5],
        };
        let w = wmr_slip::WheelSpeeds {
            left: u[0],
            right: u[1],
        };
        let b = wmr_slip::body_velocity(robot, &slip, &w);
        [b.v, b.omega]
    };
    Ok([
        encode(&odometry(
            &h,
            &row.filtered,
            &row.filtered_sd,
            body(&row.filtered),
        ))?,
        encode(&odometry(
            &h,
            &row.smoothed,
            &row.smoothed_sd,
            body(&row.smoothed),
        ))?,
        encode(&slip(&h, &row.filtered, &row.filtered_sd))?,
        encode(&slip(&h, &row.smoothed, &row.smoothed_sd))?,
    ])
}

/// rosbag2's `metadata.yaml` (version 5: what Humble and later play).
fn metadata(
    file: &str,
    counts: &[usize; 4],
    est: &Estimation,
    origin_ns: i64,
    inputs: &[Passthrough],
) -> String {
    let times = inputs
        .iter()
        .flat_map(|p| p.messages.iter().map(|m| m.0 as i64));
    let first = origin_ns + est.rows.first().map_or(0, |r| (r.t * 1e9).round() as i64);
    let last = origin_ns + est.rows.last().map_or(0, |r| (r.t * 1e9).round() as i64);
    let (start, end) = times.fold((first, last), |(a, b), t| (a.min(t), b.max(t)));
    let mut all: Vec<(&str, &str, usize)> = TOPICS
        .iter()
        .zip(counts)
        .map(|((t, ty), n)| (*t, *ty, *n))
        .collect();
    all.extend(
        inputs
            .iter()
            .map(|p| (p.topic.as_str(), p.type_name.as_str(), p.messages.len())),
    );
    let total: usize = all.iter().map(|a| a.2).sum();
    let mut topics = String::new();
    for (topic, ty, n) in all {
        let qos = QOS
            .replace('\n', "\n        ")
            .trim_end()
            .replace('"', "\\\"");
        topics += &format!(
            "    - topic_metadata:\n        name: {topic}\n        type: {ty}\n        serialization_format: cdr\n        offered_qos_profiles: \"{}\"\n      message_count: {n}\n",
            qos.replace("\n        ", "\\n")
        );
    }
    format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  message_count: {total}\n  topics_with_message_count:\n{topics}  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {}\n      message_count: {total}\n",
        end - start,
        end - start
    )
}
