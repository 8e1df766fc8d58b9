//! Applying adapted noise to any `ukf-core` filter through
//! [`SigmaFilter`](ukf_core::SigmaFilter).

use nalgebra::SMatrix;
use ukf_core::SigmaFilter;

use crate::adapter::{NoiseAdapter, Observation};
use crate::error::AdaptError;

/// Observe a step with `adapter` and install the resulting `Q`, `R` in
/// `filter` for its next step. Works with every filter of `ukf-core`
/// (additive, square-root, augmented, dynamic through `dynamic::Fixed`).
///
/// # Errors
///
/// The adapter's error (nothing changes), or [`AdaptError::Filter`] if the
/// filter rejects the noise (the filter keeps its old noise: `Q` and `R` are
/// installed together or not at all).
///
/// # Example
///
/// See the crate-level example.
pub fn adapt_filter<const N: usize, const M: usize, const U: usize, F, A>(
    filter: &mut F,
    adapter: &mut A,
    obs: &Observation<'_, N, M>,
) -> Result<(), AdaptError>
where
    F: SigmaFilter<N, M, U> + ?Sized,
    A: NoiseAdapter<N, M> + ?Sized,
{
    adapter.observe(obs)?;
    install(filter, adapter)
}

/// Observe the filter's own last step (no copy of the record) and install
/// the adapted noise. `posterior_spread` is `H P⁺ Hᵀ` for the schemes that
/// need it ([`NoiseAdapter::needs_posterior_spread`]; compute it with
/// [`SigmaFilter::measurement_spread`] after the update).
///
/// # Errors
///
/// As [`adapt_filter`].
pub fn adapt_step<const N: usize, const M: usize, const U: usize, F, A>(
    filter: &mut F,
    adapter: &mut A,
    posterior_spread: Option<&SMatrix<f64, M, M>>,
) -> Result<(), AdaptError>
where
    F: SigmaFilter<N, M, U> + ?Sized,
    A: NoiseAdapter<N, M> + ?Sized,
{
    adapter.observe(&Observation {
        record: filter.last_step(),
        posterior_spread,
    })?;
    install(filter, adapter)
}

/// Install the adapter's proposed noise: without a second test when the
/// adapter has proofs of both matrices
/// ([`NoiseAdapter::checked_noise`]), else through `set_noise`.
fn install<const N: usize, const M: usize, const U: usize, F, A>(
    filter: &mut F,
    adapter: &A,
) -> Result<(), AdaptError>
where
    F: SigmaFilter<N, M, U> + ?Sized,
    A: NoiseAdapter<N, M> + ?Sized,
{
    match adapter.checked_noise() {
        Some((q, r)) => filter.set_checked_noise(q, r)?,
        None => {
            let noise = adapter.noise();
            filter.set_noise(noise.q, noise.r)?;
        }
    }
    Ok(())
}
