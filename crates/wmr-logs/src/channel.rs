//! The measurement channels of a robot log: which columns each sensor
//! writes.

use serde::Serialize;
use wmr_scenario::StreamKind;

/// A group of measurement columns: one sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// `x`, `y`, `theta`: a camera's pose.
    Pose,
    /// `odom_x`, `odom_y`, `odom_theta`: the wheel odometry's pose.
    Odometry,
    /// `heading`: a heading alone.
    Heading,
    /// `vx`, `vy`, `vtheta`: velocities.
    Velocity,
}

impl Channel {
    /// Every channel, in the order of the columns
    /// [`RobotLog::write`](crate::robotlog::RobotLog::write)
    /// writes.
    pub const ALL: [Channel; 4] = [
        Channel::Pose,
        Channel::Odometry,
        Channel::Heading,
        Channel::Velocity,
    ];

    /// The channel's columns.
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Channel::Pose => &["x", "y", "theta"],
            Channel::Odometry => &["odom_x", "odom_y", "odom_theta"],
            Channel::Heading => &["heading"],
            Channel::Velocity => &["vx", "vy", "vtheta"],
        }
    }

    /// The channel's name: `pose`, `odometry`, `heading` or `velocity`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Pose => "pose",
            Channel::Odometry => "odometry",
            Channel::Heading => "heading",
            Channel::Velocity => "velocity",
        }
    }

    /// The channel of a [`name`](Self::name), if there is one.
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_logs::robotlog::Channel;
    /// assert_eq!(Channel::parse("heading"), Some(Channel::Heading));
    /// assert_eq!(Channel::parse("gps"), None);
    /// ```
    pub fn parse(name: &str) -> Option<Self> {
        Channel::ALL.into_iter().find(|c| c.name() == name)
    }

    /// How many quantities a reading has.
    pub fn dim(self) -> usize {
        self.columns().len()
    }

    /// The kind of a scenario's sensor stream that measures this.
    pub fn stream_kind(self) -> StreamKind {
        match self {
            Channel::Pose => StreamKind::CameraPose,
            Channel::Odometry => StreamKind::Odometry,
            Channel::Heading => StreamKind::CameraHeading,
            Channel::Velocity => StreamKind::Velocity,
        }
    }

    /// The channel of a stream kind.
    pub fn of_stream(kind: StreamKind) -> Self {
        match kind {
            StreamKind::CameraPose => Channel::Pose,
            StreamKind::Odometry => Channel::Odometry,
            StreamKind::CameraHeading => Channel::Heading,
            StreamKind::Velocity => Channel::Velocity,
        }
    }

    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// Every column a log may have, in order.
pub(crate) fn known_columns() -> String {
    let mut names = vec!["t", "omega_l", "omega_r"];
    for c in Channel::ALL {
        names.extend_from_slice(c.columns());
    }
    names.join(", ")
}
