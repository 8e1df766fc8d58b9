//! Cholesky factorisation with an explicit failure policy, rank-1 updates and
//! the nearest-SPD projection.

use nalgebra::{SMatrix, SVector};

use crate::error::{Quantity, UkfError};
use crate::math;

/// What to do when a covariance that must be factorised is not positive
/// definite (the most common way FilterPy, mherb/kalman and robot_localization
/// end a run: an exception, a NaN, or a silently corrupted filter).
///
/// Whatever the policy, a filter step either succeeds with finite values or
/// returns an error and leaves the filter unchanged. A repair, when one
/// happens, is reported in the step record ([`Repair`]).
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_core::{cholesky, CholeskyPolicy, Quantity, Repair};
/// let not_pd = Matrix2::new(1.0, 2.0, 2.0, 1.0); // eigenvalues 3 and -1
/// assert!(cholesky(&not_pd, CholeskyPolicy::Fail, Quantity::StateCovariance).is_err());
/// let f = cholesky(&not_pd, CholeskyPolicy::NEAREST_SPD, Quantity::StateCovariance).unwrap();
/// assert_eq!(f.repair, Repair::NearestSpd);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum CholeskyPolicy {
    /// Return [`UkfError::NotPositiveDefinite`] naming the matrix; the filter
    /// is left unchanged. The default: nothing is altered behind your back.
    #[default]
    Fail,
    /// Symmetrize `A ← (A + Aᵀ)/2`, then retry the factorisation of
    /// `A + εI` with `ε = initial · s`, `s = max(mean |Aᵢᵢ|, f64::MIN_POSITIVE)`,
    /// multiplying ε by `growth` after each failure, at most `max_tries` times.
    /// Fails like [`Fail`](Self::Fail) if every try fails. Cheap; biases the
    /// covariance upward by the final ε.
    Jitter {
        /// First jitter relative to the mean diagonal (e.g. `1e-10`).
        initial: f64,
        /// Growth factor per try (> 1, e.g. 10).
        growth: f64,
        /// Maximum number of tries (≥ 1).
        max_tries: u32,
    },
    /// Project onto the nearest symmetric positive definite matrix in the
    /// Frobenius norm (Higham 1988): symmetrize, eigen-decompose and clip the
    /// eigenvalues to `min_ratio · max(λ_max, f64::MIN_POSITIVE)`.
    /// The smallest change that restores definiteness; costs an eigen
    /// decomposition.
    ///
    /// # References
    ///
    /// N. J. Higham, "Computing a nearest symmetric positive semidefinite
    /// matrix", *Linear Algebra Appl.* 103 (1988) 103–118.
    NearestSpd {
        /// Eigenvalue floor relative to the largest eigenvalue (e.g. `1e-12`).
        min_ratio: f64,
    },
}

impl CholeskyPolicy {
    /// A jitter policy with sensible defaults: `1e-10`, ×10, 12 tries.
    pub const JITTER: CholeskyPolicy = CholeskyPolicy::Jitter {
        initial: 1e-10,
        growth: 10.0,
        max_tries: 12,
    };
    /// Nearest SPD with an eigenvalue floor of `1e-12 · λ_max`.
    pub const NEAREST_SPD: CholeskyPolicy = CholeskyPolicy::NearestSpd { min_ratio: 1e-12 };

    /// Check the policy's own parameters.
    ///
    /// # Errors
    ///
    /// [`UkfError::InvalidOption`] for non-finite or non-positive jitter,
    /// growth ≤ 1, zero tries, or a floor outside `(0, 1)`.
    pub fn validate(&self) -> Result<(), UkfError> {
        match *self {
            CholeskyPolicy::Fail => Ok(()),
            CholeskyPolicy::Jitter {
                initial,
                growth,
                max_tries,
            } => {
                if !(initial.is_finite() && initial > 0.0) {
                    return Err(UkfError::InvalidOption {
                        reason: "jitter `initial` must be finite and > 0",
                    });
                }
                if !(growth.is_finite() && growth > 1.0) {
                    return Err(UkfError::InvalidOption {
                        reason: "jitter `growth` must be finite and > 1",
                    });
                }
                if max_tries == 0 {
                    return Err(UkfError::InvalidOption {
                        reason: "jitter `max_tries` must be >= 1",
                    });
                }
                Ok(())
            }
            CholeskyPolicy::NearestSpd { min_ratio } => {
                if !(min_ratio.is_finite() && min_ratio > 0.0 && min_ratio < 1.0) {
                    return Err(UkfError::InvalidOption {
                        reason: "nearest-SPD `min_ratio` must be in (0, 1)",
                    });
                }
                Ok(())
            }
        }
    }
}

/// The order of the arithmetic in the plain Cholesky factor the static
/// filters take of `P`, `P⁻` and `P_yy` (the matrix square root of eq 13
/// and the gain's solve, eq 18). Both give the same factor up to rounding
/// and make the same test of definiteness (every pivot strictly positive
/// and finite) on pivots that agree to rounding, except that the pipelined
/// order can also refuse a matrix with a subnormal pivot (below
/// `f64::MIN_POSITIVE`), whose reciprocal can overflow; they differ in the
/// last bits, so a filter run with one does not print the other's digits.
/// The square-root filter (QR and rank-one updates), the smoother and the
/// dynamic (faer) filter do not read it.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix3;
/// use ukf_core::{cholesky_ordered, FactorOrder};
/// let a = Matrix3::new(4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0);
/// let seq = cholesky_ordered(&a, FactorOrder::Sequential).unwrap();
/// let pip = cholesky_ordered(&a, FactorOrder::Pipelined).unwrap();
/// assert!((seq - pip).abs().max() < 1e-15);
/// ```
///
/// # References
///
/// G. H. Golub, C. F. Van Loan, *Matrix Computations*, 4th ed. (2013),
/// §4.2 (the gaxpy Cholesky and the `LDLᵀ` form whose pivots the pipelined
/// order runs on).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum FactorOrder {
    /// Left-looking by columns, each pivot's square root taken before the
    /// next column: `Lⱼ ← (aⱼ − Σₖ Lⱼₖ Lₖ) / √(pivot)`. The default
    /// until issue 27's twelfth stop, and the order of every result
    /// committed before it.
    Sequential,
    /// The unscaled columns and pivots first (`LDLᵀ`'s), the square roots
    /// and the scaling last. About the same instructions, but the chain
    /// from one pivot to the next is a division, two multiplies and a
    /// subtraction instead of a square root, a division, two multiplies
    /// and a subtraction: the paper-setting predict+update about 5 %
    /// faster (best of 16 interleaved rounds on this repository's machine,
    /// `docs/performance.md`), in different last bits, for about 100 more
    /// instructions a step. The default, and the order of every committed
    /// result.
    #[default]
    Pipelined,
}

/// Which repair a factorisation needed.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Repair {
    /// The matrix factorised as given.
    #[default]
    None,
    /// [`CholeskyPolicy::Jitter`] added `added · I`.
    Jitter {
        /// The absolute jitter that was added to the diagonal.
        added: f64,
    },
    /// [`CholeskyPolicy::NearestSpd`] replaced the matrix by its projection.
    NearestSpd,
}

impl Repair {
    /// Whether any repair happened.
    pub fn happened(&self) -> bool {
        !matches!(self, Repair::None)
    }

    /// Combine two repairs (keeps the more invasive one).
    pub(crate) fn or(self, other: Repair) -> Repair {
        match (self, other) {
            (Repair::None, o) => o,
            (s, Repair::None) => s,
            (Repair::NearestSpd, _) | (_, Repair::NearestSpd) => Repair::NearestSpd,
            (Repair::Jitter { added: a }, Repair::Jitter { added: b }) => Repair::Jitter {
                added: if a > b { a } else { b },
            },
        }
    }
}

/// A successful factorisation `A' = L Lᵀ`, where `A'` is the (possibly
/// repaired) matrix that was factorised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Factor<const D: usize> {
    /// Lower-triangular factor.
    pub l: SMatrix<f64, D, D>,
    /// The matrix actually factorised (equal to the input unless repaired).
    pub matrix: SMatrix<f64, D, D>,
    /// Which repair, if any, was applied.
    pub repair: Repair,
}

impl<const D: usize> Factor<D> {
    /// Solve `A' X = B` for `X` by forward/back substitution.
    pub fn solve<const C: usize>(&self, b: &SMatrix<f64, D, C>) -> SMatrix<f64, D, C> {
        llt_solve(&self.l, b)
    }

    /// `ln det A' = 2 Σ ln Lᵢᵢ`.
    pub fn ln_det(&self) -> f64 {
        llt_ln_det(&self.l)
    }
}

/// Plain lower Cholesky of a symmetric matrix, `None` unless every pivot is
/// strictly positive and finite. Reads only the lower triangle. Left-looking
/// by columns on the column-major storage, so every inner loop is a
/// contiguous axpy.
#[inline]
fn plain_cholesky<const D: usize>(a: &SMatrix<f64, D, D>) -> Option<SMatrix<f64, D, D>> {
    let mut l = SMatrix::zeros();
    plain_cholesky_into(a, &mut l).then_some(l)
}

/// [`plain_cholesky`] written over `l` (whatever it held); `false` (with
/// `l` partly written) unless every pivot is strictly positive and finite.
/// Each column of `a`'s lower triangle is read once into `l`, so nothing
/// copies the whole matrix.
#[inline]
fn plain_cholesky_into<const D: usize>(a: &SMatrix<f64, D, D>, l: &mut SMatrix<f64, D, D>) -> bool {
    columns_into::<D, false>(a, l)
}

/// [`plain_cholesky_into`] in the [`FactorOrder::Pipelined`] order: the
/// unscaled columns `cₖ = Lₖₖ Lₖ` against the pivots `dₖ = Lₖₖ²`
/// (`cⱼ ← aⱼ − Σₖ (cₖⱼ / dₖ) cₖ`, `1/dₖ` formed once), then every column
/// scaled by `1/√dⱼ`. Each pivot waits for a division and two multiplies
/// and a subtraction of the one before, not for its square root too.
#[inline]
fn pipelined_cholesky_into<const D: usize>(
    a: &SMatrix<f64, D, D>,
    l: &mut SMatrix<f64, D, D>,
) -> bool {
    columns_into::<D, true>(a, l)
}

/// The left-looking column loop of both orders: `PIPELINED` keeps the
/// columns unscaled (multipliers `cₖⱼ/dₖ`) and roots them at the end;
/// otherwise each column is rooted and scaled as soon as its pivot is
/// known. `false` (with `l` partly written) at the first pivot that is not
/// strictly positive and finite.
#[inline(always)]
fn columns_into<const D: usize, const PIPELINED: bool>(
    a: &SMatrix<f64, D, D>,
    l: &mut SMatrix<f64, D, D>,
) -> bool {
    let s = l.as_mut_slice();
    if !pivots_into::<D, PIPELINED>(a.as_slice(), s) {
        return false;
    }
    if PIPELINED {
        for j in 0..D {
            root_and_scale(&mut s[j * D + j..(j + 1) * D]);
        }
    }
    for j in 1..D {
        for x in &mut s[j * D..j * D + j] {
            *x = 0.0;
        }
    }
    true
}

/// The column loop of [`columns_into`] alone: every column of `a`'s lower
/// triangle eliminated into `s` (rooted and scaled unless `PIPELINED`),
/// `false` at the first pivot that is not strictly positive and finite.
/// In the `PIPELINED` order no square root is taken, so the verdict of
/// [`is_positive_definite`] costs the divisions alone.
#[inline(always)]
fn pivots_into<const D: usize, const PIPELINED: bool>(a: &[f64], s: &mut [f64]) -> bool {
    let mut inv_d = [0.0_f64; D];
    // The first columns by constant index, so that every loop inside
    // `column` has a trip count known at compile time and unrolls. LLVM
    // had folded the old pivot test `0 < d < ∞` into an integer
    // classification of the bits (about 17 instructions a pivot) and,
    // costing that as one operation, unrolled the column loop; with the
    // test as one comparison of the bits it kept the loop, whose
    // run-time trip counts cost more than the test saved
    // (`docs/performance.md`).
    macro_rules! by_constant_index {
        ($($j:literal)*) => {
            $(
                if $j < D && !column::<D, PIPELINED>($j, a, s, &mut inv_d) {
                    return false;
                }
            )*
        };
    }
    by_constant_index!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
    for j in 16..D {
        if !column::<D, PIPELINED>(j, a, s, &mut inv_d) {
            return false;
        }
    }
    true
}

/// Column `j` of [`columns_into`]: `cⱼ ← aⱼ − Σₖ fₖ cₖ` below the
/// diagonal, then its pivot tested and (unless `PIPELINED`) rooted and
/// scaled; `false` if the pivot is not strictly positive and finite.
#[inline(always)]
fn column<const D: usize, const PIPELINED: bool>(
    j: usize,
    a: &[f64],
    s: &mut [f64],
    inv_d: &mut [f64; D],
) -> bool {
    let (left, right) = s.split_at_mut(j * D);
    let col_j = &mut right[j..D];
    col_j.copy_from_slice(&a[j * D + j..(j + 1) * D]);
    for k in 0..j {
        let col_k = &left[k * D + j..(k + 1) * D];
        let f = if PIPELINED {
            col_k[0] * inv_d[k]
        } else {
            col_k[0]
        };
        for (x, y) in col_j.iter_mut().zip(col_k) {
            math::sub_product!(*x, f, y);
        }
    }
    let d = col_j[0];
    if !positive_finite(d) {
        return false;
    }
    if PIPELINED {
        inv_d[j] = 1.0 / d;
    } else {
        root_and_scale(col_j);
    }
    true
}

/// `0 < d < ∞` as one unsigned comparison of the bits: the positive finite
/// doubles, subnormals included, are exactly the bit patterns
/// `1 ..= f64::MAX.to_bits()`.
#[inline(always)]
fn positive_finite(d: f64) -> bool {
    d.to_bits().wrapping_sub(1) < f64::MAX.to_bits()
}

/// A column below and on the diagonal whose first entry is its pivot `d`:
/// the pivot becomes `√d` and the rest is scaled by `1/√d`.
#[inline(always)]
fn root_and_scale(col: &mut [f64]) {
    let r = math::sqrt(col[0]);
    let inv = 1.0 / r;
    col[0] = r;
    for x in &mut col[1..] {
        *x *= inv;
    }
}

/// [`plain_cholesky_into`] in the given order.
#[inline]
fn ordered_cholesky_into<const D: usize>(
    a: &SMatrix<f64, D, D>,
    l: &mut SMatrix<f64, D, D>,
    order: FactorOrder,
) -> bool {
    match order {
        FactorOrder::Sequential => plain_cholesky_into(a, l),
        FactorOrder::Pipelined => pipelined_cholesky_into(a, l),
    }
}

/// Factorise `a = L Lᵀ` under `policy`. `what` names the matrix in errors.
///
/// # Errors
///
/// [`UkfError::NonFinite`] if `a` has NaN/∞; [`UkfError::NotPositiveDefinite`]
/// if the matrix is not PD and the policy is [`CholeskyPolicy::Fail`] or its
/// repair also failed.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_core::{cholesky, CholeskyPolicy, Quantity};
/// let f = cholesky(&Matrix2::new(4.0, 2.0, 2.0, 5.0), CholeskyPolicy::Fail, Quantity::StateCovariance).unwrap();
/// assert_eq!(f.l, Matrix2::new(2.0, 0.0, 1.0, 2.0));
/// ```
pub fn cholesky<const D: usize>(
    a: &SMatrix<f64, D, D>,
    policy: CholeskyPolicy,
    what: Quantity,
) -> Result<Factor<D>, UkfError> {
    let mut matrix = *a;
    let (l, repair) = factor_repairing(&mut matrix, (policy, FactorOrder::Sequential), what)?;
    Ok(Factor { l, matrix, repair })
}

/// The plain lower Cholesky factor of a symmetric matrix in the given
/// [`FactorOrder`], reading only its lower triangle; `None` unless every
/// pivot is strictly positive and finite. No repair: the filters' policy
/// is [`cholesky`]'s.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// use ukf_core::{cholesky_ordered, FactorOrder};
/// let l = cholesky_ordered(&Matrix2::new(4.0, 2.0, 2.0, 5.0), FactorOrder::Pipelined).unwrap();
/// assert_eq!(l, Matrix2::new(2.0, 0.0, 1.0, 2.0));
/// assert!(cholesky_ordered(&Matrix2::new(1.0, 2.0, 2.0, 1.0), FactorOrder::Pipelined).is_none());
/// ```
pub fn cholesky_ordered<const D: usize>(
    a: &SMatrix<f64, D, D>,
    order: FactorOrder,
) -> Option<SMatrix<f64, D, D>> {
    let mut l = SMatrix::zeros();
    ordered_cholesky_into(a, &mut l, order).then_some(l)
}

/// Whether `a` has a plain lower Cholesky factor: every pivot of its lower
/// triangle strictly positive and finite, in the [`FactorOrder::Pipelined`]
/// order the filters factor in by default. The verdict of
/// [`cholesky_ordered`]`(a, FactorOrder::Pipelined)`, without the square
/// roots, the scaling, the factor or a copy of `a` (for guards that only
/// need the verdict). Until issue 27's twenty-first stop it was the
/// [`FactorOrder::Sequential`] verdict of [`cholesky`], whose chain from
/// one pivot to the next waits for a square root as well as a division;
/// the two orders round differently, so they can disagree only for a
/// matrix that is singular to within rounding.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// assert!(ukf_core::is_positive_definite(&Matrix2::new(4.0, 2.0, 2.0, 5.0)));
/// assert!(!ukf_core::is_positive_definite(&Matrix2::new(1.0, 2.0, 2.0, 1.0)));
/// ```
///
/// # References
///
/// Golub & Van Loan, *Matrix Computations*, 4th ed., §4.2 (a symmetric
/// matrix is positive definite iff its Cholesky factorisation exists).
#[inline]
pub fn is_positive_definite<const D: usize>(a: &SMatrix<f64, D, D>) -> bool {
    let mut l = SMatrix::<f64, D, D>::zeros();
    pivots_into::<D, true>(a.as_slice(), l.as_mut_slice())
}

/// The filters' fast path: the lower factor and the repair, without a copy
/// of the (possibly repaired) matrix.
#[inline]
pub(crate) fn lower_factor<const D: usize>(
    a: &SMatrix<f64, D, D>,
    (policy, order): (CholeskyPolicy, FactorOrder),
    what: Quantity,
) -> Result<(SMatrix<f64, D, D>, Repair), UkfError> {
    let mut l = SMatrix::zeros();
    let repair = lower_factor_into(a, (policy, order), what, &mut l)?;
    Ok((l, repair))
}

/// [`lower_factor`] written over `l`, which holds the factor on success
/// (and anything on error).
#[inline]
pub(crate) fn lower_factor_into<const D: usize>(
    a: &SMatrix<f64, D, D>,
    (policy, order): (CholeskyPolicy, FactorOrder),
    what: Quantity,
    l: &mut SMatrix<f64, D, D>,
) -> Result<Repair, UkfError> {
    if ordered_cholesky_into(a, l, order) {
        return Ok(Repair::None);
    }
    repair_static(&mut a.clone_owned(), (policy, order), what, l)
}

/// A square matrix the Cholesky policy can factorise and repair in place:
/// the static filters' nalgebra matrices and the dynamic filter's faer
/// workspace. `repair` is the one implementation of every
/// [`CholeskyPolicy`] over it.
pub(crate) trait PolicyMatrix {
    /// The dimension.
    fn dim(&self) -> usize;
    /// Entry `(i, j)`.
    fn at(&self, i: usize, j: usize) -> f64;
    /// Set entry `(i, j)`.
    fn set(&mut self, i: usize, j: usize, v: f64);
    /// Factorise the current matrix; `true` if every pivot was positive.
    fn try_factor(&mut self) -> bool;
    /// Replace the (symmetric) matrix by `V max(Λ, min_ratio · λ_max) Vᵀ`.
    fn project_spd(&mut self, min_ratio: f64);
}

/// Factorise `a` under `policy`; when a repair is applied, `a` holds the
/// repaired matrix (the one the factor belongs to).
#[cfg(feature = "dynamic")]
pub(crate) fn apply_policy<A: PolicyMatrix>(
    a: &mut A,
    policy: CholeskyPolicy,
    what: Quantity,
) -> Result<Repair, UkfError> {
    if a.try_factor() {
        return Ok(Repair::None);
    }
    repair(a, policy, what)
}

/// The policy's repair of a matrix whose plain factorisation just failed.
fn repair<A: PolicyMatrix>(
    a: &mut A,
    policy: CholeskyPolicy,
    what: Quantity,
) -> Result<Repair, UkfError> {
    let n = a.dim();
    for j in 0..n {
        for i in 0..n {
            if !a.at(i, j).is_finite() {
                return Err(UkfError::NonFinite(what));
            }
        }
    }
    for j in 0..n {
        for i in 0..j {
            let s = 0.5 * (a.at(i, j) + a.at(j, i));
            a.set(i, j, s);
            a.set(j, i, s);
        }
    }
    match policy {
        CholeskyPolicy::Fail => Err(UkfError::NotPositiveDefinite(what)),
        CholeskyPolicy::Jitter {
            initial,
            growth,
            max_tries,
        } => {
            let mut scale = 0.0;
            for i in 0..n {
                scale += a.at(i, i).abs();
            }
            scale /= n.max(1) as f64;
            if scale <= f64::MIN_POSITIVE {
                scale = f64::MIN_POSITIVE;
            }
            let mut eps = initial * scale;
            let mut added = 0.0;
            for _ in 0..max_tries {
                for i in 0..n {
                    a.set(i, i, a.at(i, i) - added + eps);
                }
                added = eps;
                if a.try_factor() {
                    return Ok(Repair::Jitter { added: eps });
                }
                eps *= growth;
            }
            Err(UkfError::NotPositiveDefinite(what))
        }
        CholeskyPolicy::NearestSpd { min_ratio } => {
            a.project_spd(min_ratio);
            if a.try_factor() {
                Ok(Repair::NearestSpd)
            } else {
                Err(UkfError::NotPositiveDefinite(what))
            }
        }
    }
}

/// A static matrix and its factor.
struct StaticPolicy<'a, const D: usize> {
    a: &'a mut SMatrix<f64, D, D>,
    l: SMatrix<f64, D, D>,
    order: FactorOrder,
}

impl<const D: usize> PolicyMatrix for StaticPolicy<'_, D> {
    fn dim(&self) -> usize {
        D
    }
    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[(i, j)]
    }
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[(i, j)] = v;
    }
    fn try_factor(&mut self) -> bool {
        ordered_cholesky_into(self.a, &mut self.l, self.order)
    }
    fn project_spd(&mut self, min_ratio: f64) {
        *self.a = nearest_spd(self.a, min_ratio);
    }
}

/// Factorise `a` under `policy`; when a repair is applied, `a` is replaced
/// by the repaired matrix (the one `L Lᵀ` equals).
pub(crate) fn factor_repairing<const D: usize>(
    a: &mut SMatrix<f64, D, D>,
    (policy, order): (CholeskyPolicy, FactorOrder),
    what: Quantity,
) -> Result<(SMatrix<f64, D, D>, Repair), UkfError> {
    let mut l = SMatrix::zeros();
    let repair = factor_repairing_into(a, (policy, order), what, &mut l)?;
    Ok((l, repair))
}

/// [`factor_repairing`] written over `l`, which holds the factor on
/// success (and anything on error): no factor moved out through a tuple.
#[inline]
pub(crate) fn factor_repairing_into<const D: usize>(
    a: &mut SMatrix<f64, D, D>,
    (policy, order): (CholeskyPolicy, FactorOrder),
    what: Quantity,
    l: &mut SMatrix<f64, D, D>,
) -> Result<Repair, UkfError> {
    if ordered_cholesky_into(a, l, order) {
        return Ok(Repair::None);
    }
    repair_static(a, (policy, order), what, l)
}

/// [`repair`] of a static matrix whose plain factorisation failed, the
/// factor written over `l`; `a` is left as it was on error.
fn repair_static<const D: usize>(
    a: &mut SMatrix<f64, D, D>,
    (policy, order): (CholeskyPolicy, FactorOrder),
    what: Quantity,
    l: &mut SMatrix<f64, D, D>,
) -> Result<Repair, UkfError> {
    let original = *a;
    let mut work = StaticPolicy {
        a,
        l: SMatrix::zeros(),
        order,
    };
    match repair(&mut work, policy, what) {
        Ok(repair) => {
            *l = work.l;
            Ok(repair)
        }
        Err(e) => {
            *work.a = original;
            Err(e)
        }
    }
}

/// Solve `(L Lᵀ) X = B`.
#[inline]
pub(crate) fn llt_solve<const D: usize, const C: usize>(
    l: &SMatrix<f64, D, D>,
    b: &SMatrix<f64, D, C>,
) -> SMatrix<f64, D, C> {
    back_substitute_transposed(l, &forward_substitute(l, b))
}

/// Solve `X (L Lᵀ) = B` for `X` (`R × D`), `L` lower-triangular: the
/// right-hand solve of a gain, `K = P_xy P_yy⁻¹`.
///
/// Every entry has the bits of `llt_solve(l, &b.transpose()).transpose()`:
/// row `r` of `B` is column `r` of `Bᵀ`, and each entry sums the same
/// products in the same order and multiplies by the same reciprocal pivot
/// ([`reciprocal_diagonal`]). Here one step is a whole column of `X` (every
/// row at once, contiguous), so the products, differences and scalings run
/// as vector operations and no transposed copy is made.
#[inline]
pub(crate) fn llt_solve_right<const R: usize, const D: usize>(
    l: &SMatrix<f64, D, D>,
    b: &SMatrix<f64, R, D>,
) -> SMatrix<f64, R, D> {
    let mut x = *b;
    llt_solve_right_in_place(l, &mut x);
    x
}

/// [`llt_solve_right`] over `x`, which holds `B` on entry and `X` on
/// return: the gain solved where it is kept, not formed elsewhere and
/// moved there.
#[inline]
pub(crate) fn llt_solve_right_in_place<const R: usize, const D: usize>(
    l: &SMatrix<f64, D, D>,
    x: &mut SMatrix<f64, R, D>,
) {
    solve_right(l, None, x);
}

/// [`llt_solve_right`] of `b` written over `x` (whatever it held): the
/// first pass starts each column from `b`'s, so `B` is neither copied nor
/// changed (the gain `P_xy P_yy⁻¹` solved into the record beside `P_xy`).
#[inline]
pub(crate) fn llt_solve_right_into<const R: usize, const D: usize>(
    l: &SMatrix<f64, D, D>,
    b: &SMatrix<f64, R, D>,
    x: &mut SMatrix<f64, R, D>,
) {
    solve_right(l, Some(b), x);
}

/// The two passes of [`llt_solve_right`] over `x`, the first starting each
/// column from `b`'s where `b` is given and from `x`'s own otherwise.
#[inline(always)]
fn solve_right<const R: usize, const D: usize>(
    l: &SMatrix<f64, D, D>,
    b: Option<&SMatrix<f64, R, D>>,
    x: &mut SMatrix<f64, R, D>,
) {
    let inv = reciprocal_diagonal(l);
    // Z Lᵀ = B, column by column: z_i = (b_i − Σ_{k<i} L[i, k] z_k) · (1 / L[i, i]);
    // then X L = Z, last column first: x_i = (z_i − Σ_{k>i} L[k, i] x_k) · (1 / L[i, i]).
    // The first sixteen columns of each pass by constant index (`D − 1 − j`
    // is one too), so that their loops have trip counts known at compile
    // time and unroll: rolled, the 6 × 6 solve executed 250 more
    // instructions.
    macro_rules! by_constant_index {
        ($($j:literal)*) => {
            $(
                if $j < D {
                    eliminate_column(x, b, $j, 0..$j, |k| l[($j, k)], inv[$j]);
                }
            )*
            for i in 16..D {
                eliminate_column(x, b, i, 0..i, |k| l[(i, k)], inv[i]);
            }
            $(
                if $j < D {
                    let i = D - 1 - $j;
                    eliminate_column(x, None, i, (i + 1)..D, |k| l[(k, i)], inv[i]);
                }
            )*
            for i in (0..D.saturating_sub(16)).rev() {
                eliminate_column(x, None, i, (i + 1)..D, |k| l[(k, i)], inv[i]);
            }
        };
    }
    by_constant_index!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
}

/// One column step of [`llt_solve_right`]: column `i` of `x` (of `start`,
/// where given) minus `coef(k)` times column `k` of `x` for each `k` of
/// `ks` in order, then times `inv`, entry by entry, into column `i` of `x`.
#[inline(always)]
fn eliminate_column<const R: usize, const D: usize>(
    x: &mut SMatrix<f64, R, D>,
    start: Option<&SMatrix<f64, R, D>>,
    i: usize,
    ks: core::ops::Range<usize>,
    coef: impl Fn(usize) -> f64,
    inv: f64,
) {
    let mut c: SVector<f64, R> = start.unwrap_or(x).column(i).into_owned();
    for k in ks {
        let (f, xk) = (coef(k), x.column(k));
        for r in 0..R {
            math::sub_product!(c[r], f, xk[r]);
        }
    }
    for v in c.iter_mut() {
        *v *= inv;
    }
    x.set_column(i, &c);
}

/// `ln det(L Lᵀ) = 2 Σ ln Lᵢᵢ`.
#[inline]
pub(crate) fn llt_ln_det<const D: usize>(l: &SMatrix<f64, D, D>) -> f64 {
    ln_det_of(l, D)
}

/// `ln det(L Lᵀ) = 2 ln Π Lᵢᵢ` for a lower factor with a positive diagonal:
/// one logarithm of the product when it is a normal number, the sum of
/// logarithms only when the product under- or overflows.
pub(crate) fn ln_det_of<L>(l: &L, m: usize) -> f64
where
    L: core::ops::Index<(usize, usize), Output = f64> + ?Sized,
{
    let mut prod = 1.0;
    for i in 0..m {
        prod *= l[(i, i)];
    }
    if prod.is_normal() {
        return 2.0 * math::ln(prod);
    }
    let mut s = 0.0;
    for i in 0..m {
        s += math::ln(l[(i, i)]);
    }
    2.0 * s
}

/// `(A + Aᵀ) / 2`.
pub fn symmetrize<const D: usize>(a: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    (a + a.transpose()) * 0.5
}

/// [`symmetrize`] of `a + b`, written over `c`: `cᵢⱼ = ((aᵢⱼ + bᵢⱼ) +
/// (aⱼᵢ + bⱼᵢ)) / 2`, the operations of `symmetrize(&(a + b))` without the
/// two temporaries. `cⱼᵢ` is the same sum with its two terms swapped, so the
/// same bits: each entry on and below the diagonal is computed once and
/// mirrored.
#[inline]
pub(crate) fn symmetrized_sum_into<const D: usize>(
    a: &SMatrix<f64, D, D>,
    b: &SMatrix<f64, D, D>,
    c: &mut SMatrix<f64, D, D>,
) {
    for j in 0..D {
        for i in j..D {
            let v = ((a[(i, j)] + b[(i, j)]) + (a[(j, i)] + b[(j, i)])) * 0.5;
            c[(i, j)] = v;
            c[(j, i)] = v;
        }
    }
}

/// Relative asymmetry `max |A − Aᵀ| / max(1, max |A|)`; NaN entries are
/// passed over (a caller that must reject them checks finiteness first).
///
/// The differences are taken over the strict lower triangle only
/// (`aᵢⱼ − aⱼᵢ = −(aⱼᵢ − aᵢⱼ)` exactly in IEEE arithmetic), and the maxima are
/// plain comparisons (`f64::max`'s NaN handling costs several instructions
/// an entry): the same value as the definition, and the finiteness and
/// symmetry check of a 6 × 6 in half the instructions (`docs/performance.md`).
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// assert_eq!(ukf_core::asymmetry(&Matrix2::new(1.0, 2.0, 2.0, 1.0)), 0.0);
/// assert_eq!(ukf_core::asymmetry(&Matrix2::new(4.0, 1.0, 3.0, 1.0)), 0.5);
/// ```
pub fn asymmetry<const D: usize>(a: &SMatrix<f64, D, D>) -> f64 {
    let s = a.as_slice();
    let mut worst = 0.0_f64;
    for j in 0..D {
        for i in j + 1..D {
            worst = max_of(worst, (s[j * D + i] - s[i * D + j]).abs());
        }
    }
    // Two running maxima, so pairs of entries go through one `maxpd`.
    let (mut b0, mut b1) = (1.0_f64, 1.0_f64);
    let mut pairs = s.chunks_exact(2);
    for p in &mut pairs {
        b0 = max_of(b0, p[0].abs());
        b1 = max_of(b1, p[1].abs());
    }
    for x in pairs.remainder() {
        b0 = max_of(b0, x.abs());
    }
    worst / max_of(b0, b1)
}

/// `x` if it exceeds `m`, else `m` (so a NaN `x` leaves `m`): `f64::max`
/// for a finite running maximum, as one `maxsd`.
#[inline(always)]
fn max_of(m: f64, x: f64) -> f64 {
    if x > m { x } else { m }
}

/// Nearest symmetric positive definite matrix (Higham 1988): symmetrize,
/// eigen-decompose `B = V Λ Vᵀ`, clip `λᵢ ← max(λᵢ, min_ratio · max(λ_max, MIN_POSITIVE))`.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// let m = ukf_core::nearest_spd(&Matrix2::new(1.0, 2.0, 2.0, 1.0), 1e-12);
/// // Eigenvalues 3 and -1: the projection keeps 3 and clips -1 to ~0.
/// assert!((m[(0, 0)] - 1.5).abs() < 1e-9 && (m[(0, 1)] - 1.5).abs() < 1e-9);
/// ```
pub fn nearest_spd<const D: usize>(a: &SMatrix<f64, D, D>, min_ratio: f64) -> SMatrix<f64, D, D> {
    let (mut vals, v) = symmetric_eigen(&symmetrize(a));
    let mut lmax = f64::MIN_POSITIVE;
    for &l in vals.iter() {
        if l > lmax {
            lmax = l;
        }
    }
    let floor = min_ratio * lmax;
    for x in vals.iter_mut() {
        if *x < floor {
            *x = floor;
        }
    }
    symmetrize(&(v * SMatrix::<f64, D, D>::from_diagonal(&vals) * v.transpose()))
}

/// A square root `L` with `A = L Lᵀ` of a symmetric PSD matrix: the Cholesky
/// factor when `A` is PD, otherwise `V √max(Λ, 0)` from the eigen
/// decomposition (not triangular). Used for noise covariances, which may be
/// singular (e.g. `Q = 0` on some states).
///
/// # Errors
///
/// [`UkfError::NonFinite`] for NaN/∞, [`UkfError::NotPositiveDefinite`] if an
/// eigenvalue is below `−1e-9 · max(1, λ_max)`.
pub fn psd_sqrt<const D: usize>(
    a: &SMatrix<f64, D, D>,
    what: Quantity,
) -> Result<SMatrix<f64, D, D>, UkfError> {
    if !crate::all_finite(a.as_slice()) {
        return Err(UkfError::NonFinite(what));
    }
    if let Some(l) = plain_cholesky(a) {
        return Ok(l);
    }
    let (vals, vecs) = symmetric_eigen(&symmetrize(a));
    let lmax = vals.iter().fold(1.0_f64, |m, &v| m.max(v));
    let mut s = SVector::<f64, D>::zeros();
    for i in 0..D {
        let l = vals[i];
        if l < -1e-9 * lmax {
            return Err(UkfError::NotPositiveDefinite(what));
        }
        s[i] = math::sqrt(l.max(0.0));
    }
    Ok(vecs * SMatrix::<f64, D, D>::from_diagonal(&s))
}

/// Eigen decomposition `A = V diag(λ) Vᵀ` of a symmetric matrix by the
/// cyclic Jacobi method: allocation-free for any const `D` (nalgebra's
/// `SymmetricEigen` needs type-level `D − 1`), accurate to a few ulps of
/// `‖A‖` for the small matrices filters use. Reads the whole matrix; pass a
/// symmetric one.
///
/// # Example
///
/// ```
/// use nalgebra::Matrix2;
/// let (vals, vecs) = ukf_core::symmetric_eigen(&Matrix2::new(2.0, 1.0, 1.0, 2.0));
/// let mut v = [vals[0], vals[1]];
/// v.sort_by(f64::total_cmp);
/// assert!((v[0] - 1.0).abs() < 1e-14 && (v[1] - 3.0).abs() < 1e-14);
/// assert!((vecs * vecs.transpose() - Matrix2::identity()).norm() < 1e-14);
/// ```
pub fn symmetric_eigen<const D: usize>(
    a: &SMatrix<f64, D, D>,
) -> (SVector<f64, D>, SMatrix<f64, D, D>) {
    let mut m = *a;
    let mut v = SMatrix::<f64, D, D>::zeros();
    jacobi_in_place(&mut m, &mut v, D);
    (m.diagonal(), v)
}

/// Cyclic Jacobi on any `n × n` matrix storage indexed by `(row, col)`: `m`
/// (symmetric) becomes diagonal with the eigenvalues, `v` the eigenvectors.
/// Shared by [`symmetric_eigen`] and the dynamic filter.
pub(crate) fn jacobi_in_place<M>(m: &mut M, v: &mut M, n: usize)
where
    M: core::ops::IndexMut<(usize, usize), Output = f64>,
{
    for j in 0..n {
        for i in 0..n {
            v[(i, j)] = if i == j { 1.0 } else { 0.0 };
        }
    }
    let mut scale = 0.0;
    for j in 0..n {
        for i in 0..n {
            scale += m[(i, j)] * m[(i, j)];
        }
    }
    for _sweep in 0..64 {
        let mut off = 0.0;
        for i in 0..n {
            for j in (i + 1)..n {
                off += m[(i, j)] * m[(i, j)];
            }
        }
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = m[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (m[(q, q)] - m[(p, p)]) / (2.0 * apq);
                // signum(+0) = 1: θ = 0 gives t = 1 (a 45° rotation).
                let t = theta.signum() / (theta.abs() + math::sqrt(theta * theta + 1.0));
                let c = 1.0 / math::sqrt(t * t + 1.0);
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[(k, p)], m[(k, q)]);
                    m[(k, p)] = c * mkp - s * mkq;
                    m[(k, q)] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[(p, k)], m[(q, k)]);
                    m[(p, k)] = c * mpk - s * mqk;
                    m[(q, k)] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
}

/// Check that `a` is finite, symmetric (relative asymmetry ≤ 1e-9) and
/// positive semi-definite (`a + τI` factorises with `τ = 1e-12 · mean|diag|`).
pub(crate) fn check_psd<const D: usize>(
    a: &SMatrix<f64, D, D>,
    what: Quantity,
) -> Result<(), UkfError> {
    check_symmetric(a, what)?;
    let mut tau = 0.0;
    for i in 0..D {
        tau += a[(i, i)].abs();
    }
    tau = (1e-12 * tau / D.max(1) as f64).max(f64::MIN_POSITIVE);
    let mut m = *a;
    for i in 0..D {
        m[(i, i)] += tau;
    }
    if is_positive_definite(&m) {
        Ok(())
    } else {
        Err(UkfError::NotPositiveDefinite(what))
    }
}

/// A validated PSD noise covariance and its square root (for the filters
/// that draw noise points or propagate factors).
pub(crate) fn psd_with_sqrt<const D: usize>(
    q: SMatrix<f64, D, D>,
    what: Quantity,
) -> Result<(SMatrix<f64, D, D>, SMatrix<f64, D, D>), UkfError> {
    check_psd(&q, what)?;
    Ok((q, psd_sqrt(&q, what)?))
}

/// Check that `a` is finite, symmetric and positive definite.
pub(crate) fn check_spd<const D: usize>(
    a: &SMatrix<f64, D, D>,
    what: Quantity,
) -> Result<SMatrix<f64, D, D>, UkfError> {
    check_symmetric(a, what)?;
    spd_factor(a, what)
}

/// The lower factor of a matrix already known to be finite and symmetric,
/// or [`UkfError::NotPositiveDefinite`].
pub(crate) fn spd_factor<const D: usize>(
    a: &SMatrix<f64, D, D>,
    what: Quantity,
) -> Result<SMatrix<f64, D, D>, UkfError> {
    plain_cholesky(a).ok_or(UkfError::NotPositiveDefinite(what))
}

fn check_symmetric<const D: usize>(a: &SMatrix<f64, D, D>, what: Quantity) -> Result<(), UkfError> {
    if !crate::all_finite(a.as_slice()) {
        return Err(UkfError::NonFinite(what));
    }
    let asym = asymmetry(a);
    if asym > 1e-9 {
        return Err(UkfError::NotSymmetric {
            what,
            asymmetry: asym,
        });
    }
    Ok(())
}

/// Rank-1 update of a lower Cholesky factor in place: `L Lᵀ ← L Lᵀ + v vᵀ`.
///
/// Written with Givens rotations (`c = Lₖₖ/r`, `s = vₖ/r`), so it also works
/// from a zero (or singular) `L`: applying it to the rows of a compound matrix
/// `[Aᵀ]` one row at a time *is* the QR triangularisation of that matrix,
/// which is how the square-root UKF forms `qr([√Wᵢ(𝒳ᵢ − x̄), √Q])` without
/// a buffer of dynamic width.
///
/// # Example
///
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// let mut l = Matrix2::identity();
/// ukf_core::chol_update(&mut l, &Vector2::new(1.0, 1.0));
/// let p = l * l.transpose();
/// assert!((p - Matrix2::new(2.0, 1.0, 1.0, 2.0)).norm() < 1e-14);
/// ```
pub fn chol_update<const D: usize>(l: &mut SMatrix<f64, D, D>, v: &SVector<f64, D>) {
    let mut x = *v;
    for k in 0..D {
        let lkk = l[(k, k)];
        let xk = x[k];
        let r = math::sqrt(lkk * lkk + xk * xk);
        if r == 0.0 {
            continue;
        }
        let c = lkk / r;
        let s = xk / r;
        l[(k, k)] = r;
        for i in (k + 1)..D {
            let lik = l[(i, k)];
            l[(i, k)] = c * lik + s * x[i];
            x[i] = c * x[i] - s * lik;
        }
    }
}

/// Rank-1 downdate of a lower Cholesky factor: `L Lᵀ ← L Lᵀ − v vᵀ`
/// (hyperbolic rotations). Returns `false`, leaving `l` **unchanged**, if the
/// result would not be positive definite.
///
/// # Example
///
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// let mut l = Matrix2::new(2.0f64.sqrt(), 0.0, 1.0 / 2.0f64.sqrt(), (1.5f64).sqrt());
/// assert!(ukf_core::chol_downdate(&mut l, &Vector2::new(1.0, 1.0)));
/// assert!((l * l.transpose() - Matrix2::identity()).norm() < 1e-14);
/// assert!(!ukf_core::chol_downdate(&mut l, &Vector2::new(2.0, 0.0)));
/// ```
pub fn chol_downdate<const D: usize>(l: &mut SMatrix<f64, D, D>, v: &SVector<f64, D>) -> bool {
    let mut out = *l;
    let mut x = *v;
    if !downdate_in_place(&mut out, &mut x) {
        return false;
    }
    *l = out;
    true
}

/// The hyperbolic rotations of [`chol_downdate`] applied to `l` itself, with
/// `x` as the work vector: `false` as soon as a pivot would not
/// be positive, with `l` then partly rotated (callers that keep the input
/// work on a copy).
#[inline]
pub(crate) fn downdate_in_place<const D: usize>(
    l: &mut SMatrix<f64, D, D>,
    x: &mut SVector<f64, D>,
) -> bool {
    for k in 0..D {
        let lkk = l[(k, k)];
        let xk = x[k];
        let r2 = lkk * lkk - xk * xk;
        if !positive_finite(r2) {
            return false;
        }
        let r = math::sqrt(r2);
        let inv_lkk = 1.0 / lkk;
        let c = r * inv_lkk;
        let s = xk * inv_lkk;
        let inv_c = lkk / r;
        l[(k, k)] = r;
        for i in (k + 1)..D {
            let lik = l[(i, k)];
            let li = (lik - s * x[i]) * inv_c;
            l[(i, k)] = li;
            x[i] = c * x[i] - s * li;
        }
    }
    true
}

/// `1 / Lᵢᵢ` for every `i`. The triangular solves multiply by these instead
/// of dividing by the pivot: the divisions, formed together before the
/// solve, are then off its chain of dependent operations, which becomes a
/// multiply a column instead of a division (about 4 and 13 cycles), and an
/// `R`-row right solve makes `D` divisions instead of `2 R D`. Each entry
/// differs from the divided one by at most an ulp or so.
#[inline(always)]
pub(crate) fn reciprocal_diagonal<const D: usize>(l: &SMatrix<f64, D, D>) -> [f64; D] {
    core::array::from_fn(|i| 1.0 / l[(i, i)])
}

/// Solve `L Y = B` for lower-triangular `L`.
#[inline]
pub(crate) fn forward_substitute<const D: usize, const C: usize>(
    l: &SMatrix<f64, D, D>,
    b: &SMatrix<f64, D, C>,
) -> SMatrix<f64, D, C> {
    let mut y = *b;
    let lt = l.transpose();
    let ls = lt.as_slice(); // row i of L is contiguous: ls[i*D .. i*D + D]
    let inv = reciprocal_diagonal(l);
    for c in 0..C {
        let col = &mut y.as_mut_slice()[c * D..(c + 1) * D];
        for i in 0..D {
            let row = &ls[i * D..i * D + i];
            let mut s = col[i];
            for (lv, yv) in row.iter().zip(&col[..i]) {
                math::sub_product!(s, lv, yv);
            }
            col[i] = s * inv[i];
        }
    }
    y
}

/// Solve `Lᵀ X = Y` for lower-triangular `L`.
#[inline]
pub(crate) fn back_substitute_transposed<const D: usize, const C: usize>(
    l: &SMatrix<f64, D, D>,
    y: &SMatrix<f64, D, C>,
) -> SMatrix<f64, D, C> {
    let mut x = *y;
    let ls = l.as_slice(); // column i of L is contiguous: ls[i*D .. i*D + D]
    let inv = reciprocal_diagonal(l);
    for c in 0..C {
        let col = &mut x.as_mut_slice()[c * D..(c + 1) * D];
        for i in (0..D).rev() {
            let lc = &ls[i * D..(i + 1) * D];
            let mut s = col[i];
            for k in (i + 1)..D {
                math::sub_product!(s, lc[k], col[k]);
            }
            col[i] = s * inv[i];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn symmetrized_sum_has_the_bits_of_symmetrize_of_the_sum() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(27);
        for _ in 0..64 {
            // Asymmetric both, so a mirrored entry that were not the same sum
            // would show.
            let a = SMatrix::<f64, 6, 6>::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let b = SMatrix::<f64, 6, 6>::from_fn(|_, _| {
                let x: f64 = StandardNormal.sample(&mut rng);
                1e-3 * x
            });
            let mut c = SMatrix::<f64, 6, 6>::repeat(f64::NAN);
            symmetrized_sum_into(&a, &b, &mut c);
            let want = symmetrize(&(a + b));
            for (g, w) in c.iter().zip(want.iter()) {
                assert_eq!(g.to_bits(), w.to_bits());
            }
        }
    }

    /// The definition of [`asymmetry`], entry by entry with `f64::max`.
    fn asymmetry_by_definition<const D: usize>(a: &SMatrix<f64, D, D>) -> f64 {
        let (mut worst, mut big) = (0.0_f64, 1.0_f64);
        for i in 0..D {
            for j in 0..D {
                worst = worst.max((a[(i, j)] - a[(j, i)]).abs());
                big = big.max(a[(i, j)].abs());
            }
        }
        worst / big
    }

    proptest::proptest! {
        /// The lower-triangle, plain-comparison asymmetry is the definition
        /// bit for bit, on 6 × 6 and 5 × 5 matrices (odd length: the pair
        /// loop's remainder) with NaN, ±∞, −0 and huge entries mixed in.
        #[test]
        fn asymmetry_is_the_definition_bit_for_bit(
            v in proptest::collection::vec(
                proptest::prop_oneof![
                    8 => -1e3..1e3_f64,
                    1 => proptest::sample::select(vec![
                        f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 1e300, -1e-300,
                    ]),
                ],
                36,
            ),
            mirror in proptest::bool::ANY,
        ) {
            let mut a = SMatrix::<f64, 6, 6>::from_column_slice(&v);
            if mirror {
                a = symmetrize(&a);
            }
            let b = a.fixed_view::<5, 5>(1, 0).into_owned();
            proptest::prop_assert_eq!(asymmetry(&a).to_bits(), asymmetry_by_definition(&a).to_bits());
            proptest::prop_assert_eq!(asymmetry(&b).to_bits(), asymmetry_by_definition(&b).to_bits());
        }
    }

    proptest::proptest! {
        /// The pipelined order against nalgebra's own Cholesky (an
        /// independent implementation) and the sequential order, on
        /// `A = B Bᵀ + 0.1 I` with random 6 × 6 `B`: the same factor to
        /// rounding, `L Lᵀ = A` to rounding; and on `A − s I` with `s` above
        /// the mean eigenvalue (indefinite) both orders refuse.
        #[test]
        fn the_pipelined_factor_is_the_cholesky_factor(
            v in proptest::collection::vec(-2.0..2.0_f64, 36),
        ) {
            let b = SMatrix::<f64, 6, 6>::from_column_slice(&v);
            let a = b * b.transpose() + SMatrix::<f64, 6, 6>::identity() * 0.1;
            let pip = cholesky_ordered(&a, FactorOrder::Pipelined).expect("SPD");
            let seq = cholesky_ordered(&a, FactorOrder::Sequential).expect("SPD");
            let nal = nalgebra::Cholesky::new(a).expect("SPD").l();
            let scale = a.amax();
            proptest::prop_assert!((pip * pip.transpose() - a).amax() <= 1e-13 * scale);
            proptest::prop_assert!((pip - nal).amax() <= 1e-9 * nal.amax());
            proptest::prop_assert!((pip - seq).amax() <= 1e-9 * seq.amax());
            for j in 1..6 {
                for i in 0..j {
                    proptest::prop_assert_eq!(pip[(i, j)], 0.0);
                }
            }
            let shift = 1.5 * a.trace() / 6.0;
            let indefinite = a - SMatrix::<f64, 6, 6>::identity() * shift;
            proptest::prop_assert!(cholesky_ordered(&indefinite, FactorOrder::Pipelined).is_none());
            proptest::prop_assert!(cholesky_ordered(&indefinite, FactorOrder::Sequential).is_none());
        }
    }

    /// The verdict is the pipelined factor's, not the sequential one's, on
    /// matrices singular to within rounding (`B Bᵀ` of a random rank-5
    /// `6 × 5` `B`, shifted by a few ulps of its diagonal either way), where
    /// the two orders' rounding decides and does disagree.
    #[test]
    fn the_verdict_is_the_pipelined_factors() {
        let (mut disagree, mut definite) = (0, 0);
        for seed in 0..4000_u32 {
            let b = SMatrix::<f64, 6, 5>::from_fn(|i, j| {
                (f64::from(seed) * 0.917 + (7 * i + 3 * j) as f64 * 1.113).sin()
            });
            let shift = (f64::from(seed % 13) - 6.0) * 1e-16 * (b * b.transpose()).trace();
            let a = symmetrize(&(b * b.transpose() + SMatrix::<f64, 6, 6>::identity() * shift));
            let verdict = is_positive_definite(&a);
            assert_eq!(
                verdict,
                cholesky_ordered(&a, FactorOrder::Pipelined).is_some(),
                "seed {seed}"
            );
            disagree +=
                usize::from(verdict != cholesky_ordered(&a, FactorOrder::Sequential).is_some());
            definite += usize::from(verdict);
        }
        assert!(
            disagree > 0 && definite > 100 && definite < 3900,
            "{disagree} disagree, {definite} definite"
        );
    }

    proptest::proptest! {
        /// The pivot test on the bits is `0 < d < ∞` for every double: any
        /// bit pattern (NaN payloads, subnormals, both zeros, ±∞ and the
        /// neighbours of `f64::MAX` among them).
        #[test]
        fn positive_finite_is_the_two_comparisons(bits in proptest::num::u64::ANY) {
            let d = f64::from_bits(bits);
            proptest::prop_assert_eq!(positive_finite(d), d > 0.0 && d < f64::INFINITY);
        }
    }

    #[test]
    fn positive_finite_at_the_edges() {
        let max = f64::MAX;
        for (d, want) in [
            (f64::from_bits(1), true),
            (f64::MIN_POSITIVE, true),
            (max, true),
            (f64::from_bits(max.to_bits() + 1), false),
            (0.0, false),
            (-0.0, false),
            (-f64::from_bits(1), false),
            (f64::NAN, false),
            (-f64::NAN, false),
        ] {
            assert_eq!(positive_finite(d), want, "{d:e}");
        }
    }

    /// The left-looking factor of both orders entry by entry through
    /// nalgebra's indexing, in the order `columns_into` must sum: the bits
    /// the constant-index and the looped columns must both give.
    fn reference_factor<const D: usize>(
        a: &SMatrix<f64, D, D>,
        pipelined: bool,
    ) -> Option<SMatrix<f64, D, D>> {
        let mut l = SMatrix::<f64, D, D>::zeros();
        let mut inv_d = [0.0_f64; D];
        let root = |l: &mut SMatrix<f64, D, D>, j: usize| {
            let r = l[(j, j)].sqrt();
            let inv = 1.0 / r;
            l[(j, j)] = r;
            for i in j + 1..D {
                l[(i, j)] *= inv;
            }
        };
        for j in 0..D {
            for i in j..D {
                l[(i, j)] = a[(i, j)];
            }
            for k in 0..j {
                let f = if pipelined {
                    l[(j, k)] * inv_d[k]
                } else {
                    l[(j, k)]
                };
                for i in j..D {
                    math::sub_product!(l[(i, j)], f, l[(i, k)]);
                }
            }
            let d = l[(j, j)];
            if !(d > 0.0 && d < f64::INFINITY) {
                return None;
            }
            if pipelined {
                inv_d[j] = 1.0 / d;
            } else {
                root(&mut l, j);
            }
        }
        if pipelined {
            for j in 0..D {
                root(&mut l, j);
            }
        }
        Some(l)
    }

    /// `B Bᵀ + 0.1 I` (SPD), and with one diagonal entry from the end made
    /// negative (a pivot fails late, past the constant-index columns when
    /// `D > 16`), each factorised over a NaN-filled output in both orders.
    fn check_factor_bits<const D: usize>(seed: u64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let b = SMatrix::<f64, D, D>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        let spd = b * b.transpose() + SMatrix::<f64, D, D>::identity() * 0.1;
        let mut late = spd;
        late[(D - 1, D - 1)] = -1.0;
        for (a, order) in [
            (spd, FactorOrder::Sequential),
            (spd, FactorOrder::Pipelined),
        ]
        .into_iter()
        .chain([
            (late, FactorOrder::Sequential),
            (late, FactorOrder::Pipelined),
        ]) {
            let want = reference_factor(&a, order == FactorOrder::Pipelined);
            let mut l = SMatrix::<f64, D, D>::repeat(f64::NAN);
            let ok = ordered_cholesky_into(&a, &mut l, order);
            assert_eq!(ok, want.is_some(), "{D} × {D}, {order:?}");
            if let Some(want) = want {
                for (g, w) in l.iter().zip(want.iter()) {
                    assert_eq!(g.to_bits(), w.to_bits(), "{D} × {D}, {order:?}");
                }
            }
        }
    }

    /// `llt_solve_right` against the left solve of the transpose, bit for
    /// bit, and against its definition `X (L Lᵀ) = B`.
    fn check_right_solve<const R: usize, const D: usize>(seed: u64) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let a = SMatrix::<f64, D, D>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        let spd = a * a.transpose() + SMatrix::<f64, D, D>::identity() * 0.1;
        let l = spd.cholesky().expect("SPD").l();
        let b = SMatrix::<f64, R, D>::from_fn(|_, _| StandardNormal.sample(&mut rng));
        let x = llt_solve_right(&l, &b);
        let mut in_place = b;
        llt_solve_right_in_place(&l, &mut in_place);
        assert_eq!(x, in_place, "{R} × {D}, seed {seed}");
        let mut into = SMatrix::<f64, R, D>::from_element(f64::NAN);
        llt_solve_right_into(&l, &b, &mut into);
        for (g, w) in into.iter().zip(x.iter()) {
            assert_eq!(g.to_bits(), w.to_bits(), "{R} × {D}, seed {seed}");
        }
        let want = llt_solve(&l, &b.transpose()).transpose();
        for (g, w) in x.iter().zip(want.iter()) {
            assert_eq!(g.to_bits(), w.to_bits(), "{R} × {D}, seed {seed}");
        }
        let back = x * (l * l.transpose());
        assert_relative_eq!(back, b, epsilon = 1e-9, max_relative = 1e-9);
        let reference = reference_right_solve(&l, &b);
        for (g, w) in x.iter().zip(reference.iter()) {
            assert_eq!(g.to_bits(), w.to_bits(), "{R} × {D}, seed {seed}");
        }
        // nalgebra's own solve divides by the pivots: the reciprocals move
        // the solution by rounding only.
        let divided = spd
            .cholesky()
            .expect("SPD")
            .solve(&b.transpose())
            .transpose();
        let scale = divided.norm() * spd.norm() * spd.cholesky().expect("SPD").inverse().norm();
        assert!(
            (x - divided).norm() <= 1e-14 * scale,
            "{R} × {D}, seed {seed}"
        );
    }

    /// The right solve entry by entry, row by row: the forward pass
    /// `zᵢ = (bᵢ − Σ_{k<i} Lᵢₖ zₖ) · (1 / Lᵢᵢ)`, then the backward pass
    /// `xᵢ = (zᵢ − Σ_{k>i} Lₖᵢ xₖ) · (1 / Lᵢᵢ)`, each sum in increasing `k`.
    fn reference_right_solve<const R: usize, const D: usize>(
        l: &SMatrix<f64, D, D>,
        b: &SMatrix<f64, R, D>,
    ) -> SMatrix<f64, R, D> {
        let mut x = *b;
        for r in 0..R {
            for i in 0..D {
                let mut s = x[(r, i)];
                for k in 0..i {
                    math::sub_product!(s, l[(i, k)], x[(r, k)]);
                }
                x[(r, i)] = s * (1.0 / l[(i, i)]);
            }
            for i in (0..D).rev() {
                let mut s = x[(r, i)];
                for k in (i + 1)..D {
                    math::sub_product!(s, l[(k, i)], x[(r, k)]);
                }
                x[(r, i)] = s * (1.0 / l[(i, i)]);
            }
        }
        x
    }

    #[test]
    fn the_right_solve_has_the_bits_of_the_transposed_left_solve() {
        // The gains' shapes (N × M: 6 × 3, 6 × 6), the smoother's (6 × 6),
        // others on either side, and past the sixteen columns taken by
        // constant index (18, 20).
        for seed in 0..8 {
            check_right_solve::<3, 18>(seed);
            check_right_solve::<2, 20>(seed);
            check_right_solve::<1, 1>(seed);
            check_right_solve::<6, 3>(seed);
            check_right_solve::<6, 6>(seed);
            check_right_solve::<3, 6>(seed);
            check_right_solve::<2, 5>(seed);
            check_right_solve::<17, 4>(seed);
        }
    }

    #[test]
    fn the_factor_has_the_bits_of_the_plain_left_looking_loop() {
        // Constant-index columns only (up to 16) and past them (17, 20).
        for seed in 0..4 {
            check_factor_bits::<1>(seed);
            check_factor_bits::<2>(seed);
            check_factor_bits::<3>(seed);
            check_factor_bits::<6>(seed);
            check_factor_bits::<15>(seed);
            check_factor_bits::<16>(seed);
            check_factor_bits::<17>(seed);
            check_factor_bits::<20>(seed);
        }
    }

    fn not_pd() -> Matrix3<f64> {
        // Eigenvalues approx 4.56, 1.0, -0.56.
        Matrix3::new(2.0, 1.0, 1.0, 1.0, 2.0, 2.0, 1.0, 2.0, 1.0)
    }

    #[test]
    fn fail_policy_names_the_matrix() {
        assert_eq!(
            cholesky(
                &not_pd(),
                CholeskyPolicy::Fail,
                Quantity::InnovationCovariance
            ),
            Err(UkfError::NotPositiveDefinite(
                Quantity::InnovationCovariance
            ))
        );
        let mut nan = Matrix3::identity();
        nan[(1, 1)] = f64::NAN;
        assert_eq!(
            cholesky(&nan, CholeskyPolicy::JITTER, Quantity::StateCovariance),
            Err(UkfError::NonFinite(Quantity::StateCovariance))
        );
    }

    /// The pivot test is `0 < d < ∞` (one comparison each way, not
    /// `is_finite`): an infinite, NaN, zero or negative pivot, in any
    /// column, fails both orders, and so does such an `r²` the
    /// square-root downdate.
    #[test]
    fn pivots_that_are_not_positive_and_finite_are_refused() {
        for bad in [f64::INFINITY, f64::NAN, 0.0, -0.0, -1.0, f64::NEG_INFINITY] {
            for k in 0..3 {
                let mut a = Matrix3::identity();
                a[(k, k)] = bad;
                for order in [FactorOrder::Sequential, FactorOrder::Pipelined] {
                    assert!(
                        cholesky_ordered(&a, order).is_none(),
                        "{bad} at {k}, {order:?}"
                    );
                }
            }
        }
        // The downdate's `r² = Lₖₖ² − xₖ²`: infinite, NaN, zero, negative.
        for (lkk, xk) in [
            (f64::INFINITY, 0.0),
            (f64::NAN, 0.0),
            (1.0, 1.0),
            (1.0, 2.0),
        ] {
            for k in 0..3 {
                let (mut l, mut x) = (Matrix3::identity(), nalgebra::Vector3::zeros());
                (l[(k, k)], x[k]) = (lkk, xk);
                assert!(!downdate_in_place(&mut l, &mut x), "{lkk}, {xk} at {k}");
            }
        }
        let tiny = Matrix3::identity() * f64::MIN_POSITIVE * 0.5;
        assert!(
            cholesky_ordered(&tiny, FactorOrder::Sequential).is_some(),
            "subnormal pivots are positive and finite"
        );
    }

    #[test]
    fn jitter_policy_adds_growing_diagonal() {
        // Singular PSD: jitter of ~1e-10 relative suffices.
        let v = Vector3::new(1.0, 2.0, 3.0);
        let singular = v * v.transpose();
        let f = cholesky(&singular, CholeskyPolicy::JITTER, Quantity::StateCovariance).unwrap();
        let Repair::Jitter { added } = f.repair else {
            panic!("expected jitter, got {:?}", f.repair)
        };
        assert!(added > 0.0 && added < 1e-6, "{added}");
        assert_relative_eq!(f.l * f.l.transpose(), f.matrix, epsilon = 1e-9);
        assert_relative_eq!(
            f.matrix,
            singular + Matrix3::identity() * added,
            epsilon = 1e-12
        );
        // Indefinite with eigenvalue -0.56: needs ε > 0.56, found by growth.
        let f = cholesky(&not_pd(), CholeskyPolicy::JITTER, Quantity::StateCovariance).unwrap();
        let Repair::Jitter { added } = f.repair else {
            panic!()
        };
        assert!(added > 0.56, "{added}");
        // Too few tries -> error.
        let short = CholeskyPolicy::Jitter {
            initial: 1e-12,
            growth: 2.0,
            max_tries: 3,
        };
        assert!(cholesky(&not_pd(), short, Quantity::StateCovariance).is_err());
    }

    #[test]
    fn nearest_spd_is_the_higham_projection() {
        let a = not_pd();
        let f = cholesky(&a, CholeskyPolicy::NEAREST_SPD, Quantity::StateCovariance).unwrap();
        assert_eq!(f.repair, Repair::NearestSpd);
        let eig_a = a.symmetric_eigen();
        let eig_m = f.matrix.symmetric_eigen();
        let mut ea: std::vec::Vec<f64> = eig_a.eigenvalues.iter().copied().collect();
        let mut em: std::vec::Vec<f64> = eig_m.eigenvalues.iter().copied().collect();
        ea.sort_by(f64::total_cmp);
        em.sort_by(f64::total_cmp);
        // Positive eigenvalues preserved, negative one clipped to the floor.
        assert_relative_eq!(em[1], ea[1], epsilon = 1e-9);
        assert_relative_eq!(em[2], ea[2], epsilon = 1e-9);
        assert!(em[0] > 0.0 && em[0] < 1e-9);
        // Distance equals |negative eigenvalue| (Frobenius optimality).
        assert_relative_eq!((f.matrix - a).norm(), -ea[0], epsilon = 1e-9);
    }

    #[test]
    fn update_and_downdate_round_trip() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let mut l = a.cholesky().unwrap().l();
        let v = Vector3::new(0.3, -1.0, 0.7);
        chol_update(&mut l, &v);
        assert_relative_eq!(l * l.transpose(), a + v * v.transpose(), epsilon = 1e-12);
        assert!(chol_downdate(&mut l, &v));
        assert_relative_eq!(l * l.transpose(), a, epsilon = 1e-12);
        let before = l;
        assert!(!chol_downdate(&mut l, &Vector3::new(10.0, 0.0, 0.0)));
        assert_eq!(l, before, "failed downdate must not modify L");
        // From zero: a sequence of updates is a QR of the stacked rows.
        let mut z = Matrix3::zeros();
        for c in 0..3 {
            chol_update(&mut z, &a.cholesky().unwrap().l().column(c).into_owned());
        }
        assert_relative_eq!(z * z.transpose(), a, epsilon = 1e-12);
    }

    #[test]
    fn positive_definite_iff_the_eigenvalues_are_positive() {
        // Against nalgebra's symmetric eigen decomposition (an independent
        // algorithm), away from the boundary where rounding decides.
        let (mut checked, mut definite) = (0, 0);
        for seed in 0..200_u32 {
            let b = SMatrix::<f64, 5, 5>::from_fn(|i, j| {
                (f64::from(seed) * 0.73 + (5 * i + 2 * j) as f64 * 1.37).sin()
            });
            let shift = f64::from(seed % 9) * 0.5 - 2.0;
            let a = b * b.transpose() + SMatrix::<f64, 5, 5>::identity() * shift;
            let lmin = a.symmetric_eigen().eigenvalues.min();
            if lmin.abs() < 1e-6 {
                continue;
            }
            assert_eq!(
                is_positive_definite(&a),
                lmin > 0.0,
                "seed {seed}: λmin = {lmin}"
            );
            checked += 1;
            definite += usize::from(lmin > 0.0);
        }
        // Both verdicts occur.
        assert!(
            checked > 150 && definite > 20 && checked - definite > 20,
            "{checked} checked, {definite} definite"
        );
        let mut nan = SMatrix::<f64, 5, 5>::identity();
        nan[(3, 1)] = f64::NAN;
        assert!(!is_positive_definite(&nan));
    }

    #[test]
    fn psd_sqrt_handles_singular() {
        let v = Vector3::new(1.0, 0.0, 1.0);
        let s = v * v.transpose();
        let r = psd_sqrt(&s, Quantity::ProcessNoise).unwrap();
        assert_relative_eq!(r * r.transpose(), s, epsilon = 1e-12);
        assert!(psd_sqrt(&not_pd(), Quantity::ProcessNoise).is_err());
        assert!(check_psd(&Matrix3::zeros(), Quantity::ProcessNoise).is_ok());
        assert!(check_psd(&not_pd(), Quantity::ProcessNoise).is_err());
        let mut asym = Matrix3::identity();
        asym[(0, 1)] = 0.1;
        assert!(matches!(
            check_spd(&asym, Quantity::MeasurementNoise),
            Err(UkfError::NotSymmetric { .. })
        ));
    }

    #[test]
    fn jacobi_matches_nalgebra() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, -2.0);
        let (vals, vecs) = symmetric_eigen(&a);
        assert_relative_eq!(
            vecs * Matrix3::from_diagonal(&vals) * vecs.transpose(),
            a,
            epsilon = 1e-13
        );
        let mut ours: std::vec::Vec<f64> = vals.iter().copied().collect();
        let mut theirs: std::vec::Vec<f64> =
            a.symmetric_eigen().eigenvalues.iter().copied().collect();
        ours.sort_by(f64::total_cmp);
        theirs.sort_by(f64::total_cmp);
        for (o, t) in ours.iter().zip(&theirs) {
            assert_relative_eq!(o, t, epsilon = 1e-13);
        }
    }

    #[test]
    fn factor_solve_and_logdet() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let f = cholesky(&a, CholeskyPolicy::Fail, Quantity::StateCovariance).unwrap();
        let b = Vector3::new(1.0, 2.0, 3.0);
        assert_relative_eq!(a * f.solve(&b), b, epsilon = 1e-12);
        assert_relative_eq!(f.ln_det(), a.determinant().ln(), epsilon = 1e-12);
    }

    #[test]
    fn policy_validation() {
        assert!(CholeskyPolicy::JITTER.validate().is_ok());
        assert!(
            CholeskyPolicy::Jitter {
                initial: 0.0,
                growth: 10.0,
                max_tries: 3
            }
            .validate()
            .is_err()
        );
        assert!(
            CholeskyPolicy::Jitter {
                initial: 1e-9,
                growth: 1.0,
                max_tries: 3
            }
            .validate()
            .is_err()
        );
        assert!(
            CholeskyPolicy::NearestSpd { min_ratio: 2.0 }
                .validate()
                .is_err()
        );
    }
}
