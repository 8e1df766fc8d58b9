//! A fixed-capacity window of vectors with a running sum of outer products.

use nalgebra::{SMatrix, SVector};

use crate::error::AdaptError;

/// The last `len` vectors `eᵢ` (of at most `CAP`) and `Σ eᵢ eᵢᵀ` over them.
///
/// The running sum is updated in `O(D²)` per push and recomputed exactly
/// from the buffer every `len` pushes, or at once when a sample much larger
/// than the current sum leaves the window (a burst), so cancellation cannot
/// accumulate. No allocation.
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_adaptive::Window;
/// let mut w = Window::<1, 4>::new(2).unwrap();
/// for v in [1.0, 2.0, 3.0] {
///     w.push(&SVector::<f64, 1>::new(v));
/// }
/// assert_eq!(w.len(), 2);
/// assert_eq!(w.sum()[(0, 0)], 4.0 + 9.0);
/// assert_eq!(w.mean()[(0, 0)], 6.5);
/// ```
#[derive(Clone, Debug)]
pub struct Window<const D: usize, const CAP: usize> {
    buf: [SVector<f64, D>; CAP],
    cap: usize,
    head: usize,
    filled: usize,
    sum: SMatrix<f64, D, D>,
    since_exact: usize,
}

impl<const D: usize, const CAP: usize> Window<D, CAP> {
    /// A window holding the last `len` samples.
    ///
    /// # Errors
    ///
    /// [`AdaptError::ZeroWindow`] for `len = 0`, [`AdaptError::WindowTooLarge`]
    /// for `len > CAP`.
    pub fn new(len: usize) -> Result<Self, AdaptError> {
        if len == 0 {
            return Err(AdaptError::ZeroWindow);
        }
        if len > CAP {
            return Err(AdaptError::WindowTooLarge { len, capacity: CAP });
        }
        Ok(Self {
            buf: [SVector::zeros(); CAP],
            cap: len,
            head: 0,
            filled: 0,
            sum: SMatrix::zeros(),
            since_exact: 0,
        })
    }

    /// Configured length `L`.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Samples held (≤ `L`).
    pub fn len(&self) -> usize {
        self.filled
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.filled == 0
    }

    /// Whether `L` samples are held.
    pub fn is_full(&self) -> bool {
        self.filled == self.cap
    }

    /// Add a sample (the oldest leaves when full). The caller checks
    /// finiteness.
    pub fn push(&mut self, e: &SVector<f64, D>) {
        let mut exact = false;
        if self.filled == self.cap {
            let old = self.buf[self.head];
            let o2 = old.norm_squared();
            // Subtracting a sample that dominates the sum would leave its
            // rounding error (~1e-16 · |old|²) in what remains: recompute.
            let remaining = self.sum.trace() - o2;
            if o2 > 1e3 * remaining.max(f64::MIN_POSITIVE) {
                exact = true;
            }
            exchange(&mut self.sum, Some(&old), e);
        } else {
            self.filled += 1;
            exchange(&mut self.sum, None, e);
        }
        self.buf[self.head] = *e;
        // A wrap, not `% cap`: an integer division on every push.
        self.head += 1;
        if self.head == self.cap {
            self.head = 0;
        }
        self.since_exact += 1;
        if exact || self.since_exact >= self.cap {
            self.recompute();
        }
    }

    fn recompute(&mut self) {
        let mut s = SMatrix::<f64, D, D>::zeros();
        for e in &self.buf[..self.filled] {
            exchange(&mut s, None, e);
        }
        self.sum = s;
        self.since_exact = 0;
    }

    /// `Σ eᵢ eᵢᵀ` over the samples held.
    pub fn sum(&self) -> SMatrix<f64, D, D> {
        self.sum
    }

    /// `(1/len) Σ eᵢ eᵢᵀ` over the samples held (zero when empty). The
    /// sum is exactly symmetric, so each quotient is formed once, on the
    /// lower triangle, and mirrored: the bits of `sum / len`, with 15 of a
    /// 6 × 6 matrix's 36 divisions left out.
    pub fn mean(&self) -> SMatrix<f64, D, D> {
        let mut m = SMatrix::zeros();
        if self.filled == 0 {
            return m;
        }
        let n = self.filled as f64;
        for j in 0..D {
            for i in j..D {
                let v = self.sum[(i, j)] / n;
                (m[(i, j)], m[(j, i)]) = (v, v);
            }
        }
        m
    }

    /// Forget every sample.
    pub fn clear(&mut self) {
        self.head = 0;
        self.filled = 0;
        self.sum = SMatrix::zeros();
        self.since_exact = 0;
    }
}

/// `sum ← (sum − o oᵀ) + e eᵀ` (without `o`: `sum + e eᵀ`), each entry
/// rounded as `sum -= o * o.transpose(); sum += e * e.transpose()` rounds
/// it, on the lower triangle and mirrored. A product of two entries is the
/// same either way round, so a sum that starts symmetric (zero) stays
/// exactly symmetric, and the upper triangle's arithmetic would repeat the
/// lower's bit for bit.
#[inline]
fn exchange<const D: usize>(
    sum: &mut SMatrix<f64, D, D>,
    old: Option<&SVector<f64, D>>,
    e: &SVector<f64, D>,
) {
    for j in 0..D {
        for i in j..D {
            let mut s = sum[(i, j)];
            if let Some(o) = old {
                s -= o[i] * o[j];
            }
            s += e[i] * e[j];
            sum[(i, j)] = s;
            sum[(j, i)] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn running_sum_matches_exact_after_bursts() {
        let mut w = Window::<2, 16>::new(5).unwrap();
        let mut all = std::vec::Vec::new();
        for k in 0..40 {
            let scale = if k == 10 { 1e6 } else { 1.0 };
            let e = SVector::<f64, 2>::new((k as f64).sin() * scale, (k as f64 * 0.3).cos());
            w.push(&e);
            all.push(e);
            let mut exact = SMatrix::<f64, 2, 2>::zeros();
            for v in all.iter().rev().take(5) {
                exact += v * v.transpose();
            }
            assert_relative_eq!(w.sum(), exact, epsilon = 1e-9 * exact.norm().max(1.0));
        }
        assert!(matches!(
            Window::<2, 4>::new(0),
            Err(AdaptError::ZeroWindow)
        ));
        assert!(matches!(
            Window::<2, 4>::new(5),
            Err(AdaptError::WindowTooLarge {
                len: 5,
                capacity: 4
            })
        ));
    }

    proptest::proptest! {
        /// The running sum has the bits of nalgebra's outer products,
        /// `sum -= o * oᵀ; sum += e * eᵀ`, and of their exact sum at every
        /// recomputation (every `len` pushes, and after a burst), with
        /// signed zeros and samples whose products round; the mean has the
        /// bits of `sum / len`.
        #[test]
        fn running_sum_has_the_outer_products_bits(
            len in 1usize..7,
            samples in proptest::collection::vec(
                proptest::array::uniform3(proptest::prop_oneof![
                    4 => -3.0..3.0f64,
                    1 => proptest::strategy::Just(-0.0),
                    1 => proptest::strategy::Just(0.0),
                    1 => -3e4..3e4f64,
                ]),
                1..40,
            ),
        ) {
            let mut w = Window::<3, 8>::new(len).unwrap();
            // The samples by slot (the oldest is overwritten), which is the
            // order the exact sum adds them in.
            let (mut sum, mut held, mut since) = (SMatrix::<f64, 3, 3>::zeros(), Vec::new(), 0);
            for (k, v) in samples.iter().enumerate() {
                let e = SVector::<f64, 3>::from(*v);
                let mut exact = false;
                if held.len() == len {
                    let old: SVector<f64, 3> = held[k % len];
                    let o2 = old.norm_squared();
                    exact = o2 > 1e3 * (sum.trace() - o2).max(f64::MIN_POSITIVE);
                    sum -= old * old.transpose();
                    held[k % len] = e;
                } else {
                    held.push(e);
                }
                sum += e * e.transpose();
                since += 1;
                if exact || since >= len {
                    sum = SMatrix::zeros();
                    for h in &held {
                        sum += h * h.transpose();
                    }
                    since = 0;
                }
                w.push(&e);
                let bits = |m: SMatrix<f64, 3, 3>| m.map(f64::to_bits);
                proptest::prop_assert_eq!(bits(w.sum()), bits(sum));
                proptest::prop_assert_eq!(bits(w.mean()), bits(sum / held.len() as f64));
            }
        }
    }
}
