//! ROS 2 bags on the command line: the topic-mapping flags that
//! `estimate`, `tune` and `evaluate` share, and `wmr log from-bag`.

use std::path::{Path, PathBuf};

use clap::Args;
use wmr_bag::{Mapping, TimeSource, TopicSpec};
use wmr_logs::robotlog::RobotLog;
use wmr_scenario::output::{Overwrite, check_file_target};

type Error = Box<dyn std::error::Error>;

/// Which bag topics feed the log (docs/ros2.md); ignored for a CSV log.
#[derive(Args, Debug, Default, Clone)]
pub struct BagArgs {
    /// Wheel speeds: a sensor_msgs/JointState topic and its left and right
    /// joints (velocities, or positions differenced).
    #[arg(long, value_name = "TOPIC:LEFT,RIGHT")]
    wheels: Option<TopicSpec>,
    /// The body velocity v, ω as the input instead (nav_msgs/Odometry or
    /// geometry_msgs/TwistStamped).
    #[arg(long, value_name = "TOPIC")]
    body: Option<TopicSpec>,
    /// The pose channel (PoseStamped, PoseWithCovarianceStamped, Odometry,
    /// or tf2_msgs/TFMessage as TOPIC:PARENT,CHILD).
    #[arg(long, value_name = "TOPIC")]
    pose: Option<TopicSpec>,
    /// The odometry channel (as --pose).
    #[arg(long, value_name = "TOPIC")]
    odom: Option<TopicSpec>,
    /// The heading channel: an Imu's (or any pose's) yaw.
    #[arg(long, value_name = "TOPIC")]
    heading: Option<TopicSpec>,
    /// The velocity channel [ẋ, ẏ, θ̇]: an Odometry's twist turned to the
    /// world frame, or a TwistStamped as it is.
    #[arg(long, value_name = "TOPIC")]
    velocity: Option<TopicSpec>,
    /// Time rows by when the recorder received each message, not by the
    /// header stamps.
    #[arg(long)]
    receive_time: bool,
}

impl BagArgs {
    fn mapping(&self) -> Mapping {
        Mapping {
            wheels: self.wheels.clone(),
            body: self.body.clone(),
            pose: self.pose.clone(),
            odom: self.odom.clone(),
            heading: self.heading.clone(),
            velocity: self.velocity.clone(),
            time: if self.receive_time {
                TimeSource::Receive
            } else {
                TimeSource::Header
            },
        }
    }

    fn any(&self) -> bool {
        self.mapping()
            != Mapping {
                time: self.mapping().time,
                ..Mapping::default()
            }
    }
}

/// Whether `path` is a bag: a folder, an `.mcap` or a `.db3`.
fn is_bag(path: &Path) -> bool {
    path.is_dir()
        || matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("mcap" | "db3")
        )
}

/// The robot log at `path`: a CSV log, or a bag read through the flags.
pub fn read_log(path: &Path, bag: &BagArgs) -> Result<RobotLog, Error> {
    read_log_with_origin(path, bag).map(|(log, _)| log)
}

/// As [`read_log`], with the time (ns since the epoch) of the log's t = 0:
/// a bag's earliest mapped stamp, 0 for a CSV log.
pub fn read_log_with_origin(path: &Path, bag: &BagArgs) -> Result<(RobotLog, i64), Error> {
    if is_bag(path) {
        if !bag.any() {
            return Err(format!(
                "{} is a bag: map its topics (--wheels TOPIC:LEFT,RIGHT or --body TOPIC, and --pose, --odom, --heading, --velocity; docs/ros2.md)",
                path.display()
            )
            .into());
        }
        return Ok(wmr_bag::read_with_origin(path, &bag.mapping())?);
    }
    if bag.any() {
        return Err(format!(
            "{}: the topic flags are for bags; this is a CSV log",
            path.display()
        )
        .into());
    }
    Ok((RobotLog::read(path)?, 0))
}

/// With `pass`, the mapped topics of the bag at `path` as recorded (for
/// `--bag-out-inputs`; a CSV log has none to pass).
pub fn inputs(
    path: &Path,
    bag: &BagArgs,
    pass: bool,
) -> Result<Vec<wmr_bag::write::Passthrough>, Error> {
    if !pass {
        return Ok(Vec::new());
    }
    if !is_bag(path) {
        return Err(format!(
            "--bag-out-inputs: {} is a CSV log, not a bag",
            path.display()
        )
        .into());
    }
    Ok(wmr_bag::write::inputs(path, &bag.mapping())?)
}

/// `wmr log from-bag`.
#[derive(Args, Debug)]
pub struct FromBagArgs {
    /// The bag: a rosbag2 folder, an .mcap or a .db3.
    bag: PathBuf,
    #[command(flatten)]
    topics: BagArgs,
    /// The CSV log to write (docs/robot-logs.md).
    #[arg(long)]
    out: PathBuf,
    /// Replace an existing file that wmr did not write.
    #[arg(long)]
    pub force: bool,
}

/// Read the bag, then write its log atomically.
pub fn from_bag(a: FromBagArgs, overwrite: Overwrite) -> Result<(), Error> {
    check_file_target(&a.out, overwrite)?;
    let log = read_log(&a.bag, &a.topics)?;
    if !is_bag(&a.bag) {
        return Err(format!("{} is not a bag", a.bag.display()).into());
    }
    wmr_logs::write::write_robot_log(&a.out, &log)?;
    println!(
        "wrote {} ({} rows; channels: {})",
        a.out.display(),
        log.samples.len(),
        log.channels
            .iter()
            .map(|c| c.name())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
