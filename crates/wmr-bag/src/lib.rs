//! # wmr-bag
//!
//! ROS 2 bags as robot logs: what a robot's `ros2 bag record` wrote, read
//! into the robot log of `wmr-logs` (`RobotLog`), so that `wmr estimate`,
//! `wmr tune` and `wmr log from-bag` take a bag as they take the CSV log.
//!
//! - Storage ([`storage`]): rosbag2 MCAP (uncompressed, zstd- and
//!   lz4-chunked) and sqlite3 (`.db3`), a bag folder (its files in order)
//!   or one file.
//! - Messages ([`msgs`]): `sensor_msgs/JointState`, `nav_msgs/Odometry`,
//!   `geometry_msgs/PoseStamped`, `PoseWithCovarianceStamped`,
//!   `TwistStamped`, `sensor_msgs/Imu` and `tf2_msgs/TFMessage`, decoded
//!   from CDR by serde structs (`cdr-encoding`): the types are fixed, so no
//!   schema parser and no ROS install; the schema a bag stores is checked
//!   against its type name.
//! - Mapping ([`Mapping`], [`read`]): which topic is the input (wheel
//!   speeds by joint name, or a body velocity) and which feeds each
//!   measurement channel; rows by header stamp (or receive time), in time
//!   order.
//! - Writing ([`mod@write`]): an estimate back as a rosbag2 MCAP bag
//!   (`nav_msgs/Odometry` and a slip message with its schema embedded)
//!   in the layout `ros2 bag play` reads.
//!
//! # Example
//!
//! ```no_run
//! use wmr_bag::{Mapping, read};
//! let m = Mapping {
//!     wheels: Some("/joint_states:left_wheel_joint,right_wheel_joint".parse()?),
//!     pose: Some("/mocap/pose".parse()?),
//!     ..Mapping::default()
//! };
//! let log = read("rosbag2_2026_12_15".as_ref(), &m)?;
//! println!("{} rows", log.samples.len());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # References
//!
//! - rosbag2 storage formats (MCAP `ros2` profile, sqlite3) and ROS 2
//!   message definitions (Humble, Jazzy).

#![deny(missing_docs)]

mod error;
mod mapping;
pub mod msgs;
pub mod storage;
pub mod write;

pub use error::BagError;
pub use mapping::{Mapping, TimeSource, TopicSpec, read, read_with_origin};
pub use storage::MAX_BAG_BYTES;
