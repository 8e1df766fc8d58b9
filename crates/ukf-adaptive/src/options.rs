//! Options shared by every scheme.

use nalgebra::SMatrix;
use ukf_core::{CheckedCovariance, Quantity};

use crate::adapter::Noise;
use crate::error::AdaptError;
use crate::guard::{Bounds, Guarded, PsdGuard, guard_checked};

/// Which covariances a scheme adapts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AdaptTarget {
    /// Only `Q`; `R` stays nominal.
    Q,
    /// Only `R`; `Q` stays nominal. The default: adapting both from lag-0
    /// statistics drifts (`tests/convergence.rs`), and the paper's AUKF with
    /// both diverges on the paper's own scenarios (R18 in
    /// `docs/reproduction.md`).
    #[default]
    R,
    /// Both (the paper's AUKF as printed).
    Both,
}

/// Which part of `Q` is adapted; the rest keeps its nominal value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum QStructure {
    /// The whole matrix.
    #[default]
    Full,
    /// The diagonal only (off-diagonal entries zero).
    Diagonal,
    /// The square block `[start, start + len)` (e.g. the slip states 3..6 of
    /// the paper); cross terms with the rest are zero, the rest is nominal.
    Block {
        /// First state index of the block.
        start: usize,
        /// Block size.
        len: usize,
    },
    /// The diagonal entries of the block only.
    DiagonalBlock {
        /// First state index of the block.
        start: usize,
        /// Block size.
        len: usize,
    },
}

/// Which signal feeds the windowed covariance `C_k` of the paper's eq 20.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum MatchSignal {
    /// The prior innovation `ν = z ⊖ ŷ⁻`.
    Innovation,
    /// The posterior residual `ε = z ⊖ h(x⁺)` — the "pose estimation error"
    /// E that the paper can compute without ground truth. Default.
    #[default]
    Residual,
}

/// How eq 20's `C_k` is normalised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Normalisation {
    /// `C = Σ EᵢEᵢᵀ` as printed (L̄ times too large for a covariance).
    Sum,
    /// `C = (1/L) Σ EᵢEᵢᵀ` over the samples held. Default.
    #[default]
    Mean,
}

/// Options every scheme shares.
///
/// # Example
///
/// ```
/// use ukf_adaptive::{AdaptOptions, AdaptTarget, QStructure};
/// let o = AdaptOptions { target: AdaptTarget::Q, q_structure: QStructure::Block { start: 3, len: 3 }, ..AdaptOptions::default() };
/// assert!(o.validate(6).is_ok());
/// assert!(o.validate(5).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AdaptOptions {
    /// Which covariances to adapt (default [`AdaptTarget::R`]).
    pub target: AdaptTarget,
    /// Which part of `Q` to adapt (default all of it).
    pub q_structure: QStructure,
    /// Steps observed before the first adapted value is used (the nominal
    /// noise is returned until then). `None`: the window length for windowed
    /// schemes, 10 for recursive ones.
    pub warmup: Option<usize>,
    /// Eigenvalue bounds of the adapted `Q` (default `[1e-9, 1e6]`; the floor
    /// keeps the directions `K C Kᵀ` cannot see alive).
    pub q_bounds: Bounds,
    /// Eigenvalue bounds of the adapted `R` (default `[1e-9, 1e6]`; the floor
    /// must be > 0 so `R` stays SPD).
    pub r_bounds: Bounds,
    /// How the bounds are enforced (default [`PsdGuard::Lift`]).
    pub guard: PsdGuard,
}

impl Default for AdaptOptions {
    fn default() -> Self {
        Self {
            target: AdaptTarget::default(),
            q_structure: QStructure::default(),
            warmup: None,
            q_bounds: Bounds {
                floor: 1e-9,
                ceiling: 1e6,
            },
            r_bounds: Bounds {
                floor: 1e-9,
                ceiling: 1e6,
            },
            guard: PsdGuard::Lift,
        }
    }
}

impl AdaptOptions {
    /// Check the options for a state of dimension `n`.
    ///
    /// # Errors
    ///
    /// Invalid bounds, floors above ceilings, a Q block outside the state.
    pub fn validate(&self, n: usize) -> Result<(), AdaptError> {
        self.q_bounds.validate("Q", false)?;
        self.r_bounds.validate("R", true)?;
        match self.q_structure {
            QStructure::Block { start, len } | QStructure::DiagonalBlock { start, len } => {
                if len == 0 || start + len > n {
                    return Err(AdaptError::InvalidBlock { start, len, dim: n });
                }
            }
            QStructure::Full | QStructure::Diagonal => {}
        }
        Ok(())
    }
}

/// State every scheme shares: options, nominal and current noise, counters.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Core<const N: usize, const M: usize> {
    pub options: AdaptOptions,
    pub nominal: Noise<N, M>,
    pub current: Noise<N, M>,
    /// The proofs of `current` where there are any: the guard's lift, or
    /// the nominal matrices when `current` holds them.
    pub checked: Proofs<N, M>,
    /// The nominal matrices' proofs (none for a nominal matrix that is not
    /// exactly symmetric, which a filter would store symmetrized).
    nominal_checked: Proofs<N, M>,
    pub steps: usize,
    pub warmup: usize,
}

/// Proofs of a [`Noise`] pair, each present or not.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Proofs<const N: usize, const M: usize> {
    pub q: Option<CheckedCovariance<N>>,
    pub r: Option<CheckedCovariance<M>>,
}

impl<const N: usize, const M: usize> Proofs<N, M> {
    /// Both proofs, if both are present.
    pub(crate) fn both(&self) -> Option<(&CheckedCovariance<N>, &CheckedCovariance<M>)> {
        Some((self.q.as_ref()?, self.r.as_ref()?))
    }
}

/// The proof of `a` if it passes the filters' test and is stored as it is.
fn proof_of<const D: usize>(
    a: &SMatrix<f64, D, D>,
    what: Quantity,
) -> Option<CheckedCovariance<D>> {
    CheckedCovariance::new(a, what)
        .ok()
        .filter(|c| c.matrix() == a)
}

/// A guarded matrix and its proof, if the lift gave one.
fn split<const D: usize>(g: Guarded<D>) -> (SMatrix<f64, D, D>, Option<CheckedCovariance<D>>) {
    match g {
        Guarded::Lifted(c) => (*c.matrix(), Some(c)),
        Guarded::Clipped(m) => (m, None),
    }
}

/// [`split`] written over `m` and `proof` (no tuple moved through).
fn store<const D: usize>(
    g: Guarded<D>,
    m: &mut SMatrix<f64, D, D>,
    proof: &mut Option<CheckedCovariance<D>>,
) {
    match g {
        Guarded::Lifted(c) => {
            *m = *c.matrix();
            *proof = Some(c);
        }
        Guarded::Clipped(c) => {
            *m = c;
            *proof = None;
        }
    }
}

impl<const N: usize, const M: usize> Core<N, M> {
    pub(crate) fn new(
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: AdaptOptions,
        default_warmup: usize,
    ) -> Result<Self, AdaptError> {
        options.validate(N)?;
        check_cov(&q, "nominal Q", false)?;
        check_cov(&r, "nominal R", true)?;
        let nominal = Noise { q, r };
        let nominal_checked = Proofs {
            q: proof_of(&q, Quantity::ProcessNoise),
            r: proof_of(&r, Quantity::MeasurementNoise),
        };
        Ok(Self {
            options,
            nominal,
            current: nominal,
            checked: nominal_checked,
            nominal_checked,
            steps: 0,
            warmup: options.warmup.unwrap_or(default_warmup),
        })
    }

    pub(crate) fn adapts_q(&self) -> bool {
        matches!(self.options.target, AdaptTarget::Q | AdaptTarget::Both)
    }

    pub(crate) fn adapts_r(&self) -> bool {
        matches!(self.options.target, AdaptTarget::R | AdaptTarget::Both)
    }

    /// Apply structure, target and guard to candidate noise and store it.
    /// Until the warm-up is over the nominal noise is kept.
    pub(crate) fn finish(
        &mut self,
        q: Option<&SMatrix<f64, N, N>>,
        r: Option<&SMatrix<f64, M, M>>,
    ) -> &Noise<N, M> {
        self.steps += 1;
        if self.steps < self.warmup {
            self.current = self.nominal;
            self.checked = self.nominal_checked;
            return &self.current;
        }
        if let (true, Some(q)) = (self.adapts_q(), q) {
            (self.current.q, self.checked.q) = self.structured_q(q);
        }
        if let (true, Some(r)) = (self.adapts_r(), r) {
            let guarded = guard_checked(r, self.options.r_bounds, self.options.guard);
            store(guarded, &mut self.current.r, &mut self.checked.r);
        }
        &self.current
    }

    /// The candidate restricted to the configured structure, with the bounds
    /// enforced on the adapted part only (the nominal part is kept exactly),
    /// and its proof when the guard's lift gave one (the full structure).
    pub(crate) fn structured_q(
        &self,
        q: &SMatrix<f64, N, N>,
    ) -> (SMatrix<f64, N, N>, Option<CheckedCovariance<N>>) {
        let b = self.options.q_bounds;
        let clamp = |v: f64| {
            if v.is_finite() {
                v.clamp(b.floor, b.ceiling)
            } else {
                b.ceiling
            }
        };
        match self.options.q_structure {
            QStructure::Full => split(guard_checked(q, b, self.options.guard)),
            // A diagonal matrix's eigenvalues are its entries: clamp them.
            QStructure::Diagonal => (SMatrix::from_diagonal(&q.diagonal().map(clamp)), None),
            QStructure::Block { start, len } => {
                let inside = |i: usize| i >= start && i < start + len;
                // Guard blockdiag(Q_block, c I): a matrix function of a block
                // diagonal matrix is block diagonal, so the block's guarded
                // value does not depend on the filler c (inside the bounds).
                let filler = clamp(1.0);
                let mut embedded = SMatrix::<f64, N, N>::zeros();
                for i in 0..N {
                    for j in 0..N {
                        if inside(i) && inside(j) {
                            embedded[(i, j)] = q[(i, j)];
                        }
                    }
                    if !inside(i) {
                        embedded[(i, i)] = filler;
                    }
                }
                let guarded = crate::guard::guard_psd(&embedded, b, self.options.guard);
                let mut out = self.nominal.q;
                for i in 0..N {
                    for j in 0..N {
                        if inside(i) && inside(j) {
                            out[(i, j)] = guarded[(i, j)];
                        } else if inside(i) || inside(j) {
                            out[(i, j)] = 0.0;
                        }
                    }
                }
                (out, None)
            }
            QStructure::DiagonalBlock { start, len } => {
                let mut out = self.nominal.q;
                for i in start..start + len {
                    for j in 0..N {
                        out[(i, j)] = 0.0;
                        out[(j, i)] = 0.0;
                    }
                    out[(i, i)] = clamp(q[(i, i)]);
                }
                (out, None)
            }
        }
    }
}

fn check_cov<const D: usize>(
    a: &SMatrix<f64, D, D>,
    what: &'static str,
    definite: bool,
) -> Result<(), AdaptError> {
    if !ukf_core::all_finite(a.as_slice()) {
        return Err(AdaptError::NonFinite(what));
    }
    if ukf_core::asymmetry(a) > 1e-9 {
        return Err(AdaptError::InvalidCovariance(what));
    }
    let (vals, _) = ukf_core::symmetric_eigen(a);
    let scale = vals.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    let min = vals.iter().fold(f64::INFINITY, |m, &v| m.min(v));
    if (definite && min <= 0.0) || min < -1e-12 * scale {
        return Err(AdaptError::InvalidCovariance(what));
    }
    Ok(())
}
