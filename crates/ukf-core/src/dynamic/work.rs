//! Preallocated scratch: the state side's, the eigen repair's, and one
//! sensor dimension's.

use faer::{Accum, Mat, MatRef, Par};

use super::linalg::{Eigen, copy_mat, install_noise, lower_product};
use super::record::DynStepRecord;
use crate::error::{Quantity, UkfError};

/// The version of a noise matrix that a copy of it holds. `Q` and the own
/// sensor's `R` take a new stamp whenever they are installed, so a copy
/// still carrying the source's stamp is that matrix bit for bit and is not
/// made again: the record's `Q` and `R`, and the update's `R`, are copied
/// once per change instead of once per step (at n = 60, m = 30, two n × n
/// and two m × m copies a predict+update fewer). [`Stamp::NONE`] matches
/// nothing, so a copy carrying it is always made again.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Stamp(u64);

impl Stamp {
    /// A copy of no known version.
    pub(crate) const NONE: Stamp = Stamp(0);
}

/// Issues each installed matrix a stamp of its own.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Stamps(u64);

impl Stamps {
    /// A stamp not issued before.
    pub(crate) fn next(&mut self) -> Stamp {
        self.0 += 1;
        Stamp(self.0)
    }
}

/// `dst = src`, unless `dst` already holds `src` under `stamp`; `dst`
/// then carries `stamp`.
pub(crate) fn copy_stamped(
    (dst, held): (&mut Mat<f64>, &mut Stamp),
    (src, stamp): (MatRef<'_, f64>, Stamp),
) {
    if stamp == Stamp::NONE || *held != stamp {
        copy_mat(dst, src);
        *held = stamp;
    }
}

/// The state side's scratch (sizes n and the point count).
pub(crate) struct StateWork {
    pub(crate) l: Mat<f64>,
    pub(crate) pts: Mat<f64>,
    pub(crate) prop: Mat<f64>,
    pub(crate) dev: Mat<f64>,
    pub(crate) devw: Mat<f64>,
    pub(crate) pm: Mat<f64>,
    pub(crate) xm: Vec<f64>,
    pub(crate) dx: Vec<f64>,
    pub(crate) eig: Eigen,
}

impl StateWork {
    /// The scratch for state size `n` and `count` sigma points.
    pub(crate) fn new(n: usize, count: usize) -> Self {
        Self {
            l: Mat::zeros(n, n),
            pts: Mat::zeros(n, count),
            prop: Mat::zeros(n, count),
            dev: Mat::zeros(n, count),
            devw: Mat::zeros(n, count),
            pm: Mat::zeros(n, n),
            xm: vec![0.0; n],
            dx: vec![0.0; n],
            eig: Eigen::new(n),
        }
    }
}

/// One sensor dimension's scratch and record; `r` is the `R` of the update
/// in progress.
pub(crate) struct SensorWork {
    pub(crate) r: Mat<f64>,
    pub(crate) ly: Mat<f64>,
    pub(crate) zs: Mat<f64>,
    pub(crate) dz: Mat<f64>,
    pub(crate) pyy: Mat<f64>,
    pub(crate) spread: Mat<f64>,
    pub(crate) pxy: Mat<f64>,
    /// The gain `K` (n × m).
    pub(crate) k: Mat<f64>,
    /// `D` of the triangular cross covariance (m × n).
    pub(crate) d: Mat<f64>,
    pub(crate) pp: Mat<f64>,
    pub(crate) zm: Vec<f64>,
    pub(crate) nu: Vec<f64>,
    pub(crate) zp: Vec<f64>,
    pub(crate) xp: Vec<f64>,
    pub(crate) dx: Vec<f64>,
    pub(crate) eig: Eigen,
    pub(crate) record: DynStepRecord,
    /// The version of the noise `r` holds.
    pub(crate) r_stamp: Stamp,
    /// The versions of `Q` and `R` the record holds.
    pub(crate) record_stamps: (Stamp, Stamp),
}

impl SensorWork {
    pub(crate) fn new(n: usize, m: usize, count: usize) -> Self {
        let mut c = Self {
            r: Mat::zeros(m, m),
            ly: Mat::zeros(m, m),
            zs: Mat::zeros(m, count),
            dz: Mat::zeros(m, count),
            pyy: Mat::zeros(m, m),
            spread: Mat::zeros(m, m),
            pxy: Mat::zeros(n, m),
            k: Mat::zeros(n, m),
            d: Mat::zeros(m, n),
            pp: Mat::zeros(n, n),
            zm: vec![0.0; m],
            nu: vec![0.0; m],
            zp: vec![0.0; m],
            xp: vec![0.0; n],
            dx: vec![0.0; n],
            eig: Eigen::new(m),
            record: DynStepRecord::new(n, m),
            r_stamp: Stamp::NONE,
            record_stamps: (Stamp::NONE, Stamp::NONE),
        };
        // Touch the GEMM paths once with these shapes, so any lazily created
        // (thread-local) packing buffer of the matmul kernels is allocated
        // here and not in the first step.
        let devw = Mat::<f64>::zeros(n, count);
        lower_product(
            &mut c.pyy,
            Accum::Replace,
            c.zs.as_ref(),
            c.dz.transpose(),
            1.0,
        );
        lower_product(&mut c.pp, Accum::Add, c.pxy.as_ref(), c.k.transpose(), -1.0);
        {
            use faer::linalg::matmul::triangular::{BlockStructure, matmul};
            matmul(
                c.pxy.as_mut(),
                BlockStructure::Rectangular,
                Accum::Replace,
                c.pp.as_ref(),
                BlockStructure::TriangularLower,
                c.d.transpose(),
                BlockStructure::Rectangular,
                1.0,
                Par::Seq,
            );
        }
        faer::linalg::matmul::matmul(
            c.pxy.as_mut(),
            Accum::Replace,
            devw.as_ref(),
            c.dz.transpose(),
            1.0,
            Par::Seq,
        );
        c
    }
    pub(crate) fn dim(&self) -> usize {
        self.r.nrows()
    }

    /// Validate a per-call `R` into `r` under a new stamp from `stamps`;
    /// `r` carries no known stamp while it is written, and is unchanged on
    /// error.
    pub(crate) fn install_r(
        &mut self,
        r: MatRef<'_, f64>,
        stamps: &mut Stamps,
    ) -> Result<(), UkfError> {
        let (m, what) = (self.dim(), Quantity::MeasurementNoise);
        self.r_stamp = Stamp::NONE;
        install_noise(r, m, true, what, &mut self.r, &mut self.ly, &mut self.eig)?;
        self.r_stamp = stamps.next();
        Ok(())
    }
}

impl core::fmt::Debug for SensorWork {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SensorWork")
            .field("m", &self.dim())
            .finish_non_exhaustive()
    }
}
