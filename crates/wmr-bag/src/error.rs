//! The crate's one error type.

use core::fmt;
use std::path::PathBuf;

/// What went wrong reading a bag as a robot log. Nothing is written when a
/// read fails.
#[derive(Debug)]
#[non_exhaustive]
pub enum BagError {
    /// The bag (or one of its files) could not be read.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A path that is neither a bag folder, an `.mcap` nor a `.db3` file.
    NotABag {
        /// The path.
        path: PathBuf,
    },
    /// A storage file that is truncated or corrupt.
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What the storage reader said.
        detail: String,
    },
    /// A bag file over [`MAX_BAG_BYTES`](crate::MAX_BAG_BYTES).
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (bytes).
        bytes: u64,
        /// The limit (bytes).
        limit: u64,
    },
    /// A mapped topic that is not in the bag.
    NoSuchTopic {
        /// The topic.
        topic: String,
        /// The bag's topics and types.
        available: Vec<(String, String)>,
    },
    /// A mapped topic whose type the flag cannot read.
    WrongType {
        /// The topic.
        topic: String,
        /// Its type.
        found: String,
        /// The types the flag reads.
        expected: Vec<&'static str>,
    },
    /// A schema stored in the bag that does not define its type.
    SchemaMismatch {
        /// The topic.
        topic: String,
        /// The type name.
        type_name: String,
    },
    /// A message that does not decode.
    Decode {
        /// The topic.
        topic: String,
        /// The message's index on its topic (from 0).
        index: usize,
        /// What failed.
        detail: String,
    },
    /// A joint that is not in a `JointState` message.
    NoSuchJoint {
        /// The topic.
        topic: String,
        /// The joint.
        joint: String,
        /// The message's index.
        index: usize,
        /// The joints it has.
        names: Vec<String>,
    },
    /// A `TFMessage` topic mapped without its `PARENT,CHILD` frames, or a
    /// `JointState` topic without its `LEFT,RIGHT` joints.
    BadMapping {
        /// The flag.
        flag: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// No wheel-speed (or body-velocity) message at or before the second
    /// row: the filter has no input to predict with.
    NoInputBeforeMeasurement {
        /// The time of the first row without input (s from the bag's
        /// first stamp).
        t: f64,
    },
    /// Nothing was read from the mapped topics.
    Empty,
    /// A non-finite value where the log needs a number.
    NotFinite {
        /// The topic.
        topic: String,
        /// The message's index.
        index: usize,
    },
    /// A bag that could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// The output directory refused or failed (`wmr_scenario::output`).
    Output(wmr_scenario::ScenarioError),
    /// More rows than a robot log may have
    /// ([`MAX_LOG_ROWS`](wmr_logs::robotlog::MAX_LOG_ROWS)).
    TooManyRows {
        /// The rows the bag would give.
        rows: usize,
    },
}

impl fmt::Display for BagError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BagError::NoSuchTopic { .. }
            | BagError::WrongType { .. }
            | BagError::SchemaMismatch { .. }
            | BagError::Decode { .. }
            | BagError::NoSuchJoint { .. }
            | BagError::BadMapping { .. } => self.fmt_mapping(f),
            BagError::Io { path, cause } => write!(f, "{}: {cause}", path.display()),
            BagError::NotABag { path } => write!(
                f,
                "{}: not a rosbag2 bag (a folder with .mcap or .db3 files, an .mcap or a .db3 file)",
                path.display()
            ),
            BagError::Corrupt { path, detail } => {
                write!(f, "{}: truncated or corrupt: {detail}", path.display())
            }
            BagError::TooLarge { path, bytes, limit } => write!(
                f,
                "{}: {bytes} bytes, over the {limit} a bag file may have",
                path.display()
            ),
            BagError::NoInputBeforeMeasurement { t } => write!(
                f,
                "no wheel-speed message at or before the measurement at t = {t} s \
                 (only the first row may have no input)"
            ),
            BagError::Empty => write!(f, "the mapped topics have no messages"),
            BagError::NotFinite { topic, index } => {
                write!(f, "topic {topic}, message {index}: a value is not finite")
            }
            BagError::Write { path, detail } => {
                write!(f, "{}: could not write the bag: {detail}", path.display())
            }
            BagError::Output(e) => write!(f, "{e}"),
            BagError::TooManyRows { rows } => write!(
                f,
                "the bag gives {rows} rows, over the {} a robot log may have",
                wmr_logs::robotlog::MAX_LOG_ROWS
            ),
        }
    }
}

impl BagError {
    /// The errors of a flag's topic and its messages.
    fn fmt_mapping(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BagError::NoSuchTopic { topic, available } => {
                let list: Vec<String> = available
                    .iter()
                    .map(|(t, ty)| format!("{t} ({ty})"))
                    .collect();
                write!(
                    f,
                    "topic {topic} is not in the bag; it has: {}",
                    list.join(", ")
                )
            }
            BagError::WrongType {
                topic,
                found,
                expected,
            } => write!(
                f,
                "topic {topic} is {found}, which this flag cannot read (it reads {})",
                expected.join(", ")
            ),
            BagError::SchemaMismatch { topic, type_name } => write!(
                f,
                "topic {topic}: its schema in the bag does not define {type_name}"
            ),
            BagError::Decode {
                topic,
                index,
                detail,
            } => {
                write!(
                    f,
                    "topic {topic}, message {index}: does not decode: {detail}"
                )
            }
            BagError::NoSuchJoint {
                topic,
                joint,
                index,
                names,
            } => write!(
                f,
                "topic {topic}, message {index}: no joint `{joint}` (it has: {})",
                names.join(", ")
            ),
            BagError::BadMapping { flag, detail } => write!(f, "--{flag}: {detail}"),
            _ => Ok(()),
        }
    }
}

impl core::error::Error for BagError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            BagError::Io { cause, .. } => Some(cause),
            BagError::Output(e) => Some(e),
            _ => None,
        }
    }
}

impl From<wmr_scenario::ScenarioError> for BagError {
    fn from(e: wmr_scenario::ScenarioError) -> Self {
        BagError::Output(e)
    }
}
