//! # ukf-core
//!
//! Fixed-size, allocation-free Unscented Kalman Filters for Rust, usable on
//! their own (`cargo add ukf-core`) and the estimator core of the
//! reproduction of Cui et al., *An Adaptive Unscented Kalman Filter-based
//! Controller for Simultaneous Obstacle Avoidance and Tracking of Wheeled
//! Mobile Robots with Unknown Slipping Parameters* (section 3, eqs 10–18).
//!
//! - Models are small traits: [`ProcessModel`] (`x' = f(x, u, dt)`),
//!   [`MeasurementModel`] (`z = h(x, u)`, input-dependent so velocities can be
//!   measured) and their noisy forms for the augmented filter. A
//!   measurement that picks state components (a pose, a position, a
//!   heading) can say so ([`MeasurementModel::SELECTS`]); [`Ukf`]'s update
//!   then takes its moments in closed form, without sigma points. One
//!   whose leading rows select (a pose beside velocities) says which
//!   ([`MeasurementModel::SELECTS_LEADING`]): those rows' moments go in
//!   closed form, the others' through the points. The
//!   filters hand a model all its sigma points at once
//!   ([`ProcessModel::transition_columns`],
//!   [`MeasurementModel::measure_columns`]), so a model can share work
//!   between them (the slip model's points share one heading's sine and
//!   cosine).
//! - [`Manifold`] hooks (residual, addition, weighted mean) with linear
//!   defaults make headings near ±π work, including with zero or negative
//!   centre weights ([`mean_with_angles`]).
//! - Sigma-point families ([`SigmaFamily`]): van der Merwe scaled, Julier,
//!   simplex (`n + 1` points) and spherical cubature.
//! - The [`unscented_transform`] is a free function.
//! - Filters: additive-noise [`Ukf`] (eq 15), augmented-noise
//!   [`AugmentedUkf`] (eq 13, `P^a = diag(P, Q, R)`), square-root
//!   [`SquareRootUkf`] (van der Merwe & Wan 2001) and, with the `dynamic`
//!   feature, the run-time-sized `dynamic::DynUkf` (through
//!   `dynamic::Fixed`). All implement one trait, [`SigmaFilter`]: predict,
//!   update, the noise setters, the record, NEES.
//! - One filter fuses several sensors, each with its own dimension, `R` and
//!   rate: the filter's own sensor, plus any number of [`Sensor`]s applied
//!   with [`SigmaFilter::update_sensor`]; a missing measurement is a no-op.
//! - Every step fills a plain [`StepRecord`] (innovation, residual, `P_yy`,
//!   `P_xy`, gain, prior, posterior, NIS, log-likelihood) for adaptive
//!   schemes, without allocating.
//! - [`UnscentedRts`] smooths the posteriors of any of them backwards
//!   (Särkkä 2008), with each step's own `Q`, irregular steps and missing
//!   measurements.
//! - A noise covariance checked once ([`CheckedCovariance`], for example
//!   by an adaptive scheme's PSD guard) is installed without a second test
//!   ([`SigmaFilter::set_checked_noise`]).
//! - Cholesky failures follow an explicit [`CholeskyPolicy`]: error, growing
//!   jitter, or the nearest SPD matrix. A failed step never leaves NaN or a
//!   half-updated filter.
//!
//! `no_std` (math through `libm`, so results are bit-identical with and
//! without `std`); `std` is the default feature, `serde` is optional.
//! `fma` (opt-in) fuses the sums of products on a target with hardware
//! FMA: faster built native, with other last bits ([`math::madd`]).
//!
//! # Example
//!
//! Track a unicycle from noisy pose measurements, with a wrapped heading:
//!
//! ```
//! use nalgebra::{SMatrix, SVector};
//! use ukf_core::{
//!     mean_with_angles, residual_with_angles, sigma_count, FilterOptions, Manifold,
//!     MeasurementModel, ProcessModel, SigmaFilter, Ukf,
//! };
//!
//! /// State [x, y, θ]; input [v, ω].
//! #[derive(Clone, Copy, Debug)]
//! struct Pose;
//! impl Manifold<3> for Pose {
//!     fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
//!         residual_with_angles(a, b, &[2])
//!     }
//!     fn mean<const S: usize>(&self, p: &SMatrix<f64, 3, S>, w: &SVector<f64, S>, n: usize) -> SVector<f64, 3> {
//!         mean_with_angles(p, w, n, &[2])
//!     }
//! }
//! impl ProcessModel<3, 2> for Pose {
//!     fn transition(&self, x: &SVector<f64, 3>, u: &SVector<f64, 2>, dt: f64) -> SVector<f64, 3> {
//!         SVector::<f64, 3>::new(x[0] + dt * u[0] * x[2].cos(), x[1] + dt * u[0] * x[2].sin(), x[2] + dt * u[1])
//!     }
//! }
//! impl MeasurementModel<3, 3, 2> for Pose {
//!     fn measure(&self, x: &SVector<f64, 3>, _u: &SVector<f64, 2>) -> SVector<f64, 3> { *x }
//! }
//!
//! let mut ukf = Ukf::<3, 3, 2, { sigma_count(3) }, Pose>::with_space(
//!     Pose,
//!     SVector::<f64, 3>::new(0.0, 0.0, 3.1),
//!     SMatrix::identity() * 0.1,
//!     SMatrix::identity() * 1e-4,
//!     SMatrix::identity() * 1e-2,
//!     FilterOptions::default(),
//! )?;
//! let u = SVector::<f64, 2>::new(1.0, 0.5);
//! ukf.predict(&Pose, &u, 0.1)?;
//! let rec = ukf.update(&Pose, &SVector::<f64, 3>::new(-0.1, 0.0, -3.1), &u)?;
//! // The heading crossed +π and stayed near it: no 2π jump.
//! assert!(ukf_core::wrap_angle(rec.posterior_mean[2] - 3.15).abs() < 0.1);
//! # Ok::<(), ukf_core::UkfError>(())
//! ```
//!
//! # References
//!
//! - M. Cui, H. Liu, W. Liu, Y. Qin, *J. Intell. Robot. Syst.* (the spec of
//!   this workspace; `docs/reproduction.md` records every interpretation).
//! - E. A. Wan, R. van der Merwe, "The unscented Kalman filter for nonlinear
//!   estimation", AS-SPCC 2000.
//! - R. van der Merwe, E. A. Wan, "The square-root unscented Kalman filter for
//!   state and parameter-estimation", ICASSP 2001.

#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod augmented;
mod chol;
mod columns;
mod correct;
mod covariance;
#[cfg(feature = "dynamic")]
pub mod dynamic;
mod error;
mod filter;
mod finite;
mod likelihood;
pub mod math;
mod model;
mod options;
mod record;
mod sigma;
mod smoother;
mod srukf;
mod transform;
mod ukf;

pub use augmented::AugmentedUkf;
pub use chol::{
    CholeskyPolicy, Factor, FactorOrder, Repair, asymmetry, chol_downdate, chol_update, cholesky,
    cholesky_ordered, is_positive_definite, nearest_spd, psd_sqrt, symmetric_eigen, symmetrize,
};
pub use covariance::CheckedCovariance;
pub use error::{Quantity, UkfError};
pub use filter::{Sensor, SigmaFilter};
pub use finite::all_finite;
pub use likelihood::nees;
pub use model::{
    AdditiveNoise, Manifold, MeasurementModel, NoisyMeasurementModel, NoisyProcessModel,
    ProcessModel, linear_mean, mean_with_angles, residual_with_angles, wrap_angle,
};
pub use options::{FilterOptions, SigmaRedraw};
pub use record::StepRecord;
pub use sigma::{SigmaFamily, SigmaWeights, sigma_count};
pub use smoother::{RtsStep, UnscentedRts};
pub use srukf::SquareRootUkf;
pub use transform::{Euclidean, Transformed, unscented_transform, unscented_transform_on};
pub use ukf::Ukf;

/// The README's example, compiled and run as a doctest so it cannot go stale.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
