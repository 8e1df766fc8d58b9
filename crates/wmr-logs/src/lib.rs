//! # wmr-logs
//!
//! Robot logs for the AUKF slip-estimating WMR workspace (Cui et al.):
//!
//! - [`robotlog`]: the documented CSV of wheel speeds and measurements
//!   that `wmr estimate` and `wmr tune` read and `wmr run --export-log`
//!   writes (errors name the line), and the `truth.csv` of a simulated
//!   run.
//! - [`record`]: a closed loop recorded as such a log
//!   ([`simulate_with_log`]), through the runner's
//!   [`Observer`](wmr_scenario::Observer).
//! - [`estimate`]: the scenario's filter over a log, then the unscented
//!   RTS smoother; [`estimate::Online`], the same filter fed one row at a
//!   time; [`estimate::tune`], the diagonal Q and R by maximum likelihood
//!   (argmin's Nelder–Mead).
//! - [`evaluate`](mod@evaluate): whether estimating slip pays on a robot's
//!   log: pose readings held out in windows, every filter and the
//!   slip-blind one scored against the truth (`wmr evaluate`).
//! - [`write`](mod@write): the logs, the truth and the estimates written atomically.
//!
//! # Example
//!
//! ```
//! use wmr_logs::{estimate::estimate, simulate_with_log};
//! use wmr_scenario::{Estimator, Scenario};
//! let sc = Scenario::builtin("paper-line")?;
//! let (run, log) = simulate_with_log(&sc, Estimator::Ukf, 0)?;
//! let est = estimate(&sc, Estimator::Ukf, &log, &mut |_| {})?;
//! assert_eq!(est.rows.len(), run.rows.len());
//! # Ok::<(), wmr_logs::LogError>(())
//! ```

#![deny(missing_docs)]

mod channel;
mod error;
pub mod estimate;
pub mod evaluate;
mod problem;
pub mod record;
pub mod robotlog;
pub mod write;

pub use error::LogError;
pub use problem::{LogProblem, Unfit};
pub use record::simulate_with_log;
