//! What is wrong with a robot log ([`LogProblem`], at a line of the file)
//! or with a log and a scenario's filter together ([`Unfit`]).

use core::fmt;

use wmr_scenario::{Estimator, IoCause};

use crate::channel::{Channel, known_columns};

/// A rule of the log format (`docs/robot-logs.md`) that a line breaks.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum LogProblem {
    /// No header row.
    Empty,
    /// The bytes are not valid UTF-8 text.
    NotUtf8,
    /// The file could not be read.
    Unreadable(IoCause),
    /// A header column the format does not have.
    UnknownColumn {
        /// The column.
        column: String,
    },
    /// A header column given twice.
    RepeatedColumn {
        /// The column.
        column: String,
    },
    /// A required column (`t`, `omega_l`, `omega_r`) is missing.
    MissingColumn {
        /// The column.
        column: &'static str,
    },
    /// A channel's columns are in the header only in part.
    PartialGroup(Channel),
    /// A row with another number of fields than the header.
    FieldCount {
        /// The row's fields.
        got: usize,
        /// The header's columns.
        header: usize,
    },
    /// A field that is not a number.
    NotANumber {
        /// The column.
        column: String,
        /// The field as written.
        value: String,
    },
    /// A field that is not finite.
    NotFinite {
        /// The column.
        column: String,
        /// The value.
        value: f64,
    },
    /// A row without `t`.
    NoTime,
    /// A `t` that does not increase.
    TimeNotIncreasing {
        /// The row's `t`.
        t: f64,
        /// The previous row's.
        previous: f64,
    },
    /// One of `omega_l`, `omega_r` without the other.
    HalfWheels,
    /// The header has both wheel speeds and a body velocity.
    TwoInputs,
    /// A row after the first before any wheel speeds: nothing to predict
    /// with.
    NoWheelsYet,
    /// A reading of a channel given only in part.
    PartialReading(Channel),
    /// No data rows.
    NoRows,
    /// A `truth.csv` row that is not a truth row (a column missing, a
    /// field not a number).
    NotATruthRow,
}

impl fmt::Display for LogProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LogProblem::Empty => write!(f, "the log is empty: it needs a header row"),
            LogProblem::NotUtf8 => write!(f, "not UTF-8 text"),
            LogProblem::Unreadable(cause) => write!(f, "{cause}"),
            LogProblem::UnknownColumn { column } => write!(
                f,
                "unknown column `{column}`; the columns are {}",
                known_columns()
            ),
            LogProblem::RepeatedColumn { column } => write!(f, "column `{column}` appears twice"),
            LogProblem::MissingColumn { column } => write!(f, "the column `{column}` is missing"),
            LogProblem::PartialGroup(c) => write!(
                f,
                "the columns {} come together; some are missing",
                c.columns().join(", ")
            ),
            LogProblem::FieldCount { got, header } => {
                write!(f, "{got} fields, but the header has {header}")
            }
            LogProblem::NotANumber { column, value } => {
                write!(f, "`{column}` = `{value}` is not a number")
            }
            LogProblem::NotFinite { column, value } => {
                write!(f, "`{column}` = {value} is not finite")
            }
            LogProblem::NoTime => write!(f, "`t` is empty"),
            LogProblem::TimeNotIncreasing { t, previous } => write!(
                f,
                "t = {t} does not increase (the previous row has t = {previous})"
            ),
            LogProblem::TwoInputs => write!(
                f,
                "the header has both wheel speeds (omega_l, omega_r) and a body velocity (v, \
                 omega): give one input"
            ),
            LogProblem::HalfWheels => {
                write!(f, "omega_l and omega_r are given together or not at all")
            }
            LogProblem::NoWheelsYet => write!(
                f,
                "no wheel speeds yet: the prediction into this row needs omega_l and omega_r"
            ),
            LogProblem::PartialReading(c) => write!(
                f,
                "{} are measured together; some are empty",
                c.columns().join(", ")
            ),
            LogProblem::NoRows => write!(f, "the log has no rows"),
            LogProblem::NotATruthRow => write!(
                f,
                "not a truth row (t, x, y, theta, i_l, i_r, delta, nominal_i_l, nominal_i_r, \
                 nominal_delta, all numbers)"
            ),
        }
    }
}

/// A log and a scenario's filter that do not go together.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Unfit {
    /// The log has no pose, odometry or velocity columns: the filter needs
    /// one three-quantity sensor.
    NoThreeQuantityChannel,
    /// The scenario gives no noise for a channel of the log.
    NoNoiseFor(Channel),
    /// The oracle and the slip-blind controller do not estimate a log.
    NotALogEstimator(Estimator),
    /// A time that is not finite or not after the previous row's
    /// ([`Online`](crate::estimate::Online)).
    TimeNotAfterPrevious {
        /// The row.
        row: usize,
        /// Its time.
        t: f64,
    },
    /// The scenario's sigma points do not fit the filter.
    Sigma(ukf_core::UkfError),
    /// The Nelder–Mead optimiser failed to start or to run.
    Optimiser,
    /// The log has no pose readings, or no hold-out window fits in it
    /// ([`evaluate`](crate::evaluate::evaluate)).
    NothingToHoldOut,
}

impl Unfit {
    /// The setting the problem is with (as error messages name it).
    pub fn field(&self) -> &'static str {
        match self {
            Unfit::NoThreeQuantityChannel => "log",
            Unfit::NoNoiseFor(_) => "sensors",
            Unfit::NotALogEstimator(_) => "filter",
            Unfit::TimeNotAfterPrevious { .. } => "t",
            Unfit::Sigma(_) => "estimator.sigma",
            Unfit::Optimiser => "tune",
            Unfit::NothingToHoldOut => "holdout",
        }
    }
}

/// A stream kind's name in a scenario file.
pub(crate) fn stream_kind_name(c: Channel) -> &'static str {
    match c {
        Channel::Pose => "camera_pose",
        Channel::Odometry => "odometry",
        Channel::Heading => "camera_heading",
        Channel::Velocity => "velocity",
    }
}

impl fmt::Display for Unfit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unfit::NoThreeQuantityChannel => write!(
                f,
                "the log has no pose, odometry or velocity columns: the filter needs one \
                 three-quantity sensor"
            ),
            Unfit::NoNoiseFor(c) => write!(
                f,
                "the log has the columns {}, but the scenario gives no noise for them: add a \
                 [[sensors.stream]] of kind \"{}\" (sensors.kind = \"multi_rate\")",
                c.columns().join(", "),
                stream_kind_name(*c)
            ),
            Unfit::NotALogEstimator(k) => write!(
                f,
                "`{}` is not an estimator of a log (the oracle needs the truth; slip-blind is a \
                 controller on the ukf)",
                k.name()
            ),
            Unfit::TimeNotAfterPrevious { row, t } => write!(
                f,
                "row {row}: time {t} must be finite and after the previous row's"
            ),
            Unfit::Sigma(e) => write!(f, "{e}"),
            Unfit::Optimiser => write!(f, "the Nelder-Mead optimiser failed"),
            Unfit::NothingToHoldOut => write!(
                f,
                "nothing to hold out: the log needs pose columns (x, y, theta) and room for one \
                 window of each --holdout after --offset"
            ),
        }
    }
}
