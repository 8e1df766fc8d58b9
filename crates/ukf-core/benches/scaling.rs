//! One predict+update against the state size n (m = n/2): the static
//! `SMatrix` filter, the faer-backed `DynUkf`, and a nalgebra `DMatrix`
//! implementation of the same additive UKF as the baseline.
//!
//! `cargo bench -p ukf-core --bench scaling` (then `cargo xtask bench-plot`).
//!
//! Model: a chain `x'_i = x_i + dt·g(x_{i+1})`, measuring the first m
//! states. Group `ukf_scaling`: `g = sin` (libm's sine at every entry of
//! every point, the same cost in every backend); group
//! `ukf_scaling_rational`: `g(x) = x / (1 + x²)` (bounded like the sine, a
//! few flops), where the backends' linear algebra is what differs.

use criterion::{BenchmarkId, Criterion};
use faer::Mat;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use std::hint::black_box;
use ukf_core::SigmaFilter;
use ukf_core::dynamic::{DynEuclidean, DynManifold, DynMeasurementModel, DynProcessModel, DynUkf};
use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, Ukf};

const DT: f64 = 0.02;
const SIZES: [usize; 6] = [6, 12, 30, 60, 120, 240];

/// The nonlinearity of the chain.
trait Link: Copy {
    fn g(x: f64) -> f64;
}

/// `g = sin`.
#[derive(Clone, Copy)]
struct Sine;
impl Link for Sine {
    fn g(x: f64) -> f64 {
        x.sin()
    }
}

/// `g(x) = x / (1 + x²)`.
#[derive(Clone, Copy)]
struct Rational;
impl Link for Rational {
    fn g(x: f64) -> f64 {
        x / (1.0 + x * x)
    }
}

#[derive(Clone, Copy)]
struct Chain<L>(L);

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
struct DMatrixUkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    wm: Vec<f64>,
    wc: Vec<f64>,
    gamma: f64,
}

impl DMatrixUkf {
    fn new(n: usize, m: usize) -> Self {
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
    fn step<L: Link>(&mut self, z: &DVector<f64>) {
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
    }
}

macro_rules! static_bench {
    ($g:expr, $n:literal, $m:literal, $s:literal) => {{
        let mut f = Ukf::<$n, $m, 1, $s>::new(
            SVector::repeat(0.1),
            SMatrix::identity(),
            SMatrix::identity() * 1e-3,
            SMatrix::identity() * 0.1,
            FilterOptions::default(),
        )
        .unwrap();
        let u = SVector::<f64, 1>::zeros();
        let z = SVector::<f64, $m>::repeat(0.2);
        $g.bench_with_input(BenchmarkId::new("static", $n), &$n, |b, _| {
            b.iter(|| {
                f.predict(&Chain(Sine), &u, DT).unwrap();
                black_box(f.update(&Chain(Sine), black_box(&z), &u).unwrap().nis)
            })
        });
    }};
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("ukf_scaling");
    g.sample_size(20);
    static_bench!(g, 6, 3, 13);
    static_bench!(g, 12, 6, 25);
    static_bench!(g, 30, 15, 61);
    static_bench!(g, 60, 30, 121);
    static_bench!(g, 120, 60, 241);
    for n in SIZES {
        backends(&mut g, n, Chain(Sine));
    }
    g.finish();
    let mut g = c.benchmark_group("ukf_scaling_rational");
    g.sample_size(20);
    for n in [60, 120, 240] {
        backends(&mut g, n, Chain(Rational));
    }
    g.finish();
}

/// The faer and the `DMatrix` filter at size `n` on `model`.
fn backends<L: Link>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
    model: Chain<L>,
) {
    let m = n / 2;
    let eye = |k: usize, v: f64| Mat::from_fn(k, k, |i, j| if i == j { v } else { 0.0 });
    let mut f = DynUkf::new(
        DynEuclidean,
        &vec![0.1; n],
        eye(n, 1.0),
        eye(n, 1e-3),
        eye(m, 0.1),
        1,
        FilterOptions::default(),
    )
    .unwrap();
    let z = vec![0.2; m];
    g.bench_with_input(BenchmarkId::new("faer", n), &n, |b, _| {
        b.iter(|| {
            f.predict(&model, &[0.0], DT).unwrap();
            black_box(f.update(&model, black_box(&z), &[0.0]).unwrap().nis)
        })
    });
    let mut d = DMatrixUkf::new(n, m);
    let zd = DVector::from_element(m, 0.2);
    g.bench_with_input(BenchmarkId::new("nalgebra_dmatrix", n), &n, |b, _| {
        b.iter(|| d.step::<L>(black_box(&zd)))
    });
}

fn main() {
    // The static filter keeps N × (2N + 1) matrices on the stack: give the
    // benchmark thread room for n = 120.
    std::thread::Builder::new()
        .stack_size(512 << 20)
        .spawn(|| {
            let mut c = Criterion::default().configure_from_args();
            bench(&mut c);
            c.final_summary();
        })
        .expect("spawn the benchmark thread")
        .join()
        .expect("benchmark thread");
}
