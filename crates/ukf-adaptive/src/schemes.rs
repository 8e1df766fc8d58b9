//! The adaptation schemes.

use nalgebra::{SMatrix, SVector};
use ukf_core::StepRecord;

use crate::adapter::{Noise, NoiseAdapter, Observation};
use crate::error::AdaptError;
use crate::options::{AdaptOptions, Core, MatchSignal, Normalisation};
use crate::window::Window;

/// Default warm-up of the recursive schemes.
const RECURSIVE_WARMUP: usize = 10;

fn finite<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    what: &'static str,
) -> Result<(), AdaptError> {
    if ukf_core::all_finite(m.as_slice()) {
        Ok(())
    } else {
        Err(AdaptError::NonFinite(what))
    }
}

/// `K C Kᵀ`, the matched process noise of the paper's scheme (eqs 19–20)
/// and of innovation matching, with nalgebra's bits: each entry of `K C` and of `(K C) Kᵀ` sums
/// its products in the order `K * C * K.transpose()` does (ascending inner
/// index, from the first product), but column by column on contiguous
/// storage, with no call into the generic product (the 20 s AUKF scenario
/// spent about 1,700 instructions a step there).
fn sandwich<const N: usize, const M: usize>(
    k: &SMatrix<f64, N, M>,
    c: &SMatrix<f64, M, M>,
) -> SMatrix<f64, N, N> {
    product(&product(k, c), &k.transpose())
}

/// `A B`, each column `Σₖ A[:, k] B[k, j]` summed in ascending `k` from its
/// first product.
#[inline(always)]
fn product<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    let mut out = SMatrix::<f64, R, C>::zeros();
    if K == 0 || R == 0 {
        return out;
    }
    let (av, bv) = (a.as_slice(), b.as_slice());
    let columns = out.as_mut_slice().chunks_exact_mut(R);
    for (col, bj) in columns.zip(bv.chunks_exact(K)) {
        for (o, x) in col.iter_mut().zip(&av[..R]) {
            *o = x * bj[0];
        }
        for (ak, f) in av.chunks_exact(R).zip(bj).skip(1) {
            for (o, x) in col.iter_mut().zip(ak) {
                *o += x * f;
            }
        }
    }
    out
}

/// Check the fields every scheme reads, before anything is changed.
fn check_record<const N: usize, const M: usize>(rec: &StepRecord<N, M>) -> Result<(), AdaptError> {
    finite(&rec.innovation, "innovation")?;
    finite(&rec.residual, "residual")?;
    finite(&rec.gain, "gain")?;
    finite(&rec.measurement_spread, "measurement spread")?;
    Ok(())
}

/// The covariances only Sage–Husa reads.
fn check_covariances<const N: usize, const M: usize>(
    rec: &StepRecord<N, M>,
) -> Result<(), AdaptError> {
    finite(&rec.prior_cov, "prior covariance")?;
    finite(&rec.posterior_cov, "posterior covariance")?;
    finite(&rec.process_noise, "process noise")?;
    Ok(())
}

fn posterior_spread<'a, const N: usize, const M: usize>(
    obs: &Observation<'a, N, M>,
) -> Result<&'a SMatrix<f64, M, M>, AdaptError> {
    let s = obs
        .posterior_spread
        .ok_or(AdaptError::MissingPosteriorSpread)?;
    finite(s, "posterior spread")?;
    Ok(s)
}

macro_rules! adapter_common {
    () => {
        fn noise(&self) -> &Noise<N, M> {
            &self.core.current
        }
        fn steps(&self) -> usize {
            self.core.steps
        }
        fn checked_noise(
            &self,
        ) -> Option<(
            &ukf_core::CheckedCovariance<N>,
            &ukf_core::CheckedCovariance<M>,
        )> {
            self.core.checked.both()
        }
    };
}

/// The paper's covariance matching (section 3(ii), eqs 19–20):
///
/// `C_k = Σ_{i=k−L̄+1}^{k} Eᵢ Eᵢᵀ` (eq 20), `Q_k = K_k C_k K_kᵀ`,
/// `R_k = C_k + Σ Wᵢᶜ (𝒴ᵢ − ŷ)(𝒴ᵢ − ŷ)ᵀ` (eq 19).
///
/// The paper leaves open what `E` is ("pose estimation errors", which need
/// no ground truth only if `E` is a measurement residual) and whether `C_k`
/// is a sum or a mean. Both are options here: [`MatchSignal`] (default the
/// posterior residual) and [`Normalisation`] (default the mean; the sum as
/// printed makes `C` L̄ = 100 times too large). With the residual, `R`
/// carries a known bias: `E[εεᵀ] = R − H P⁺ Hᵀ`, so eq 19 with the *prior*
/// spread `H P⁻ Hᵀ` returns `R + H (P⁻ − P⁺) Hᵀ`; and `Q = K C Kᵀ` is then
/// `K (R − H P⁺ Hᵀ) Kᵀ`, not `Q`. `docs/reproduction.md` (R6–R8) records the
/// choice and the measured bias.
///
/// # Example
///
/// ```
/// use nalgebra::SMatrix;
/// use ukf_adaptive::{AdaptOptions, CovarianceMatching, MatchSignal, Normalisation};
/// let m = CovarianceMatching::<6, 3, 100>::new(100, SMatrix::identity() * 1e-4, SMatrix::identity() * 1e-2, AdaptOptions::default())
///     .unwrap()
///     .with_signal(MatchSignal::Innovation)
///     .with_normalisation(Normalisation::Sum);
/// assert_eq!(m.signal(), MatchSignal::Innovation);
/// ```
#[derive(Clone, Debug)]
pub struct CovarianceMatching<const N: usize, const M: usize, const CAP: usize> {
    core: Core<N, M>,
    window: Window<M, CAP>,
    signal: MatchSignal,
    normalisation: Normalisation,
}

impl<const N: usize, const M: usize, const CAP: usize> CovarianceMatching<N, M, CAP> {
    /// A window of `len` (the paper: 100) from nominal `q`, `r`.
    ///
    /// # Errors
    ///
    /// A zero or too-long window, invalid options, invalid nominal noise.
    pub fn new(
        len: usize,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: AdaptOptions,
    ) -> Result<Self, AdaptError> {
        let window = Window::new(len)?;
        Ok(Self {
            core: Core::new(q, r, options, len)?,
            window,
            signal: MatchSignal::default(),
            normalisation: Normalisation::default(),
        })
    }

    /// Choose the signal `E` of eq 20.
    pub fn with_signal(mut self, signal: MatchSignal) -> Self {
        self.signal = signal;
        self
    }

    /// Choose sum or mean for eq 20.
    pub fn with_normalisation(mut self, n: Normalisation) -> Self {
        self.normalisation = n;
        self
    }

    /// The signal in use.
    pub fn signal(&self) -> MatchSignal {
        self.signal
    }

    /// The normalisation in use.
    pub fn normalisation(&self) -> Normalisation {
        self.normalisation
    }
}

impl<const N: usize, const M: usize, const CAP: usize> NoiseAdapter<N, M>
    for CovarianceMatching<N, M, CAP>
{
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError> {
        let rec = obs.record;
        check_record(rec)?;
        if !rec.measured {
            return Ok(&self.core.current);
        }
        let e = match self.signal {
            MatchSignal::Innovation => rec.innovation,
            MatchSignal::Residual => rec.residual,
        };
        self.window.push(&e);
        let c = match self.normalisation {
            Normalisation::Sum => self.window.sum(),
            Normalisation::Mean => self.window.mean(),
        };
        // Only what the target adapts is formed (the default adapts `R`).
        let q = self.core.adapts_q().then(|| sandwich(&rec.gain, &c));
        let r = self.core.adapts_r().then(|| c + rec.measurement_spread);
        Ok(self.core.finish(q.as_ref(), r.as_ref()))
    }
    adapter_common!();
    fn name(&self) -> &'static str {
        "paper-cm"
    }
}

/// Innovation-based covariance matching (Mohamed & Schwarz 1999):
/// `C_ν = (1/L) Σ νᵢ νᵢᵀ`, `R = C_ν − (P_yy − R)` (the sigma-point spread
/// `Σ Wᶜ(𝒴 − ŷ)(𝒴 − ŷ)ᵀ` subtracted), `Q = K C_ν Kᵀ`.
///
/// Unbiased for `R` when the filter is consistent; `Q = K C_ν Kᵀ` equals the
/// true `Q` in steady state for random-walk states (`F = I`).
///
/// # Example
///
/// ```
/// use nalgebra::SMatrix;
/// use ukf_adaptive::{AdaptOptions, InnovationMatching};
/// assert!(InnovationMatching::<2, 1, 10>::new(0, SMatrix::identity(), SMatrix::identity(), AdaptOptions::default()).is_err());
/// ```
#[derive(Clone, Debug)]
pub struct InnovationMatching<const N: usize, const M: usize, const CAP: usize> {
    core: Core<N, M>,
    window: Window<M, CAP>,
}

impl<const N: usize, const M: usize, const CAP: usize> InnovationMatching<N, M, CAP> {
    /// A window of `len` innovations.
    ///
    /// # Errors
    ///
    /// A zero or too-long window, invalid options, invalid nominal noise.
    pub fn new(
        len: usize,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: AdaptOptions,
    ) -> Result<Self, AdaptError> {
        let window = Window::new(len)?;
        Ok(Self {
            core: Core::new(q, r, options, len)?,
            window,
        })
    }
}

impl<const N: usize, const M: usize, const CAP: usize> NoiseAdapter<N, M>
    for InnovationMatching<N, M, CAP>
{
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError> {
        let rec = obs.record;
        check_record(rec)?;
        if !rec.measured {
            return Ok(&self.core.current);
        }
        self.window.push(&rec.innovation);
        let c = self.window.mean();
        let r = self.core.adapts_r().then(|| c - rec.measurement_spread);
        let q = self.core.adapts_q().then(|| sandwich(&rec.gain, &c));
        Ok(self.core.finish(q.as_ref(), r.as_ref()))
    }
    adapter_common!();
    fn name(&self) -> &'static str {
        "innovation-cm"
    }
}

/// Residual-based covariance matching (Mohamed & Schwarz 1999):
/// `C_ε = (1/L) Σ εᵢ εᵢᵀ`, `R = C_ε + H P⁺ Hᵀ` (by sigma points: pass
/// [`Observation::with_posterior_spread`]), `Q = (1/L) Σ Δxᵢ Δxᵢᵀ` with the
/// state corrections `Δx = K ν`.
///
/// # Example
///
/// ```
/// use nalgebra::SMatrix;
/// use ukf_adaptive::{AdaptOptions, NoiseAdapter, ResidualMatching};
/// let m = ResidualMatching::<2, 1, 10>::new(10, SMatrix::identity(), SMatrix::identity(), AdaptOptions::default()).unwrap();
/// assert!(m.needs_posterior_spread());
/// ```
#[derive(Clone, Debug)]
pub struct ResidualMatching<const N: usize, const M: usize, const CAP: usize> {
    core: Core<N, M>,
    residuals: Window<M, CAP>,
    corrections: Window<N, CAP>,
}

impl<const N: usize, const M: usize, const CAP: usize> ResidualMatching<N, M, CAP> {
    /// A window of `len` residuals and corrections.
    ///
    /// # Errors
    ///
    /// A zero or too-long window, invalid options, invalid nominal noise.
    pub fn new(
        len: usize,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: AdaptOptions,
    ) -> Result<Self, AdaptError> {
        let residuals = Window::new(len)?;
        let corrections = Window::new(len)?;
        Ok(Self {
            core: Core::new(q, r, options, len)?,
            residuals,
            corrections,
        })
    }
}

impl<const N: usize, const M: usize, const CAP: usize> NoiseAdapter<N, M>
    for ResidualMatching<N, M, CAP>
{
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError> {
        let rec = obs.record;
        check_record(rec)?;
        let hph = posterior_spread(obs)?;
        if !rec.measured {
            return Ok(&self.core.current);
        }
        let dx = rec.gain * rec.innovation;
        finite(&dx, "state correction")?;
        self.residuals.push(&rec.residual);
        self.corrections.push(&dx);
        let r = self.residuals.mean() + hph;
        let q = self.corrections.mean();
        Ok(self.core.finish(Some(&q), Some(&r)))
    }
    adapter_common!();
    fn name(&self) -> &'static str {
        "residual-cm"
    }
    fn needs_posterior_spread(&self) -> bool {
        true
    }
}

/// Forgetting-factor adaptation (Akhlaghi, Zhou & Huang 2017):
/// `R_k = α R_{k−1} + (1−α)(ε εᵀ + H P⁺ Hᵀ)`,
/// `Q_k = α Q_{k−1} + (1−α) K d dᵀ Kᵀ` with the innovation `d`.
/// Needs the posterior spread. `α ∈ (0, 1)`; `1/(1−α)` plays the window.
///
/// # Example
///
/// ```
/// use nalgebra::SMatrix;
/// use ukf_adaptive::{AdaptError, AdaptOptions, ForgettingFactor};
/// let e = ForgettingFactor::<2, 1>::new(1.0, SMatrix::identity(), SMatrix::identity(), AdaptOptions::default());
/// assert!(matches!(e, Err(AdaptError::FactorOutOfRange { .. })));
/// ```
#[derive(Clone, Debug)]
pub struct ForgettingFactor<const N: usize, const M: usize> {
    core: Core<N, M>,
    alpha: f64,
}

impl<const N: usize, const M: usize> ForgettingFactor<N, M> {
    /// The forgetting factor α scenario runners use when none is given.
    pub const DEFAULT_FACTOR: f64 = 0.99;

    /// Forgetting factor `alpha` (e.g. 0.99).
    ///
    /// # Errors
    ///
    /// `alpha` outside (0, 1), invalid options or nominal noise.
    pub fn new(
        alpha: f64,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: AdaptOptions,
    ) -> Result<Self, AdaptError> {
        if !(alpha > 0.0 && alpha < 1.0) {
            return Err(AdaptError::FactorOutOfRange {
                name: "alpha",
                value: alpha,
            });
        }
        Ok(Self {
            core: Core::new(q, r, options, RECURSIVE_WARMUP)?,
            alpha,
        })
    }
}

impl<const N: usize, const M: usize> NoiseAdapter<N, M> for ForgettingFactor<N, M> {
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError> {
        let rec = obs.record;
        check_record(rec)?;
        let hph = posterior_spread(obs)?;
        if !rec.measured {
            return Ok(&self.core.current);
        }
        let a = self.alpha;
        let eps = rec.residual;
        let dx = rec.gain * rec.innovation;
        let r = self.core.current.r * a + (eps * eps.transpose() + hph) * (1.0 - a);
        let q = self.core.current.q * a + (dx * dx.transpose()) * (1.0 - a);
        Ok(self.core.finish(Some(&q), Some(&r)))
    }
    adapter_common!();
    fn name(&self) -> &'static str {
        "forgetting"
    }
    fn needs_posterior_spread(&self) -> bool {
        true
    }
}

/// Sage–Husa adaptation with a fading factor `b ∈ (0, 1)`:
/// `d_k = (1 − b)/(1 − b^{k+1})`,
/// `R_k = (1 − d_k) R_{k−1} + d_k (ν νᵀ − Σ Wᶜ(𝒴 − ŷ)(𝒴 − ŷ)ᵀ)`,
/// `Q_k = (1 − d_k) Q_{k−1} + d_k (K ν νᵀ Kᵀ + P⁺ − (P⁻ − Q_{k−1}))`,
/// where `P⁻ − Q_{k−1}` is the sigma-point image of the previous posterior
/// (`F P⁺ Fᵀ` of the linear form). The raw recursion is known to lose
/// definiteness; the PSD guard clips it.
///
/// # Example
///
/// ```
/// use nalgebra::SMatrix;
/// use ukf_adaptive::{AdaptOptions, SageHusa};
/// assert!(SageHusa::<2, 1>::new(0.98, SMatrix::identity(), SMatrix::identity(), AdaptOptions::default()).is_ok());
/// ```
#[derive(Clone, Debug)]
pub struct SageHusa<const N: usize, const M: usize> {
    core: Core<N, M>,
    b: f64,
    b_pow: f64,
}

impl<const N: usize, const M: usize> SageHusa<N, M> {
    /// The fading factor b scenario runners use when none is given.
    pub const DEFAULT_FACTOR: f64 = 0.99;

    /// Fading factor `b` (e.g. 0.98).
    ///
    /// # Errors
    ///
    /// `b` outside (0, 1), invalid options or nominal noise.
    pub fn new(
        b: f64,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: AdaptOptions,
    ) -> Result<Self, AdaptError> {
        if !(b > 0.0 && b < 1.0) {
            return Err(AdaptError::FactorOutOfRange {
                name: "b",
                value: b,
            });
        }
        Ok(Self {
            core: Core::new(q, r, options, RECURSIVE_WARMUP)?,
            b,
            b_pow: 1.0,
        })
    }
}

impl<const N: usize, const M: usize> NoiseAdapter<N, M> for SageHusa<N, M> {
    fn observe(&mut self, obs: &Observation<'_, N, M>) -> Result<&Noise<N, M>, AdaptError> {
        let rec = obs.record;
        check_record(rec)?;
        check_covariances(rec)?;
        if !rec.measured {
            return Ok(&self.core.current);
        }
        self.b_pow *= self.b;
        let d = (1.0 - self.b) / (1.0 - self.b_pow);
        let nu: SVector<f64, M> = rec.innovation;
        let r =
            self.core.current.r * (1.0 - d) + (nu * nu.transpose() - rec.measurement_spread) * d;
        let kn = rec.gain * nu;
        let propagated = rec.prior_cov - rec.process_noise;
        let q = self.core.current.q * (1.0 - d)
            + (kn * kn.transpose() + rec.posterior_cov - propagated) * d;
        Ok(self.core.finish(Some(&q), Some(&r)))
    }
    adapter_common!();
    fn name(&self) -> &'static str {
        "sage-husa"
    }
}

#[cfg(test)]
mod tests {
    use super::sandwich;
    use nalgebra::SMatrix;
    use proptest::prelude::*;

    fn matrix<const R: usize, const C: usize>() -> impl Strategy<Value = SMatrix<f64, R, C>> {
        prop::collection::vec(
            prop_oneof![8 => -1e3..1e3_f64, 1 => Just(0.0), 1 => Just(-0.0)],
            R * C,
        )
        .prop_map(|v| SMatrix::from_column_slice(&v))
    }

    /// The bits of nalgebra's `K * C * K.transpose()`, entry by entry, at
    /// the shapes the project runs (a symmetric `C` as the schemes pass it,
    /// and a general one).
    fn same_bits<const N: usize, const M: usize>(k: &SMatrix<f64, N, M>, c: &SMatrix<f64, M, M>) {
        let want = k * c * k.transpose();
        let got = sandwich(k, c);
        for (g, w) in got.iter().zip(want.iter()) {
            assert_eq!(g.to_bits(), w.to_bits(), "{got} against {want}");
        }
    }

    proptest! {
        #[test]
        fn sandwich_has_nalgebras_bits(
            k66 in matrix::<6, 6>(), c66 in matrix::<6, 6>(),
            k63 in matrix::<6, 3>(), c33 in matrix::<3, 3>(),
            k21 in matrix::<2, 1>(), c11 in matrix::<1, 1>(),
        ) {
            same_bits(&k66, &c66);
            same_bits(&k66, &(c66 * c66.transpose()));
            same_bits(&k63, &c33);
            same_bits(&k21, &c11);
        }
    }
}
