//! The chain model of the scaling benchmark and the nalgebra `DMatrix`
//! baseline filter, shared by `benches/scaling.rs` and
//! `examples/dyn_loop.rs` (which counts their instructions).
//!
//! Model: a chain `x'_i = x_i + dt·g(x_{i+1})`, measuring the first m
//! states; `g = sin` ([`Sine`]) or `g(x) = x / (1 + x²)` ([`Rational`]).

use nalgebra::{DMatrix, DVector, SVector};
use ukf_core::dynamic::{DynManifold, DynMeasurementModel, DynProcessModel};
use ukf_core::{Manifold, MeasurementModel, ProcessModel};

pub const DT: f64 = 0.02;

/// The nonlinearity of the chain.
pub trait Link: Copy {
    fn g(x: f64) -> f64;
}

/// `g = sin`.
#[derive(Clone, Copy)]
pub struct Sine;
impl Link for Sine {
    fn g(x: f64) -> f64 {
        x.sin()
    }
}

/// `g(x) = x / (1 + x²)`.
#[derive(Clone, Copy)]
pub struct Rational;
impl Link for Rational {
    fn g(x: f64) -> f64 {
        x / (1.0 + x * x)
    }
}

#[derive(Clone, Copy)]
pub struct Chain<L>(pub L);

impl<const N: usize, L: Link> ProcessModel<N, 1> for Chain<L> {
    fn transition(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>, dt: f64) -> SVector<f64, N> {
        SVector::<f64, N>::from_fn(|i, _| x[i] + dt * if i + 1 < N { L::g(x[i + 1]) } else { 0.0 })
    }
}
// The measurement space is linear: the filters skip its hooks.
impl<const M: usize, L> Manifold<M> for Chain<L> {
    const LINEAR: bool = true;
}
impl<const N: usize, const M: usize, L> MeasurementModel<N, M, 1> for Chain<L> {
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>) -> SVector<f64, M> {
        SVector::<f64, M>::from_fn(|i, _| x[i])
    }
}
impl<L: Link> DynProcessModel for Chain<L> {
    fn transition(&self, x: &[f64], _u: &[f64], dt: f64, out: &mut [f64]) {
        let n = x.len();
        for i in 0..n {
            out[i] = x[i] + dt * if i + 1 < n { L::g(x[i + 1]) } else { 0.0 };
        }
    }
}
impl<L> DynManifold for Chain<L> {}
impl<L> DynMeasurementModel for Chain<L> {
    fn measure(&self, x: &[f64], _u: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&x[..out.len()]);
    }
}

/// The same additive UKF (paper weights, redraw) on nalgebra `DMatrix`:
/// the straightforward dynamic implementation, allocating per step.
pub struct DMatrixUkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    wm: Vec<f64>,
    wc: Vec<f64>,
    gamma: f64,
}

impl DMatrixUkf {
    pub fn new(n: usize, m: usize) -> Self {
        let count = 2 * n + 1;
        let c = n as f64; // α = 1, κ = 0: n + λ = n
        let mut wm = vec![1.0 / (2.0 * c); count];
        let mut wc = wm.clone();
        wm[0] = 0.0;
        wc[0] = 2.0;
        Self {
            x: DVector::from_element(n, 0.1),
            p: DMatrix::identity(n, n),
            q: DMatrix::identity(n, n) * 1e-3,
            r: DMatrix::identity(m, m) * 0.1,
            wm,
            wc,
            gamma: c.sqrt(),
        }
    }
    fn points(&self) -> DMatrix<f64> {
        let n = self.x.len();
        let l = self.p.clone().cholesky().expect("PD").l();
        let mut pts = DMatrix::zeros(n, 2 * n + 1);
        pts.set_column(0, &self.x);
        for k in 0..n {
            pts.set_column(1 + k, &(&self.x + l.column(k) * self.gamma));
            pts.set_column(1 + n + k, &(&self.x - l.column(k) * self.gamma));
        }
        pts
    }
    /// One predict+update; the first state of the posterior.
    pub fn step<L: Link>(&mut self, z: &DVector<f64>) -> f64 {
        let n = self.x.len();
        let m = z.len();
        let pts = self.points();
        let mut prop = DMatrix::zeros(n, pts.ncols());
        for j in 0..pts.ncols() {
            for i in 0..n {
                prop[(i, j)] = pts[(i, j)]
                    + DT * if i + 1 < n {
                        L::g(pts[(i + 1, j)])
                    } else {
                        0.0
                    };
            }
        }
        let xm = &prop * DVector::from_vec(self.wm.clone());
        let dev = DMatrix::from_fn(n, prop.ncols(), |i, j| prop[(i, j)] - xm[i]);
        let devw = DMatrix::from_fn(n, prop.ncols(), |i, j| dev[(i, j)] * self.wc[j]);
        self.p = &devw * dev.transpose() + &self.q;
        self.x = xm;
        let pts = self.points();
        let zs = pts.rows(0, m).into_owned();
        let zm = &zs * DVector::from_vec(self.wm.clone());
        let dz = DMatrix::from_fn(m, zs.ncols(), |i, j| zs[(i, j)] - zm[i]);
        let dzw = DMatrix::from_fn(m, zs.ncols(), |i, j| dz[(i, j)] * self.wc[j]);
        let dx = DMatrix::from_fn(n, pts.ncols(), |i, j| {
            (pts[(i, j)] - self.x[i]) * self.wc[j]
        });
        let pyy = &dzw * dz.transpose() + &self.r;
        let pxy = &dx * dz.transpose();
        let ch = pyy.cholesky().expect("PD");
        let kt = ch.solve(&pxy.transpose());
        self.x += kt.transpose() * (z - zm);
        self.p -= &pxy * &kt;
        self.x[0]
    }
}
