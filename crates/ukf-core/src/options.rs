//! Options shared by all filters.

use crate::chol::{CholeskyPolicy, FactorOrder};
use crate::sigma::SigmaFamily;

/// Options shared by all filters.
///
/// # Example
///
/// ```
/// use ukf_core::{CholeskyPolicy, FilterOptions, SigmaFamily, SigmaRedraw};
/// let o = FilterOptions { cholesky: CholeskyPolicy::JITTER, ..FilterOptions::default() };
/// assert_eq!(o.family, SigmaFamily::PAPER);
/// assert_eq!(o.redraw, SigmaRedraw::Redraw);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FilterOptions {
    /// Sigma-point family (default: the paper's α=1, β=2, κ=0).
    pub family: SigmaFamily,
    /// Whether the update redraws sigma points from the prior (default).
    pub redraw: SigmaRedraw,
    /// What to do when a Cholesky factorisation fails (default: error).
    pub cholesky: CholeskyPolicy,
    /// The order of the plain Cholesky arithmetic of the additive and
    /// augmented filters (default: [`FactorOrder::Pipelined`], the
    /// committed results' bits; [`FactorOrder`] names who ignores it). A
    /// serialized options set without it gets the default.
    #[cfg_attr(feature = "serde", serde(default))]
    pub factor: FactorOrder,
}

impl FilterOptions {
    /// The Cholesky policy and order, as the factorisations take them.
    pub(crate) fn factoring(&self) -> (CholeskyPolicy, FactorOrder) {
        (self.cholesky, self.factor)
    }
}

/// Whether the measurement update draws fresh sigma points from the predicted
/// `N(x⁻, P⁻)` or reuses the propagated points `f(𝒳ᵢ)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum SigmaRedraw {
    /// Redraw `𝒳_{k+1,k}` from `(x⁻, P⁻)` as eq 15 does. With additive noise
    /// this makes the update see `Q`; on a linear model the filter then
    /// equals the Kalman filter exactly. The default. Costs one Cholesky.
    #[default]
    Redraw,
    /// Reuse the propagated points. Saves a Cholesky and keeps odd moments
    /// of the propagated cloud, but with additive noise the points do not
    /// carry `Q`, so `P_xy` misses it (not equal to the KF on linear models).
    /// In the augmented form the points do carry `Q` and the KF is matched.
    Reuse,
}
