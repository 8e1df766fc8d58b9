//! Topics mapped to a robot log's columns ([`Mapping`]), and the bag read
//! as that log ([`read`]).

use std::path::Path;

use wmr_logs::robotlog::{Channel, Input, MAX_LOG_ROWS, RobotLog, Sample};

use crate::error::BagError;
use crate::msgs::{self, Kind};
use crate::storage::{self, Raw};

/// A topic and, where the type needs them, the names it is read by: the
/// left and right joints of a `JointState`, the parent and child frames of
/// a `TFMessage`. Written `TOPIC` or `TOPIC:A,B`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicSpec {
    /// The topic.
    pub topic: String,
    /// The names after the colon.
    pub names: Vec<String>,
}

impl core::str::FromStr for TopicSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (topic, names) = match s.split_once(':') {
            Some((t, n)) => (t, n.split(',').map(|x| x.trim().to_string()).collect()),
            None => (s, Vec::new()),
        };
        if topic.is_empty() {
            return Err(format!("`{s}`: no topic (TOPIC or TOPIC:A,B)"));
        }
        Ok(Self {
            topic: topic.to_string(),
            names,
        })
    }
}

/// Which clock a row's time comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum TimeSource {
    /// The messages' header stamps (for `TFMessage`, each transform's).
    #[default]
    Header,
    /// The time the recorder received each message.
    Receive,
}

/// Which topic feeds which column of the log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mapping {
    /// Wheel speeds: a `JointState` topic with its `LEFT,RIGHT` joints
    /// (velocities, or positions differenced where velocities are empty).
    pub wheels: Option<TopicSpec>,
    /// The body velocity `v, ω` instead: an `Odometry` or `TwistStamped`
    /// topic (linear x, angular z).
    pub body: Option<TopicSpec>,
    /// The pose channel: `PoseStamped`, `PoseWithCovarianceStamped`,
    /// `Odometry`, or `TFMessage` with `PARENT,CHILD`.
    pub pose: Option<TopicSpec>,
    /// The odometry channel: as [`pose`](Self::pose).
    pub odom: Option<TopicSpec>,
    /// The heading channel: the yaw of an `Imu`'s orientation, or of any
    /// pose type.
    pub heading: Option<TopicSpec>,
    /// The velocity channel `[ẋ, ẏ, θ̇]` (world frame): an `Odometry`'s
    /// twist turned by its own yaw, or a `TwistStamped` as it is.
    pub velocity: Option<TopicSpec>,
    /// The rows' clock.
    pub time: TimeSource,
}

/// What one flag made of a message.
#[derive(Clone, Copy, Debug, PartialEq)]
enum What {
    Input([f64; 2]),
    Reading(Channel, [f64; 3]),
}

/// A value of the log at a time (ns).
#[derive(Clone, Copy, Debug)]
struct Event {
    ns: i64,
    what: What,
}

/// One flag's reader.
#[derive(Debug)]
struct Flag<'m> {
    name: &'static str,
    spec: &'m TopicSpec,
    /// The channel, or none for the input.
    channel: Option<Channel>,
    accepts: &'static [Kind],
    /// Messages seen on the topic so far.
    index: usize,
    /// The last joint positions and their stamp (position differencing).
    last: Option<(i64, [f64; 2])>,
}

/// A flag's name, its topic, its channel (none: the input) and the types
/// it reads.
type FlagDef<'m> = (
    &'static str,
    &'m Option<TopicSpec>,
    Option<Channel>,
    &'static [Kind],
);

const POSES: &[Kind] = &[
    Kind::PoseStamped,
    Kind::PoseWithCovarianceStamped,
    Kind::Odometry,
    Kind::TfMessage,
];

impl Mapping {
    /// The mapped topics, each once.
    pub fn topics(&self) -> Vec<&str> {
        let all = [
            &self.wheels,
            &self.body,
            &self.pose,
            &self.odom,
            &self.heading,
            &self.velocity,
        ];
        let mut out: Vec<&str> = Vec::new();
        for t in all.into_iter().flatten() {
            if !out.contains(&t.topic.as_str()) {
                out.push(&t.topic);
            }
        }
        out
    }

    fn flags(&self) -> Result<Vec<Flag<'_>>, BagError> {
        let headings = &[
            Kind::Imu,
            Kind::PoseStamped,
            Kind::PoseWithCovarianceStamped,
            Kind::Odometry,
        ][..];
        let all: [FlagDef<'_>; 6] = [
            ("wheels", &self.wheels, None, &[Kind::JointState][..]),
            (
                "body",
                &self.body,
                None,
                &[Kind::Odometry, Kind::TwistStamped][..],
            ),
            ("pose", &self.pose, Some(Channel::Pose), POSES),
            ("odom", &self.odom, Some(Channel::Odometry), POSES),
            ("heading", &self.heading, Some(Channel::Heading), headings),
            (
                "velocity",
                &self.velocity,
                Some(Channel::Velocity),
                &[Kind::Odometry, Kind::TwistStamped][..],
            ),
        ];
        let out: Vec<Flag<'_>> = all
            .into_iter()
            .filter_map(|(name, spec, channel, accepts)| {
                spec.as_ref().map(|spec| Flag {
                    name,
                    spec,
                    channel,
                    accepts,
                    index: 0,
                    last: None,
                })
            })
            .collect();
        match (&self.wheels, &self.body) {
            (Some(_), Some(_)) => Err(BagError::BadMapping {
                flag: "body",
                detail: "give --wheels or --body, not both".into(),
            }),
            (None, None) => Err(BagError::BadMapping {
                flag: "wheels",
                detail: "the log needs an input: --wheels TOPIC:LEFT,RIGHT or --body TOPIC".into(),
            }),
            _ => Ok(out),
        }
    }
}

fn decode<T: for<'de> serde::Deserialize<'de>>(raw: &Raw<'_>, index: usize) -> Result<T, BagError> {
    msgs::decode(raw.data).map_err(|detail| BagError::Decode {
        topic: raw.topic.to_string(),
        index,
        detail,
    })
}

fn pose3(p: &msgs::Pose) -> [f64; 3] {
    [p.position.x, p.position.y, p.orientation.yaw()]
}

impl Flag<'_> {
    /// The flag's event(s) from one message of its topic.
    fn read(
        &mut self,
        raw: &Raw<'_>,
        kind: Kind,
        time: TimeSource,
        out: &mut Vec<Event>,
    ) -> Result<(), BagError> {
        let i = self.index;
        self.index += 1;
        let start = out.len();
        self.events(raw, kind, time, i, out)?;
        let finite = |e: &Event| match e.what {
            What::Input(w) => w.iter().all(|v| v.is_finite()),
            What::Reading(c, v) => v[..c.dim()].iter().all(|v| v.is_finite()),
        };
        if !out[start..].iter().all(finite) {
            let topic = raw.topic.to_string();
            return Err(BagError::NotFinite { topic, index: i });
        }
        Ok(())
    }

    fn events(
        &mut self,
        raw: &Raw<'_>,
        kind: Kind,
        time: TimeSource,
        i: usize,
        out: &mut Vec<Event>,
    ) -> Result<(), BagError> {
        let at = |stamp: &msgs::Time| match time {
            TimeSource::Header => stamp.nanos(),
            TimeSource::Receive => i64::try_from(raw.log_time).unwrap_or(i64::MAX),
        };
        let mut push = |ns: i64, what: What| out.push(Event { ns, what });
        match (self.channel, kind) {
            (None, Kind::JointState) => {
                let m: msgs::JointState = decode(raw, i)?;
                if let Some(w) = self.wheels(raw, &m, i)? {
                    push(at(&m.header.stamp), What::Input(w));
                }
            }
            (None, Kind::Odometry) => {
                let m: msgs::Odometry = decode(raw, i)?;
                push(
                    at(&m.header.stamp),
                    What::Input([m.twist.twist.linear.x, m.twist.twist.angular.z]),
                );
            }
            (None, _) => {
                let m: msgs::TwistStamped = decode(raw, i)?;
                push(
                    at(&m.header.stamp),
                    What::Input([m.twist.linear.x, m.twist.angular.z]),
                );
            }
            (Some(c), _) => self.reading(raw, kind, c, i, &mut |s, v| {
                push(at(s), What::Reading(c, v))
            })?,
        }
        Ok(())
    }

    fn reading(
        &self,
        raw: &Raw<'_>,
        kind: Kind,
        c: Channel,
        i: usize,
        push: &mut dyn FnMut(&msgs::Time, [f64; 3]),
    ) -> Result<(), BagError> {
        let heading = |v: [f64; 3]| {
            if c == Channel::Heading {
                [v[2], 0.0, 0.0]
            } else {
                v
            }
        };
        match kind {
            Kind::PoseStamped => {
                let m: msgs::PoseStamped = decode(raw, i)?;
                push(&m.header.stamp, heading(pose3(&m.pose)));
            }
            Kind::PoseWithCovarianceStamped => {
                let m: msgs::PoseWithCovarianceStamped = decode(raw, i)?;
                push(&m.header.stamp, heading(pose3(&m.pose.pose)));
            }
            Kind::Odometry => {
                let m: msgs::Odometry = decode(raw, i)?;
                let p = pose3(&m.pose.pose);
                let v = if c == Channel::Velocity {
                    let (s, co) = p[2].sin_cos();
                    let t = &m.twist.twist;
                    [
                        t.linear.x * co - t.linear.y * s,
                        t.linear.x * s + t.linear.y * co,
                        t.angular.z,
                    ]
                } else {
                    heading(p)
                };
                push(&m.header.stamp, v);
            }
            Kind::TwistStamped => {
                let m: msgs::TwistStamped = decode(raw, i)?;
                push(
                    &m.header.stamp,
                    [m.twist.linear.x, m.twist.linear.y, m.twist.angular.z],
                );
            }
            Kind::Imu => {
                let m: msgs::Imu = decode(raw, i)?;
                push(&m.header.stamp, [m.orientation.yaw(), 0.0, 0.0]);
            }
            Kind::TfMessage => {
                let m: msgs::TfMessage = decode(raw, i)?;
                let [parent, child] = self.frames()?;
                for tf in m
                    .transforms
                    .iter()
                    .filter(|t| t.header.frame_id == parent && t.child_frame_id == child)
                {
                    let r = &tf.transform;
                    let v = [r.translation.x, r.translation.y, r.rotation.yaw()];
                    push(&tf.header.stamp, heading(v));
                }
            }
            Kind::JointState => {}
        }
        Ok(())
    }

    fn frames(&self) -> Result<[&str; 2], BagError> {
        match self.spec.names.as_slice() {
            [p, c] => Ok([p.as_str(), c.as_str()]),
            _ => Err(BagError::BadMapping {
                flag: self.name,
                detail: format!(
                    "{} is a TFMessage topic: give TOPIC:PARENT,CHILD",
                    self.spec.topic
                ),
            }),
        }
    }

    /// A `JointState`'s wheel speeds: its velocities, or its positions
    /// differenced over the stamps (none at the first message).
    fn wheels(
        &mut self,
        raw: &Raw<'_>,
        m: &msgs::JointState,
        i: usize,
    ) -> Result<Option<[f64; 2]>, BagError> {
        let [l, r] = match self.spec.names.as_slice() {
            [l, r] => [l, r],
            _ => {
                return Err(BagError::BadMapping {
                    flag: "wheels",
                    detail: format!("give the joints: {}:LEFT,RIGHT", self.spec.topic),
                });
            }
        };
        let find = |j: &String| {
            m.name
                .iter()
                .position(|n| n == j)
                .ok_or_else(|| BagError::NoSuchJoint {
                    topic: raw.topic.to_string(),
                    joint: j.clone(),
                    index: i,
                    names: m.name.clone(),
                })
        };
        let (a, b) = (find(l)?, find(r)?);
        if m.velocity.len() == m.name.len() {
            return Ok(Some([m.velocity[a], m.velocity[b]]));
        }
        if m.position.len() != m.name.len() {
            return Err(BagError::Decode {
                topic: raw.topic.to_string(),
                index: i,
                detail: format!(
                    "{} joints, {} positions and {} velocities",
                    m.name.len(),
                    m.position.len(),
                    m.velocity.len()
                ),
            });
        }
        let now = (m.header.stamp.nanos(), [m.position[a], m.position[b]]);
        let speeds = self.last.and_then(|(t0, p0)| {
            let dt = (now.0 - t0) as f64 / 1e9;
            (dt > 0.0).then(|| [(now.1[0] - p0[0]) / dt, (now.1[1] - p0[1]) / dt])
        });
        self.last = Some(now);
        Ok(speeds)
    }
}

/// Check a mapped message's type and stored schema.
fn kind_of(raw: &Raw<'_>, flag: &Flag<'_>) -> Result<Kind, BagError> {
    let wrong = || BagError::WrongType {
        topic: raw.topic.to_string(),
        found: raw.type_name.to_string(),
        expected: flag.accepts.iter().map(|k| k.name()).collect(),
    };
    let kind = Kind::of_type(raw.type_name).ok_or_else(wrong)?;
    if !flag.accepts.contains(&kind) {
        return Err(wrong());
    }
    if raw.schema.is_some_and(|s| !kind.schema_matches(s)) {
        return Err(BagError::SchemaMismatch {
            topic: raw.topic.to_string(),
            type_name: raw.type_name.to_string(),
        });
    }
    Ok(kind)
}

/// Read the bag at `bag` (a rosbag2 folder, an `.mcap` or a `.db3`) as a
/// robot log under `mapping`. Rows are the distinct times of the mapped
/// messages, in time order (a message stamped late is filed under its
/// stamp, as the log format files a late reading), from the earliest
/// stamp as t = 0 (`t = Δns / 1e9`, correctly rounded: a stamp of a time
/// with nine decimals or fewer reads as that decimal does in a CSV log);
/// what shares a stamp shares a row (a later message of the same column
/// wins).
///
/// # Errors
///
/// Every [`BagError`]; the log is never partly read.
pub fn read(bag: &Path, mapping: &Mapping) -> Result<RobotLog, BagError> {
    read_with_origin(bag, mapping).map(|(log, _)| log)
}

/// As [`read`], with the log's t = 0 (ns since the epoch): the earliest
/// stamp of the mapped messages.
///
/// # Errors
///
/// As [`read`].
pub fn read_with_origin(bag: &Path, mapping: &Mapping) -> Result<(RobotLog, i64), BagError> {
    let mut flags = mapping.flags()?;
    let mut events = Vec::new();
    let topics = storage::for_each(bag, &mut |raw| {
        for flag in flags.iter_mut().filter(|f| f.spec.topic == raw.topic) {
            let kind = kind_of(&raw, flag)?;
            flag.read(&raw, kind, mapping.time, &mut events)?;
        }
        if events.len() > 8 * MAX_LOG_ROWS {
            return Err(BagError::TooManyRows { rows: events.len() });
        }
        Ok(())
    })?;
    for f in &flags {
        if !topics.iter().any(|(t, _)| *t == f.spec.topic) {
            return Err(BagError::NoSuchTopic {
                topic: f.spec.topic.clone(),
                available: topics,
            });
        }
    }
    let input = if mapping.body.is_some() {
        Input::Body
    } else {
        Input::Wheels
    };
    let channels: Vec<Channel> = Channel::ALL
        .into_iter()
        .filter(|c| flags.iter().any(|f| f.channel == Some(*c)))
        .collect();
    let (samples, origin) = rows(events)?;
    let log = RobotLog {
        input,
        channels,
        samples,
    };
    Ok((log, origin))
}

/// The events as rows: sorted by time (stable), merged where they share a
/// stamp, checked as a log's rows are.
fn rows(mut events: Vec<Event>) -> Result<(Vec<Sample>, i64), BagError> {
    events.sort_by_key(|e| e.ns);
    let Some(t0) = events.first().map(|e| e.ns) else {
        return Err(BagError::Empty);
    };
    let mut out: Vec<Sample> = Vec::new();
    let mut last_ns = None;
    for e in &events {
        if last_ns != Some(e.ns) {
            if out.len() == MAX_LOG_ROWS {
                return Err(BagError::TooManyRows {
                    rows: MAX_LOG_ROWS + 1,
                });
            }
            out.push(Sample {
                t: (e.ns - t0) as f64 / 1e9,
                wheels: None,
                readings: [None; 4],
            });
            last_ns = Some(e.ns);
        }
        let Some(row) = out.last_mut() else { continue };
        match e.what {
            What::Input(w) => row.wheels = Some(w),
            What::Reading(c, v) => row.set_reading(c, v),
        }
    }
    if let Some(k) = out.iter().position(|s| s.wheels.is_some()) {
        if k > 1 {
            return Err(BagError::NoInputBeforeMeasurement { t: out[1].t });
        }
    } else if out.len() > 1 {
        return Err(BagError::NoInputBeforeMeasurement { t: out[1].t });
    }
    Ok((out, t0))
}
