//! Input checks on slices and faer matrices.

use faer::MatRef;

use crate::error::{Quantity, UkfError};

pub(crate) fn finite(v: &[f64], what: Quantity) -> Result<(), UkfError> {
    if crate::all_finite(v) {
        Ok(())
    } else {
        Err(UkfError::NonFinite(what))
    }
}

/// Every entry finite, column by column (a column of an owned faer matrix
/// is contiguous; a strided view falls back to indexing).
pub(crate) fn finite_mat(a: MatRef<'_, f64>, what: Quantity) -> Result<(), UkfError> {
    for j in 0..a.ncols() {
        let col = a.col(j);
        let ok = match col.try_as_col_major() {
            Some(c) => crate::all_finite(c.as_slice()),
            None => (0..a.nrows()).all(|i| a[(i, j)].is_finite()),
        };
        if !ok {
            return Err(UkfError::NonFinite(what));
        }
    }
    Ok(())
}

/// Every entry of a matrix whose strict upper triangle mirrors its lower
/// one (the covariances the filter forms, [`super::linalg::lower_product`])
/// finite: the lower triangle is checked, each column from its diagonal
/// entry on, half the entries of [`finite_mat`] for the same verdict.
pub(crate) fn finite_mirrored(a: &faer::Mat<f64>, what: Quantity) -> Result<(), UkfError> {
    for j in 0..a.ncols() {
        if !crate::all_finite(&a.col_as_slice(j)[j.min(a.nrows())..]) {
            return Err(UkfError::NonFinite(what));
        }
    }
    Ok(())
}

pub(crate) fn symmetric(a: MatRef<'_, f64>, what: Quantity) -> Result<(), UkfError> {
    finite_mat(a, what)?;
    let (mut worst, mut big) = (0.0_f64, 1.0_f64);
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            worst = worst.max((a[(i, j)] - a[(j, i)]).abs());
            big = big.max(a[(i, j)].abs());
        }
    }
    if worst / big > 1e-9 {
        return Err(UkfError::NotSymmetric {
            what,
            asymmetry: worst / big,
        });
    }
    Ok(())
}

pub(crate) fn square(a: MatRef<'_, f64>, d: usize) -> Result<(), UkfError> {
    if a.nrows() != d || a.ncols() != d {
        return Err(UkfError::DimensionMismatch {
            expected: d,
            found: if a.nrows() != d { a.nrows() } else { a.ncols() },
        });
    }
    Ok(())
}

pub(crate) fn length(v: &[f64], d: usize) -> Result<(), UkfError> {
    if v.len() != d {
        return Err(UkfError::DimensionMismatch {
            expected: d,
            found: v.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// On mirrored matrices the lower triangle gives `finite_mat`'s verdict
    /// for every position of a NaN or an infinity, at sizes around the
    /// four-chain blocks of `all_finite`.
    #[test]
    fn the_lower_triangle_gives_the_whole_matrix_verdict_when_mirrored() {
        let what = Quantity::StateCovariance;
        for n in [1, 2, 5, 8, 9, 17] {
            let clean = Mat::<f64>::from_fn(n, n, |i, j| 1.0 + (i.max(j) * 3 + i.min(j)) as f64);
            assert!(finite_mirrored(&clean, what).is_ok());
            for (i, j) in (0..n).flat_map(|i| (0..=i).map(move |j| (i, j))) {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut a = clean.clone();
                    (a[(i, j)], a[(j, i)]) = (bad, bad);
                    assert!(finite_mat(a.as_ref(), what).is_err());
                    assert_eq!(finite_mirrored(&a, what), Err(UkfError::NonFinite(what)));
                }
            }
        }
    }
}
