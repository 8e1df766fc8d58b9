//! What is wrong with a set of shards ([`MergeProblem`]) or a sweep
//! ([`SweepProblem`]).

use core::fmt;

use wmr_scenario::{Estimator, IoCause, ScenarioError};

/// Why shard files do not make one Monte Carlo or sweep.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum MergeProblem {
    /// No files were given.
    NoFiles,
    /// The manifests' seeds are out of range.
    Runs(Box<ScenarioError>),
    /// Columns another version of `wmr` wrote.
    ForeignColumns,
    /// The manifest beside a shard could not be read.
    ManifestUnreadable {
        /// The manifest's path.
        manifest: String,
        /// What the OS said.
        cause: IoCause,
    },
    /// The file beside a shard is not a shard manifest.
    NotAManifest,
    /// A manifest disagrees with the first one.
    Differs {
        /// What differs.
        what: &'static str,
        /// The first shard's path.
        first: String,
    },
    /// A shard index past the count.
    OutOfRange {
        /// The index.
        index: usize,
        /// The count.
        count: usize,
    },
    /// A shard given twice.
    Twice {
        /// The index.
        index: usize,
        /// The count.
        count: usize,
    },
    /// A shard not given.
    Missing {
        /// The index.
        index: usize,
        /// The count.
        count: usize,
    },
    /// A shard's CSV could not be read.
    Unreadable(IoCause),
    /// A shard's CSV is not a shard's rows (not text, not CSV).
    NotCsv,
    /// A row that breaks the shard's format, at a line.
    Line {
        /// The line (1-based).
        line: u64,
        /// What is wrong.
        problem: RowProblem,
    },
    /// The shard ends before its last seed.
    EndsEarly {
        /// The seed that is missing.
        next: u64,
    },
}

/// What is wrong with one row of a shard's CSV.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RowProblem {
    /// Another number of fields than the manifest's columns.
    FieldCount {
        /// The row's fields.
        got: usize,
        /// The columns.
        expected: usize,
    },
    /// A seed that is not a whole number.
    BadSeed,
    /// A seed out of order.
    SeedOrder {
        /// The seed.
        seed: u64,
        /// The shard.
        index: usize,
        /// Of how many.
        count: usize,
        /// Its seeds, `start..end`.
        seeds: (u64, u64),
    },
    /// A `collided` that is not `true` or `false`.
    BadCollided,
    /// A metric that is not a number: its column.
    BadValue {
        /// The column.
        column: String,
    },
}

impl fmt::Display for MergeProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MergeProblem::NoFiles => write!(f, "no shard files given"),
            MergeProblem::Runs(e) => write!(f, "{e}"),
            MergeProblem::ForeignColumns => write!(
                f,
                "its columns are not this wmr's (written by another version?)"
            ),
            MergeProblem::ManifestUnreadable { manifest, cause } => {
                write!(f, "its manifest {manifest}: {cause}")
            }
            MergeProblem::NotAManifest => write!(f, "not a shard manifest"),
            MergeProblem::Differs { what, first } => {
                write!(f, "its {what} differs from {first}'s")
            }
            MergeProblem::OutOfRange { index, count } => {
                write!(f, "shard {index}/{count} is out of range")
            }
            MergeProblem::Twice { index, count } => {
                write!(f, "shard {index}/{count} is given twice")
            }
            MergeProblem::Missing { index, count } => {
                write!(f, "shard {index}/{count} is missing")
            }
            MergeProblem::Unreadable(cause) => write!(f, "{cause}"),
            MergeProblem::NotCsv => write!(f, "not a shard's CSV"),
            MergeProblem::Line { line, problem } => write!(f, "line {line}: {problem}"),
            MergeProblem::EndsEarly { next } => write!(f, "ends before seed {next} of its shard"),
        }
    }
}

impl fmt::Display for RowProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RowProblem::FieldCount { got, expected } => {
                write!(f, "{got} fields, expected {expected}")
            }
            RowProblem::BadSeed => write!(f, "a seed that is not a whole number"),
            RowProblem::SeedOrder {
                seed,
                index,
                count,
                seeds: (start, end),
            } => write!(
                f,
                "seed {seed} is not the next seed of shard {index}/{count} ({start}..{end})"
            ),
            RowProblem::BadCollided => write!(f, "`collided` is neither true nor false"),
            RowProblem::BadValue { column } => write!(f, "`{column}` is not a number"),
        }
    }
}

/// What is wrong with a sweep: its file, a dotted path, or a point's value.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SweepProblem {
    /// A path with an empty name.
    EmptyName,
    /// A `[` without `]`.
    UnclosedIndex,
    /// An index that is not a whole number.
    NotAnIndex,
    /// Something after an index other than `.` or `[`.
    AfterIndex,
    /// No such field: its name.
    NoField {
        /// The name.
        name: String,
    },
    /// An index past the end of an array.
    PastEnd {
        /// The index.
        index: usize,
        /// The array's length.
        len: usize,
    },
    /// A name inside a value, not a table.
    InsideValue {
        /// The name.
        name: String,
    },
    /// An index into a value that is not an array.
    NotAnArray {
        /// The index.
        index: usize,
    },
    /// The values do not make a scenario (a wrong type): the parser's
    /// error.
    NotAScenario(Box<toml::de::Error>),
    /// The scenario's checks refuse the point.
    Refused(Box<ScenarioError>),
    /// Both a grid and a list of points.
    GridAndPoints,
    /// A parameter without values.
    NoValues,
    /// No filters.
    NoFilters,
    /// A filter name that is none of [`Estimator::NAMES`].
    UnknownFilter {
        /// The name given.
        name: String,
    },
    /// No seeds.
    NoSeeds,
    /// `--shard` that is not `i/n` with `0 ≤ i < n`.
    BadShard,
}

impl fmt::Display for SweepProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SweepProblem::EmptyName => write!(f, "an empty name"),
            SweepProblem::UnclosedIndex => write!(f, "a `[` without `]`"),
            SweepProblem::NotAnIndex => write!(f, "an index that is not a whole number"),
            SweepProblem::AfterIndex => write!(f, "something other than `.` or `[` after an index"),
            SweepProblem::NoField { name } => write!(f, "no field `{name}`"),
            SweepProblem::PastEnd { index, len } => {
                write!(f, "index {index} is past the end (length {len})")
            }
            SweepProblem::InsideValue { name } => {
                write!(f, "`{name}` is inside a value, not a table")
            }
            SweepProblem::NotAnArray { index } => {
                write!(f, "[{index}] indexes a value that is not an array")
            }
            SweepProblem::NotAScenario(e) => write!(f, "{e}"),
            SweepProblem::Refused(e) => write!(f, "{e}"),
            SweepProblem::GridAndPoints => write!(f, "give a grid or a list of points, not both"),
            SweepProblem::NoValues => write!(f, "no values"),
            SweepProblem::NoFilters => write!(f, "no filters"),
            SweepProblem::UnknownFilter { name } => {
                write!(f, "unknown filter `{name}`; one of: {}", Estimator::NAMES)
            }
            SweepProblem::NoSeeds => write!(f, "must be at least 1"),
            SweepProblem::BadShard => write!(f, "not i/n with 0 ≤ i < n (e.g. 0/4)"),
        }
    }
}
