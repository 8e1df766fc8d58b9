//! Applying adapted noise to a `ukf-core` filter.

use nalgebra::SMatrix;
use ukf_core::{AugmentedUkf, Manifold, SquareRootUkf, StepRecord, Ukf, UkfError};

use crate::error::AdaptError;
use crate::{NoiseAdapter, Observation};

/// A filter whose `Q` and `R` can be replaced.
pub trait NoiseSink<const N: usize, const M: usize> {
    /// Replace both covariances. Implementations validate `q` and `r` first
    /// and change nothing if either is rejected.
    ///
    /// # Errors
    ///
    /// The filter's own validation error.
    fn set_noise(&mut self, q: &SMatrix<f64, N, N>, r: &SMatrix<f64, M, M>)
    -> Result<(), UkfError>;

    /// The record of the filter's most recent step.
    fn last_step(&self) -> &StepRecord<N, M>;
}

macro_rules! impl_sink {
    ($ty:ty, [$($g:tt)*]) => {
        impl<$($g)*> NoiseSink<N, M> for $ty {
            fn set_noise(&mut self, q: &SMatrix<f64, N, N>, r: &SMatrix<f64, M, M>) -> Result<(), UkfError> {
                let (q0, r0) = (*self.process_noise(), *self.measurement_noise());
                self.set_process_noise(*q)?;
                if let Err(e) = self.set_measurement_noise(*r) {
                    // Restore Q so the pair is set atomically.
                    self.set_process_noise(q0)?;
                    debug_assert_eq!(*self.measurement_noise(), r0);
                    return Err(e);
                }
                Ok(())
            }
            fn last_step(&self) -> &StepRecord<N, M> {
                <$ty>::last_step(self)
            }
        }
    };
}

impl_sink!(Ukf<N, M, U, S, X>, [const N: usize, const M: usize, const U: usize, const S: usize, X: Manifold<N>]);
impl_sink!(SquareRootUkf<N, M, U, S, X>, [const N: usize, const M: usize, const U: usize, const S: usize, X: Manifold<N>]);
impl_sink!(
    AugmentedUkf<N, M, U, N, M, NA, S, X>,
    [const N: usize, const M: usize, const U: usize, const NA: usize, const S: usize, X: Manifold<N>]
);

/// Observe a step with `adapter` and install the resulting `Q`, `R` in
/// `filter` for its next step.
///
/// # Errors
///
/// The adapter's error (nothing changes), or [`AdaptError::Filter`] if the
/// filter rejects the noise (the filter keeps its old noise).
pub fn adapt_filter<const N: usize, const M: usize, F, A>(
    filter: &mut F,
    adapter: &mut A,
    obs: &Observation<'_, N, M>,
) -> Result<(), AdaptError>
where
    F: NoiseSink<N, M> + ?Sized,
    A: NoiseAdapter<N, M> + ?Sized,
{
    let noise = *adapter.observe(obs)?;
    filter.set_noise(&noise.q, &noise.r)?;
    Ok(())
}

/// Observe the filter's own last step (no copy of the record) and install
/// the adapted noise. `posterior_spread` is `H P⁺ Hᵀ` for the schemes that
/// need it ([`NoiseAdapter::needs_posterior_spread`]).
///
/// # Errors
///
/// As [`adapt_filter`].
pub fn adapt_step<const N: usize, const M: usize, F, A>(
    filter: &mut F,
    adapter: &mut A,
    posterior_spread: Option<&SMatrix<f64, M, M>>,
) -> Result<(), AdaptError>
where
    F: NoiseSink<N, M> + ?Sized,
    A: NoiseAdapter<N, M> + ?Sized,
{
    let noise = *adapter.observe(&Observation {
        record: filter.last_step(),
        posterior_spread,
    })?;
    filter.set_noise(&noise.q, &noise.r)?;
    Ok(())
}
