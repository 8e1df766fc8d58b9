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
