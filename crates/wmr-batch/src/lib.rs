//! # wmr-batch
//!
//! Batch runs of the AUKF slip-estimating WMR scenarios beyond one
//! machine:
//!
//! - [`shard`]: a deterministic slice of a Monte Carlo's seeds
//!   ([`shard::Shard`]), one CSV row per run with a manifest carrying the
//!   scenario's SHA-256, and [`shard::merge`], whose summaries equal the
//!   whole run's bit for bit.
//! - [`sweep`]: a grid or a list of points over scenario fields by dotted
//!   path, times filters and seeds, in parallel (rayon) and in shards.
//!
//! # Example
//!
//! ```
//! use wmr_batch::shard::Shard;
//! let s = Shard::parse("1/4")?;
//! assert_eq!(s.seeds(0, 10), 2..5);
//! # Ok::<(), wmr_batch::BatchError>(())
//! ```

#![deny(missing_docs)]

mod error;
mod problem;
pub mod shard;
pub mod sweep;

pub use error::BatchError;
pub use problem::{MergeProblem, RowProblem, SweepProblem};
