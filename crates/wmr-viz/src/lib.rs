//! # wmr-viz
//!
//! Figures and Foxglove logs for the AUKF slip-estimating WMR workspace
//! (Cui et al.):
//!
//! - [`plots`] (feature `plots`): charts with plotters, every line clipped
//!   to its chart (Liang–Barsky), in DejaVu Sans from the `dejavu` crate
//!   (nothing to install).
//! - [`figures`] (feature `plots`): the panels of Figs 4–5 for a run, and
//!   a robot log's estimate with its ±3σ bands.
//! - [`foxglove`] (feature `mcap`): a run as an MCAP file on Foxglove's
//!   schemas (poses, obstacle regions, slip estimates with ±3σ bounds).
//!
//! # Example
//!
//! ```
//! # #[cfg(feature = "mcap")] {
//! let sc = wmr_scenario::Scenario::builtin("paper-line")?;
//! let log = wmr_scenario::simulate(&sc, wmr_scenario::Estimator::Aukf, 0)?;
//! let path = std::env::temp_dir().join(format!("wmr-viz-doc-{}.mcap", std::process::id()));
//! wmr_viz::foxglove::write_mcap(&path, &sc, &log)?;
//! assert!(std::fs::metadata(&path).unwrap().len() > 0);
//! # std::fs::remove_file(&path).unwrap();
//! # }
//! # Ok::<(), wmr_viz::VizError>(())
//! ```

#![deny(missing_docs)]

mod error;
#[cfg(feature = "plots")]
pub mod figures;
#[cfg(feature = "mcap")]
pub mod foxglove;
#[cfg(feature = "plots")]
pub mod plots;

pub use error::VizError;
