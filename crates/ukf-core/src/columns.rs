//! Whole-column moves of the column-major point matrices: columns longer
//! than [`SHORT`] as contiguous slice copies (nalgebra's
//! `column(i).into_owned()` and `set_column` copy entry by entry through
//! strided indexing), shorter ones through nalgebra, whose fully unrolled
//! copy measured faster there. [`with_count`] hands loops over the points a
//! compile-time count when every slot is used.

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

/// Run `f` on `count.min(S)`, as the compile-time constant `S` when every
/// slot is in use (the usual case: a symmetric family fills its capacity).
/// Loops over a constant number of points unroll; the arithmetic, and so every
/// result bit, is the same on both branches (callgrind on the step_loop
/// example: the square-root step's QR 18,090 → 15,660 instructions).
/// `g` of each of the first `count` columns of `pts`, into the same columns
/// of `out` (columns past `count` are left as they are).
#[inline(always)]
pub(crate) fn map_columns<const D: usize, const E: usize, const S: usize>(
    pts: &SMatrix<f64, D, S>,
    count: usize,
    mut g: impl FnMut(&SVector<f64, D>) -> SVector<f64, E>,
    out: &mut SMatrix<f64, E, S>,
) {
    for i in 0..count.min(S) {
        put_column(out, i, &g(&column(pts, i)));
    }
}

#[inline(always)]
pub(crate) fn with_count<const S: usize, R>(count: usize, f: impl FnOnce(usize) -> R) -> R {
    if count >= S { f(S) } else { f(count) }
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

    #[test]
    fn long_columns_move_whole_through_slices() {
        // D = 10 > SHORT: the slice path, against nalgebra's own moves.
        let mut m = SMatrix::<f64, 10, 3>::from_fn(|i, j| (10 * j + i) as f64);
        let mut want = m;
        for j in 0..3 {
            assert_eq!(column(&m, j), m.column(j).into_owned());
        }
        let v = SVector::<f64, 10>::from_fn(|i, _| -(i as f64) - 0.5);
        put_column(&mut m, 1, &v);
        want.set_column(1, &v);
        assert_eq!(m, want);
    }
}
