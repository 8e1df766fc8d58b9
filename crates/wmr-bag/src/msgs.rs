//! The ROS 2 message types a robot log is read from, as serde structs
//! decoded from CDR (`cdr-encoding`, the CDR of RustDDS).
//!
//! The types are fixed (their definitions are those of ROS 2 Humble and
//! Jazzy, which agree on every type here), so they are structs rather than
//! schemas parsed at run time: decoding needs no ROS install and no schema
//! parser, and a bag's schema is checked against its type name
//! ([`Kind::of_type`]).

use serde::de::{Deserializer, SeqAccess, Visitor};
use serde::ser::{SerializeTuple, Serializer};
use serde::{Deserialize, Serialize};

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `[0, 1e9)`.
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the epoch.
    pub fn nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Header {
    /// The stamp.
    pub stamp: Time,
    /// The frame.
    pub frame_id: String,
}

/// `geometry_msgs/Point` or `Vector3`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// The yaw (rotation about z) of the orientation.
    pub fn yaw(&self) -> f64 {
        let (w, x, y, z) = (self.w, self.x, self.y, self.z);
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Twist {
    /// Linear velocity.
    pub linear: Vector3,
    /// Angular velocity.
    pub angular: Vector3,
}

/// A fixed-size `float64[N]` (CDR: no length prefix).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fixed<const N: usize>(pub [f64; N]);

impl<const N: usize> Serialize for Fixed<N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de, const N: usize> Deserialize<'de> for Fixed<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for V<N> {
            type Value = Fixed<N>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "{N} doubles")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Fixed<N>, A::Error> {
                let mut out = [0.0; N];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Fixed(out))
            }
        }
        d.deserialize_tuple(N, V::<N>)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6×6 over (x, y, z, roll, pitch, yaw).
    pub covariance: Fixed<36>,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6×6.
    pub covariance: Fixed<36>,
}

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JointState {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (rad).
    pub position: Vec<f64>,
    /// Velocities (rad/s); may be empty.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

/// `nav_msgs/Odometry`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Odometry {
    /// Header (the pose's frame).
    pub header: Header,
    /// The twist's frame (the body).
    pub child_frame_id: String,
    /// The pose in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// The twist in `child_frame_id`.
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/PoseWithCovarianceStamped`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PoseWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// The pose and its covariance.
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}

/// `sensor_msgs/Imu`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Imu {
    /// Header.
    pub header: Header,
    /// Orientation.
    pub orientation: Quaternion,
    /// Its covariance.
    pub orientation_covariance: Fixed<9>,
    /// Angular velocity (rad/s).
    pub angular_velocity: Vector3,
    /// Its covariance.
    pub angular_velocity_covariance: Fixed<9>,
    /// Linear acceleration.
    pub linear_acceleration: Vector3,
    /// Its covariance.
    pub linear_acceleration_covariance: Fixed<9>,
}

/// `geometry_msgs/Transform`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TransformStamped {
    /// Header (the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// The message types read, by their ROS 2 names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kind {
    /// `sensor_msgs/msg/JointState`.
    JointState,
    /// `nav_msgs/msg/Odometry`.
    Odometry,
    /// `geometry_msgs/msg/PoseStamped`.
    PoseStamped,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`.
    PoseWithCovarianceStamped,
    /// `geometry_msgs/msg/TwistStamped`.
    TwistStamped,
    /// `sensor_msgs/msg/Imu`.
    Imu,
    /// `tf2_msgs/msg/TFMessage`.
    TfMessage,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 7] = [
        Kind::JointState,
        Kind::Odometry,
        Kind::PoseStamped,
        Kind::PoseWithCovarianceStamped,
        Kind::TwistStamped,
        Kind::Imu,
        Kind::TfMessage,
    ];

    /// The ROS 2 type name.
    pub fn name(self) -> &'static str {
        match self {
            Kind::JointState => "sensor_msgs/msg/JointState",
            Kind::Odometry => "nav_msgs/msg/Odometry",
            Kind::PoseStamped => "geometry_msgs/msg/PoseStamped",
            Kind::PoseWithCovarianceStamped => "geometry_msgs/msg/PoseWithCovarianceStamped",
            Kind::TwistStamped => "geometry_msgs/msg/TwistStamped",
            Kind::Imu => "sensor_msgs/msg/Imu",
            Kind::TfMessage => "tf2_msgs/msg/TFMessage",
        }
    }

    /// The kind of a type name (`pkg/msg/Type`, or `pkg/Type`).
    pub fn of_type(name: &str) -> Option<Kind> {
        let full = match name.split('/').collect::<Vec<_>>().as_slice() {
            [p, t] => format!("{p}/msg/{t}"),
            _ => name.to_string(),
        };
        Kind::ALL.into_iter().find(|k| k.name() == full)
    }

    /// The field names of the type's `.msg` definition, in order.
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            Kind::JointState => &["header", "name", "position", "velocity", "effort"],
            Kind::Odometry => &["header", "child_frame_id", "pose", "twist"],
            Kind::PoseStamped | Kind::PoseWithCovarianceStamped => &["header", "pose"],
            Kind::TwistStamped => &["header", "twist"],
            Kind::Imu => &[
                "header",
                "orientation",
                "orientation_covariance",
                "angular_velocity",
                "angular_velocity_covariance",
                "linear_acceleration",
                "linear_acceleration_covariance",
            ],
            Kind::TfMessage => &["transforms"],
        }
    }

    /// The type's full `ros2msg` definition (its fields, then each type it
    /// uses after a separator line), as rosbag2 stores it in MCAP.
    pub fn definition(self) -> String {
        let (main, uses): (&str, &[&str]) = match self {
            Kind::JointState => (
                "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
                &["std_msgs/Header", "builtin_interfaces/Time"],
            ),
            Kind::Odometry => (
                "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
                &[
                    "std_msgs/Header",
                    "builtin_interfaces/Time",
                    "geometry_msgs/PoseWithCovariance",
                    "geometry_msgs/Pose",
                    "geometry_msgs/Point",
                    "geometry_msgs/Quaternion",
                    "geometry_msgs/TwistWithCovariance",
                    "geometry_msgs/Twist",
                    "geometry_msgs/Vector3",
                ],
            ),
            Kind::PoseStamped => (
                "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
                &[
                    "std_msgs/Header",
                    "builtin_interfaces/Time",
                    "geometry_msgs/Pose",
                    "geometry_msgs/Point",
                    "geometry_msgs/Quaternion",
                ],
            ),
            Kind::PoseWithCovarianceStamped => (
                "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
                &[
                    "std_msgs/Header",
                    "builtin_interfaces/Time",
                    "geometry_msgs/PoseWithCovariance",
                    "geometry_msgs/Pose",
                    "geometry_msgs/Point",
                    "geometry_msgs/Quaternion",
                ],
            ),
            Kind::TwistStamped => (
                "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
                &[
                    "std_msgs/Header",
                    "builtin_interfaces/Time",
                    "geometry_msgs/Twist",
                    "geometry_msgs/Vector3",
                ],
            ),
            Kind::Imu => (
                "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
                &[
                    "std_msgs/Header",
                    "builtin_interfaces/Time",
                    "geometry_msgs/Quaternion",
                    "geometry_msgs/Vector3",
                ],
            ),
            Kind::TfMessage => (
                "geometry_msgs/TransformStamped[] transforms\n",
                &[
                    "geometry_msgs/TransformStamped",
                    "std_msgs/Header",
                    "builtin_interfaces/Time",
                    "geometry_msgs/Transform",
                    "geometry_msgs/Vector3",
                    "geometry_msgs/Quaternion",
                ],
            ),
        };
        let mut out = main.to_string();
        for u in uses {
            out += "================================================================================\nMSG: ";
            out += u;
            out += "\n";
            out += body_of(u);
        }
        out
    }

    /// Whether a `ros2msg` schema text defines this type: the field names
    /// of its first section (comments, constants and blank lines aside)
    /// are the type's.
    pub fn schema_matches(self, schema: &[u8]) -> bool {
        let text = String::from_utf8_lossy(schema);
        let main = text.split("\n===").next().unwrap_or("");
        let names = main
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty() && !l.contains('='))
            .filter_map(|l| l.split_whitespace().nth(1));
        names.eq(self.fields().iter().copied())
    }
}

/// The fields of a type the kinds use.
fn body_of(name: &str) -> &'static str {
    match name {
        "std_msgs/Header" => "builtin_interfaces/Time stamp\nstring frame_id\n",
        "builtin_interfaces/Time" => "int32 sec\nuint32 nanosec\n",
        "geometry_msgs/PoseWithCovariance" => "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
        "geometry_msgs/Pose" => {
            "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
        }
        "geometry_msgs/Point" | "geometry_msgs/Vector3" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/Quaternion" => "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        "geometry_msgs/TwistWithCovariance" => {
            "geometry_msgs/Twist twist\nfloat64[36] covariance\n"
        }
        "geometry_msgs/Twist" => "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
        "geometry_msgs/Transform" => {
            "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
        }
        "geometry_msgs/TransformStamped" => {
            "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
        }
        _ => "",
    }
}

/// Decode one CDR message (its 4-byte encapsulation header first: little-
/// or big-endian plain CDR).
///
/// # Errors
///
/// A description of what did not decode.
pub fn decode<T: for<'de> Deserialize<'de>>(data: &[u8]) -> Result<T, String> {
    if data.len() < 4 {
        return Err(format!("{} bytes: no CDR encapsulation header", data.len()));
    }
    let body = &data[4..];
    let out = match (data[0], data[1]) {
        (0, 1) => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        (0, 0) => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        (a, b) => return Err(format!("encapsulation {a:#04x} {b:#04x} is not plain CDR")),
    };
    out.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// Encode one message as CDR, little-endian, with its encapsulation header.
///
/// # Errors
///
/// A description of what did not encode.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, String> {
    let body =
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(msg).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&body);
    Ok(out)
}
