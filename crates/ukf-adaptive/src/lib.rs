//! # ukf-adaptive
//!
//! Online adaptation of the process and measurement noise covariances `Q`
//! and `R` of a [`ukf_core`] filter, behind one interface so schemes can be
//! compared. Every scheme reads the per-step [`StepRecord`](ukf_core::StepRecord) (innovation,
//! residual, gain, `P_yy`, the measurement spread, prior and posterior) and
//! returns the `Q` and `R` for the next step.
//!
//! | scheme | equations | reference |
//! |---|---|---|
//! | [`CovarianceMatching`] | paper eqs 19–20: `Q = K C Kᵀ`, `R = C + Σ Wᶜ(𝒴 − ŷ)(𝒴 − ŷ)ᵀ` | Cui et al.; their \[29\] |
//! | [`InnovationMatching`] | `R = C_ν − (P_yy − R)`, `Q = K C_ν Kᵀ` | Mohamed & Schwarz 1999 |
//! | [`ResidualMatching`] | `R = C_ε + H P⁺ Hᵀ`, `Q = K C_ν Kᵀ` | Mohamed & Schwarz 1999 |
//! | [`ForgettingFactor`] | `R = αR + (1−α)(εεᵀ + H P⁺ Hᵀ)`, `Q = αQ + (1−α) K d dᵀ Kᵀ` | Akhlaghi, Zhou & Huang 2017 |
//! | [`SageHusa`] | fading weights `d_k = (1−b)/(1−b^{k+1})` | Sage & Husa 1969 |
//!
//! All schemes share [`AdaptOptions`]: adapt Q, R or both; restrict Q to a
//! block or its diagonal; a warm-up; eigenvalue floors and ceilings; and a
//! PSD guard (symmetrize + eigenvalue clipping). `K C Kᵀ` has rank at most
//! `m < n`, so without a floor the directions it cannot see (e.g. the slip
//! parameters of the paper) get zero process noise and stop adapting; the
//! default Q floor keeps them alive (tested in `tests/rank.rs`).
//!
//! Windows live in fixed-capacity ring buffers (`CAP` const), so a step
//! allocates nothing. `no_std` like `ukf-core`.
//!
//! # Measured
//!
//! Relative Frobenius error of the adapted R (Q known) after 5000 steps on
//! the linear-Gaussian random walk of `tests/common`, 50 seeds, window 500
//! (forgetting/fading factor 0.998), from
//! `cargo test --release -p ukf-adaptive --test convergence -- --ignored --nocapture`:
//!
//! | scheme | mean | std | max |
//! |---|---|---|---|
//! | `CovarianceMatching` (paper; biased, see its docs) | 0.1125 | 0.0407 | 0.2436 |
//! | `InnovationMatching` | 0.0730 | 0.0297 | 0.1627 |
//! | `ResidualMatching` | 0.0670 | 0.0274 | 0.1589 |
//! | `ForgettingFactor` | 0.0445 | 0.0204 | 0.1274 |
//! | `SageHusa` | 0.0514 | 0.0256 | 0.1510 |
//!
//! Adapting Q and R *together* from a far start (Q × 10, R / 4) drifts for
//! every scheme (lag-0 statistics do not separate them); `tests/convergence.rs`
//! asserts that failure rather than hiding it.
//!
//! # Example
//!
//! ```
//! use nalgebra::{SMatrix, SVector};
//! use ukf_adaptive::{adapt_filter, AdaptOptions, InnovationMatching, Observation};
//! use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter, Ukf};
//!
//! struct Walk;
//! impl Manifold<1> for Walk {}
//! impl ProcessModel<1, 1> for Walk {
//!     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
//! }
//! impl MeasurementModel<1, 1, 1> for Walk {
//!     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
//! }
//! let q = SMatrix::<f64, 1, 1>::new(1e-3);
//! let r = SMatrix::<f64, 1, 1>::new(1.0);
//! let mut ukf = Ukf::<1, 1, 1, 3>::new(SVector::zeros(), SMatrix::identity(), q, r, FilterOptions::default())?;
//! let mut adapt = InnovationMatching::<1, 1, 50>::new(50, q, r, AdaptOptions::default())?;
//! let u = SVector::<f64, 1>::zeros();
//! for k in 0..100 {
//!     ukf.predict(&Walk, &u, 1.0)?;
//!     let z = SVector::<f64, 1>::new(if k % 2 == 0 { 0.3 } else { -0.3 });
//!     let rec = *ukf.update(&Walk, &z, &u)?;
//!     adapt_filter(&mut ukf, &mut adapt, &Observation::new(&rec))?;
//! }
//! assert!(ukf.measurement_noise()[(0, 0)] < 1.0); // the ±0.3 data has far less noise than R = 1
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
//!
//! # References
//!
//! - A. H. Mohamed, K. P. Schwarz, "Adaptive Kalman filtering for INS/GPS",
//!   *Journal of Geodesy* 73 (1999) 193–203.
//! - S. Akhlaghi, N. Zhou, Z. Huang, "Adaptive adjustment of noise covariance
//!   in Kalman filter for dynamic state estimation", IEEE PES GM 2017.
//! - A. P. Sage, G. W. Husa, "Adaptive filtering with unknown prior
//!   statistics", JACC 1969.

#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod adapter;
mod bounded;
mod error;
mod guard;
mod options;
mod schemes;
mod sink;
mod window;

pub use adapter::{Noise, NoiseAdapter, Observation};
pub use bounded::{Bounded, clip_relative};
pub use error::AdaptError;
pub use guard::{Bounds, PsdGuard, clip_eigenvalues, guard_psd};
pub use options::{AdaptOptions, AdaptTarget, MatchSignal, Normalisation, QStructure};
pub use schemes::{
    CovarianceMatching, ForgettingFactor, InnovationMatching, ResidualMatching, SageHusa,
};
pub use sink::{adapt_filter, adapt_step};
pub use window::Window;
