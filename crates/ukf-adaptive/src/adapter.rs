//! The trait every adaptive scheme implements ([`NoiseAdapter`]), what it
//! sees of one filter step ([`Observation`]) and what it adapts ([`Noise`]).

use nalgebra::SMatrix;
use ukf_core::{CheckedCovariance, StepRecord};

use crate::error::AdaptError;

/// A pair of noise covariances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise<const N: usize, const M: usize> {
    /// Process noise `Q`.
    pub q: SMatrix<f64, N, N>,
    /// Measurement noise `R`.
    pub r: SMatrix<f64, M, M>,
}

/// What a scheme sees of one completed predict+update.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a, const N: usize, const M: usize> {
    /// The filter's step record.
    pub record: &'a StepRecord<N, M>,
    /// `H P⁺ Hᵀ` by sigma points (from
    /// [`SigmaFilter::measurement_spread`](ukf_core::SigmaFilter::measurement_spread) after
    /// the update); needed by [`ResidualMatching`](crate::ResidualMatching) and [`ForgettingFactor`](crate::ForgettingFactor).
    pub posterior_spread: Option<&'a SMatrix<f64, M, M>>,
}

impl<'a, const N: usize, const M: usize> Observation<'a, N, M> {
    /// An observation without the posterior spread.
    pub fn new(record: &'a StepRecord<N, M>) -> Self {
        Self {
            record,
            posterior_spread: None,
        }
    }

    /// An observation with the posterior spread `H P⁺ Hᵀ`.
    pub fn with_posterior_spread(
        record: &'a StepRecord<N, M>,
        spread: &'a SMatrix<f64, M, M>,
    ) -> Self {
        Self {
            record,
            posterior_spread: Some(spread),
        }
    }
}

/// A noise-adaptation scheme: observe a step, produce the next `Q` and `R`.
///
/// An observation that is rejected (non-finite values, a missing posterior
/// spread) returns an error and changes nothing in the scheme.
pub trait NoiseAdapter<const N: usize, const M: usize> {
    /// Observe one completed step and return the noise for the next one.
    ///
    /// # Errors
    ///
    /// [`AdaptError`] for non-finite input or a missing posterior spread; the
    /// scheme is unchanged then.
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError>;

    /// The noise currently proposed.
    fn noise(&self) -> &Noise<N, M>;

    /// Number of steps observed.
    fn steps(&self) -> usize;

    /// Short name for tables and logs.
    fn name(&self) -> &'static str;

    /// Proofs that the proposed noise ([`noise`](Self::noise)) passes a
    /// filter's test, when the scheme has them: [`adapt_step`](crate::adapt_step)
    /// and [`adapt_filter`](crate::adapt_filter) then install the pair with
    /// [`SigmaFilter::set_checked_noise`](ukf_core::SigmaFilter::set_checked_noise),
    /// without a second test. The schemes of this crate return them whenever
    /// the guard's lift applied to both matrices (or both are the nominal
    /// ones); the default, `None`, has the filter check the noise.
    ///
    /// An implementation must return the matrices of [`noise`](Self::noise):
    /// these are the ones installed.
    fn checked_noise(&self) -> Option<(&CheckedCovariance<N>, &CheckedCovariance<M>)> {
        None
    }

    /// Whether this scheme reads [`Observation::posterior_spread`].
    fn needs_posterior_spread(&self) -> bool {
        false
    }
}
