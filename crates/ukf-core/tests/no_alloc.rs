//! predict + update allocate nothing: a counting global allocator proves it.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{PoseSelect, PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use nalgebra::SVector;
use ukf_core::SigmaFilter;
use ukf_core::{AdditiveNoise, AugmentedUkf, CholeskyPolicy, FilterOptions, SquareRootUkf, Ukf};

/// The heading rate sensor of the multi-rate steps: `θ` itself.
struct Heading;
impl ukf_core::Manifold<1> for Heading {}
impl ukf_core::MeasurementModel<6, 1, 2> for Heading {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(x[2])
    }
}

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<F: FnMut()>(mut f: F) -> usize {
    let before = ALLOCS.load(Ordering::SeqCst);
    f();
    ALLOCS.load(Ordering::SeqCst) - before
}

// One test function so no other test thread allocates concurrently.
#[test]
fn filter_steps_do_not_allocate() {
    let opts = FilterOptions {
        cholesky: CholeskyPolicy::NEAREST_SPD,
        ..FilterOptions::default()
    };
    let u = SVector::<f64, 2>::new(1.0, 0.3);
    let z = SVector::<f64, 3>::new(0.02, 0.01, 0.3);
    let mut add =
        Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x0(0.3), p0(), q(), r(), opts)
            .unwrap();
    let mut sr = SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(
        PoseSpace,
        x0(0.3),
        p0(),
        q(),
        r(),
        opts,
    )
    .unwrap();
    let mut aug = AugmentedUkf::<6, 3, 2, 6, 3, 15, 31, PoseSpace>::with_space(
        PoseSpace,
        x0(0.3),
        p0(),
        q(),
        r(),
        opts,
    )
    .unwrap();
    let n = count(|| {
        for _ in 0..100 {
            add.predict(&Unicycle, &u, 0.02).unwrap();
            add.update(&PoseSensor, &z, &u).unwrap();
            // The closed-form update of a selecting sensor.
            add.update(&PoseSelect, &z, &u).unwrap();
            sr.predict(&Unicycle, &u, 0.02).unwrap();
            sr.update(&PoseSensor, &z, &u).unwrap();
            aug.predict_noisy(&AdditiveNoise(Unicycle), &u, 0.02)
                .unwrap();
            aug.update_noisy(&AdditiveNoise(PoseSensor), &z, &u)
                .unwrap();
        }
    });
    assert_eq!(n, 0, "filter steps allocated {n} times");
    // Every filter through the trait, with a second sensor at its own rate
    // and the posterior spread the residual-based schemes ask for.
    let mut gyro = ukf_core::Sensor::<6, 1>::new(nalgebra::SMatrix::identity() * 1e-3).unwrap();
    fn steps<F: SigmaFilter<6, 3, 2>>(
        f: &mut F,
        gyro: &mut ukf_core::Sensor<6, 1>,
        u: &SVector<f64, 2>,
        z: &SVector<f64, 3>,
    ) {
        for k in 0..50 {
            f.predict(&Unicycle, u, 0.02).unwrap();
            f.update(&PoseSensor, z, u).unwrap();
            let w = (k % 3 == 0).then(|| SVector::<f64, 1>::new(0.3));
            f.update_sensor(gyro, &Heading, w.as_ref(), u).unwrap();
            f.measurement_spread(&PoseSensor, u).unwrap();
        }
    }
    let n = count(|| {
        steps(&mut add, &mut gyro, &u, &z);
        steps(&mut sr, &mut gyro, &u, &z);
        steps(&mut aug, &mut gyro, &u, &z);
    });
    assert_eq!(n, 0, "trait steps allocated {n} times");
    // The dynamic filter: everything is allocated in `new`; at n = 6 and
    // n = 60 the steps allocate nothing.
    {
        use ukf_core::dynamic::{
            DynAngles, DynEuclidean, DynManifold, DynMeasurementModel, DynProcessModel, DynUkf,
            StaticModel,
        };
        struct Pose;
        impl DynManifold for Pose {
            fn residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
                DynAngles(&[2]).residual(a, b, out)
            }
        }
        impl DynMeasurementModel for Pose {
            fn measure(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
                StaticModel::<_, 6, 3, 2>(PoseSensor).measure(x, u, out)
            }
        }
        let f = StaticModel::<_, 6, 3, 2>(Unicycle);
        let fm = |m: &nalgebra::SMatrix<f64, 6, 6>| faer::Mat::from_fn(6, 6, |i, j| m[(i, j)]);
        let rm = faer::Mat::from_fn(3, 3, |i, j| r()[(i, j)]);
        let mut d = DynUkf::new(
            DynAngles(&[2]),
            x0(0.3).as_slice(),
            fm(&p0()),
            fm(&q()),
            rm,
            2,
            opts,
        )
        .unwrap();
        let n = count(|| {
            for _ in 0..100 {
                d.predict(&f, u.as_slice(), 0.02).unwrap();
                d.update(&Pose, z.as_slice(), u.as_slice()).unwrap();
            }
        });
        assert_eq!(n, 0, "dynamic n = 6 allocated {n} times");
        // Through `Fixed` with the extra sensor reserved up front.
        let mut d = DynUkf::new(
            DynAngles(&[2]),
            x0(0.3).as_slice(),
            fm(&p0()),
            fm(&q()),
            faer::Mat::from_fn(3, 3, |i, j| r()[(i, j)]),
            2,
            opts,
        )
        .unwrap();
        d.reserve_sensor(1);
        let mut fixed = ukf_core::dynamic::Fixed::<6, 3, 2, _>::new(d).unwrap();
        let n = count(|| steps(&mut fixed, &mut gyro, &u, &z));
        assert_eq!(n, 0, "dynamic through Fixed allocated {n} times");
        // n = 60: a chain of integrators, the first 30 measured.
        struct Chain;
        impl DynProcessModel for Chain {
            fn transition(&self, x: &[f64], _u: &[f64], dt: f64, out: &mut [f64]) {
                for i in 0..x.len() {
                    out[i] = x[i] + dt * x.get(i + 1).copied().unwrap_or(0.0).sin();
                }
            }
        }
        impl DynManifold for Chain {}
        impl DynMeasurementModel for Chain {
            fn measure(&self, x: &[f64], _u: &[f64], out: &mut [f64]) {
                out.copy_from_slice(&x[..out.len()]);
            }
        }
        let eye = |k: usize, v: f64| faer::Mat::from_fn(k, k, |i, j| if i == j { v } else { 0.0 });
        let mut big = DynUkf::new(
            DynEuclidean,
            &vec![0.1; 60],
            eye(60, 1.0),
            eye(60, 1e-3),
            eye(30, 0.1),
            1,
            opts,
        )
        .unwrap();
        let zz = vec![0.2; 30];
        let n = count(|| {
            for _ in 0..20 {
                big.predict(&Chain, &[0.0], 0.02).unwrap();
                big.update(&Chain, &zz, &[0.0]).unwrap();
            }
        });
        assert_eq!(n, 0, "dynamic n = 60 allocated {n} times");
    }
    // The unscented RTS smoother over a recorded pass: the Vec of steps is
    // the caller's; the backward pass allocates nothing.
    let mut pass = Vec::with_capacity(200);
    for _ in 0..200 {
        add.predict(&Unicycle, &u, 0.02).unwrap();
        add.update(&PoseSensor, &z, &u).unwrap();
        pass.push(ukf_core::RtsStep {
            mean: add.state(),
            cov: add.covariance(),
            u,
            dt: 0.02,
            q: add.process_noise(),
        });
    }
    let rts = ukf_core::UnscentedRts::<6, 13, _>::new(PoseSpace, opts).unwrap();
    let n = count(|| rts.smooth(&Unicycle, &mut pass).unwrap());
    assert_eq!(n, 0, "the smoother allocated {n} times");
    // The counter works: a Vec allocates.
    let n = count(|| {
        let v: Vec<u8> = Vec::with_capacity(16);
        std::hint::black_box(v);
    });
    assert_eq!(n, 1);
}
