//! Factorisations under a Cholesky policy, noise installation and the
//! symmetric product, on faer.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::chol::{CholeskyPolicy, PolicyMatrix, Repair, apply_policy};
use crate::error::{Quantity, UkfError};

use super::checks::{square, symmetric};

/// Scratch of the eigen decomposition of the nearest-SPD repair, and the
/// Cholesky's stack, for one dimension.
pub(crate) struct Eigen {
    pub(crate) a: Mat<f64>,
    pub(crate) v: Mat<f64>,
    pub(crate) buf: MemBuffer,
}

impl Eigen {
    pub(crate) fn new(d: usize) -> Self {
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            d,
            Par::Seq,
            Default::default(),
        );
        Self {
            a: Mat::zeros(d, d),
            v: Mat::zeros(d, d),
            buf: MemBuffer::new(req),
        }
    }
}

/// `dst = src` for matrices of one shape, a column at a time through
/// `copy_from_slice` (the platform's `memcpy`), where faer's `copy_from`
/// is an element loop; a strided `src` takes `copy_from`.
pub(crate) fn copy_mat(dst: &mut Mat<f64>, src: MatRef<'_, f64>) {
    for j in 0..src.ncols() {
        match src.col(j).try_as_col_major() {
            Some(c) => dst.col_as_slice_mut(j).copy_from_slice(c.as_slice()),
            None => return dst.copy_from(src),
        }
    }
}

/// Lower Cholesky of `a` into `l` (strict upper zeroed); false if not PD.
pub(crate) fn llt_into(a: MatRef<'_, f64>, l: &mut Mat<f64>, buf: &mut MemBuffer) -> bool {
    copy_mat(l, a);
    let ok = faer::linalg::cholesky::llt::factor::cholesky_in_place(
        l.as_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(buf),
        Default::default(),
    )
    .is_ok();
    let n = l.nrows();
    // The strict upper triangle, a column's head at a time (indexing entry
    // by entry cost about as much as the factorisation at n = 60).
    for j in 1..n {
        l.col_as_slice_mut(j)[..j].fill(0.0);
    }
    ok && (0..n).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0)
}

/// A faer matrix, its factor and the repair scratch, for [`apply_policy`].
pub(crate) struct FaerPolicy<'a> {
    pub(crate) a: &'a mut Mat<f64>,
    pub(crate) l: &'a mut Mat<f64>,
    pub(crate) eig: &'a mut Eigen,
}

impl PolicyMatrix for FaerPolicy<'_> {
    fn dim(&self) -> usize {
        self.a.nrows()
    }
    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[(i, j)]
    }
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[(i, j)] = v;
    }
    fn try_factor(&mut self) -> bool {
        llt_into(self.a.as_ref(), self.l, &mut self.eig.buf)
    }
    fn project_spd(&mut self, min_ratio: f64) {
        let n = self.a.nrows();
        let e = &mut *self.eig;
        e.a.copy_from(self.a.as_ref());
        crate::chol::jacobi_in_place(&mut e.a, &mut e.v, n);
        let lmax = (0..n)
            .map(|i| e.a[(i, i)])
            .fold(f64::MIN_POSITIVE, f64::max);
        let floor = min_ratio * lmax;
        // a = V diag(max(λ, floor)) Vᵀ without temporaries.
        for j in 0..n {
            for i in 0..n {
                let mut s = 0.0;
                for k in 0..n {
                    s += e.v[(i, k)] * e.a[(k, k)].max(floor) * e.v[(j, k)];
                }
                self.a[(i, j)] = s;
            }
        }
    }
}

/// Factorise `a` under `policy` into `l`; `a` holds the repaired matrix when
/// a repair happens.
pub(crate) fn factor(
    a: &mut Mat<f64>,
    l: &mut Mat<f64>,
    policy: CholeskyPolicy,
    what: Quantity,
    eig: &mut Eigen,
) -> Result<Repair, UkfError> {
    apply_policy(&mut FaerPolicy { a, l, eig }, policy, what)
}

/// Validate a noise matrix of dimension `d` (`pd`: positive definite, else
/// PSD) into `dst`, using `l` and `buf` as scratch.
pub(crate) fn install_noise(
    src: MatRef<'_, f64>,
    d: usize,
    pd: bool,
    what: Quantity,
    dst: &mut Mat<f64>,
    l: &mut Mat<f64>,
    eig: &mut Eigen,
) -> Result<(), UkfError> {
    square(src, d)?;
    symmetric(src, what)?;
    let t = &mut eig.a;
    t.copy_from(src);
    if !pd {
        let tau = (1e-12 * (0..d).map(|i| src[(i, i)].abs()).sum::<f64>() / d.max(1) as f64)
            .max(f64::MIN_POSITIVE);
        for i in 0..d {
            t[(i, i)] += tau;
        }
    }
    if !llt_into(t.as_ref(), l, &mut eig.buf) {
        return Err(UkfError::NotPositiveDefinite(what));
    }
    dst.copy_from(src);
    Ok(())
}

/// `dst (+)= alpha · lhs · rhs` for a product known to be symmetric: only
/// the lower triangle is computed (half the flops of a full GEMM), then
/// mirrored into the upper one.
pub(crate) fn lower_product(
    dst: &mut Mat<f64>,
    accum: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    matmul(
        dst.as_mut(),
        BlockStructure::TriangularLower,
        accum,
        lhs,
        BlockStructure::Rectangular,
        rhs,
        BlockStructure::Rectangular,
        alpha,
        Par::Seq,
    );
    mirror_lower(dst.as_mut());
}

/// The strict upper triangle of a square `a` set to its lower one's
/// transpose: the off-diagonal blocks as one transposed block copy, then
/// the two diagonal blocks in turn (entry-by-entry indexing below 16).
fn mirror_lower(a: MatMut<'_, f64>) {
    let n = a.nrows();
    if n <= 16 {
        let mut a = a;
        for j in 1..n {
            for i in 0..j {
                a[(i, j)] = a[(j, i)];
            }
        }
        return;
    }
    let k = n / 2;
    let (top_left, mut top_right, bottom_left, bottom_right) = a.split_at_mut(k, k);
    top_right.copy_from(bottom_left.as_ref().transpose());
    mirror_lower(top_left);
    mirror_lower(bottom_right);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn indefinite() -> Mat<f64> {
        // Eigenvalues ≈ 4.56, 1.0, −0.56 (as in `chol::tests`).
        let v = [[2.0, 1.0, 1.0], [1.0, 2.0, 2.0], [1.0, 2.0, 1.0]];
        Mat::from_fn(3, 3, |i, j| v[i][j])
    }

    #[test]
    fn copies_and_mirrors_are_entry_for_entry() {
        // Contiguous columns through memcpy, a transposed (strided) view
        // through faer's element copy.
        let a = Mat::from_fn(5, 5, |i, j| (10 * i + j) as f64);
        let mut d = Mat::<f64>::zeros(5, 5);
        copy_mat(&mut d, a.as_ref());
        assert!((0..5).all(|j| (0..5).all(|i| d[(i, j)] == a[(i, j)])));
        copy_mat(&mut d, a.transpose());
        assert!((0..5).all(|j| (0..5).all(|i| d[(i, j)] == a[(j, i)])));
        // The mirror of the lower triangle at sizes on both sides of the
        // recursion's leaf (16) and odd halves.
        for n in [1, 7, 16, 17, 40, 61] {
            let mut m = Mat::from_fn(n, n, |i, j| if i >= j { (i * n + j) as f64 } else { -1.0 });
            mirror_lower(m.as_mut());
            for j in 0..n {
                for i in 0..n {
                    let want = if i >= j {
                        (i * n + j) as f64
                    } else {
                        (j * n + i) as f64
                    };
                    assert_eq!(m[(i, j)], want, "n = {n}, ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn every_cholesky_policy_on_an_indefinite_matrix() {
        let mut eig = Eigen::new(3);
        let mut l = Mat::zeros(3, 3);
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::Fail,
            Quantity::InnovationCovariance,
            &mut eig,
        );
        assert_eq!(
            r,
            Err(UkfError::NotPositiveDefinite(
                Quantity::InnovationCovariance
            ))
        );
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::JITTER,
            Quantity::InnovationCovariance,
            &mut eig,
        )
        .unwrap();
        assert!(matches!(r, Repair::Jitter { added } if added > 0.56));
        let mut a = indefinite();
        let r = factor(
            &mut a,
            &mut l,
            CholeskyPolicy::NEAREST_SPD,
            Quantity::InnovationCovariance,
            &mut eig,
        )
        .unwrap();
        assert_eq!(r, Repair::NearestSpd);
        // L Lᵀ reproduces the repaired matrix, which is the Higham
        // projection: at Frobenius distance |λ_min| ≈ 0.56 from the input.
        let mut llt = Mat::<f64>::zeros(3, 3);
        faer::linalg::matmul::matmul(
            llt.as_mut(),
            Accum::Replace,
            l.as_ref(),
            l.transpose(),
            1.0,
            Par::Seq,
        );
        let (mut d2, mut e2) = (0.0, 0.0);
        let orig = indefinite();
        for j in 0..3 {
            for i in 0..3 {
                d2 += (llt[(i, j)] - a[(i, j)]).powi(2);
                e2 += (a[(i, j)] - orig[(i, j)]).powi(2);
            }
        }
        assert!(d2.sqrt() < 1e-9, "{d2}");
        let lmin = crate::chol::symmetric_eigen(&nalgebra::Matrix3::from_fn(|i, j| orig[(i, j)]))
            .0
            .min();
        assert!((e2.sqrt() + lmin).abs() < 1e-6, "{} vs {lmin}", e2.sqrt());
    }
}
