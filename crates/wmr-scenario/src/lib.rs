//! # wmr-scenario
//!
//! The closed loop of Cui et al.'s Fig. 3 as a reusable runner: the true
//! plant (slip kinematics with a slip profile and noise, terrain patches
//! with their own slip, an actuator and a gear-motor limit), sensors (pose
//! and/or velocity every step, or several streams at their own rates and
//! latencies: odometry, camera pose or heading, velocity), ultrasonic
//! obstacle sensing, an estimator (the UKF, every `ukf-adaptive` scheme, an
//! oracle, a slip-blind controller) and the unified controller, at a fixed
//! sampling period.
//!
//! - [`Scenario`]: a TOML file (`deny_unknown_fields`; errors name the field
//!   and the problem: [`ScenarioError::Invalid`] with a typed [`Problem`]),
//!   with the paper's two studies built in ([`BUILTINS`]) and shipped under
//!   `scenarios/`, and the experiments of section 5.2 as simulated testbeds
//!   (`exp-line`, `exp-circle`).
//! - [`simulate`]: one run, a [`LogRow`] per step; [`simulate_observed`]
//!   hands every step ([`StepView`]) to an [`Observer`]. The loop is a
//!   pipeline of named steps: sense, estimate, control, actuate, record.
//! - [`Plant`], [`ScenarioReference`] and [`Controller`]: the loop's
//!   parts on their own, for a user's loop (a robot, another simulator,
//!   Python); the closed loop is exactly these three and the estimator.
//! - [`Estimator`]: which estimate feeds the controller (a UKF, an
//!   adaptive scheme, the oracle, the slip-blind controller), beside the
//!   filter's form ([`FilterForm`]).
//! - [`log_pass`]: the same filter driven by a robot log's rows
//!   ([`LogPass`]; `wmr-logs` builds estimation and tuning on it).
//! - [`Metrics`]: slip-estimation errors against the nominal and the noisy
//!   truth, obstacle clearance, tracking, settling, effort, saturation.
//! - [`monte_carlo`]: seeds in parallel (rayon), bit-identical results.
//!
//! Public modules:
//!
//! - [`output`]: CSV/JSON and atomic output directories that never replace
//!   what `wmr` did not write.
//!
//! Beside this crate: `wmr-logs` (robot logs), `wmr-batch` (shards, merge,
//! sweeps) and `wmr-viz` (figures, MCAP for Foxglove).
//!
//! # Example
//!
//! ```
//! use wmr_scenario::{simulate, Estimator, Metrics, Scenario};
//! let sc = Scenario::builtin("paper-line")?;
//! let log = simulate(&sc, Estimator::Aukf, 0)?;
//! let m = Metrics::of(&sc, &log);
//! assert!(!m.collided);
//! # Ok::<(), wmr_scenario::ScenarioError>(())
//! ```

#![deny(missing_docs)]

mod config;
mod control;
mod error;
mod estimator;
mod kind;
mod mc;
mod metrics;
pub mod output;
mod plant;
mod runlog;
mod sensing;
mod sim;
mod validate;

pub use config::{
    AdaptiveSpec, Auto, BUILTINS, BarrierSpec, ControllerSpec, EXP_CIRCLE, EXP_LINE, EstimatorSpec,
    Fault, FilterForm, MAX_FILE_BYTES, MAX_ITEMS, MAX_LATENCY_STEPS, MAX_STEPS, MAX_VERTICES,
    MAX_WINDOW, MetricsSpec, NoBarrier, ObstacleSpec, PAPER_CIRCLE, PAPER_LINE, ParkingSpec,
    RateSpec, ReferenceTiming, SafetySpec, Scenario, SensorKind, SensorStream, Sensors,
    SettleReference, SlipModel, SlipModelSpec, StreamKind, UltrasonicSpec, Wheel,
};
pub use control::{Command, Controller, ScenarioReference};
pub use error::{IoCause, Problem, Quantity, ScenarioError, StepFailure};
pub use estimator::{LogPass, PassScores, PassStep, log_pass};
pub use kind::Estimator;
pub use mc::{MAX_RUNS, MetricFn, MonteCarlo, SUMMARISED, check_runs, monte_carlo, summary_text};
pub use metrics::{
    BandKind, ControlQuality, ErrorSource, ErrorStats, Metrics, ParamErrors, SettlingReading,
    Summary, WheelSmoothness, settling,
};
pub use plant::{Plant, Sensed};
pub use runlog::{LogRow, Region, RunLog};
pub use sensing::Arrival;
pub use sim::{Observer, StepView, simulate, simulate_observed};
pub use validate::{NEAR_LIMIT, NearLimit};
