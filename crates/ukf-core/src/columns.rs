//! Whole-column moves of the column-major point matrices as contiguous
//! slice copies (nalgebra's `column(i).into_owned()` and `set_column` copy
//! entry by entry through strided indexing).

use nalgebra::{SMatrix, SVector};

/// Column `i` of `m` as an owned vector.
#[inline]
pub(crate) fn column<const D: usize, const S: usize>(
    m: &SMatrix<f64, D, S>,
    i: usize,
) -> SVector<f64, D> {
    if D <= SHORT {
        // Unrolled entry by entry, which LLVM schedules best for short columns.
        return m.column(i).into_owned();
    }
    let mut v = SVector::<f64, D>::zeros();
    v.as_mut_slice()
        .copy_from_slice(&m.as_slice()[i * D..(i + 1) * D]);
    v
}

/// The longest column [`column`] and [`put_column`] copy entry by entry (callgrind on the
/// step_loop example: the slice copy costs the n = 6 step 140 more
/// instructions and saves the n_a = 15 augmented step 12,650).
const SHORT: usize = 8;

/// Overwrite column `i` of `m` with `v`.
#[inline]
pub(crate) fn put_column<const D: usize, const S: usize>(
    m: &mut SMatrix<f64, D, S>,
    i: usize,
    v: &SVector<f64, D>,
) {
    if D <= SHORT {
        m.set_column(i, v);
        return;
    }
    m.as_mut_slice()[i * D..(i + 1) * D].copy_from_slice(v.as_slice());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_move_whole() {
        let mut m = SMatrix::<f64, 2, 3>::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        assert_eq!(column(&m, 1), m.column(1).into_owned());
        put_column(&mut m, 2, &SVector::<f64, 2>::new(-1.0, -2.0));
        assert_eq!(m, SMatrix::<f64, 2, 3>::new(1.0, 2.0, -1.0, 4.0, 5.0, -2.0));
    }
}
