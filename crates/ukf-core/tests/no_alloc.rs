//! predict + update allocate nothing: a counting global allocator proves it.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use nalgebra::SVector;
use ukf_core::{AdditiveNoise, AugmentedUkf, CholeskyPolicy, FilterOptions, SquareRootUkf, Ukf};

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
            sr.predict(&Unicycle, &u, 0.02).unwrap();
            sr.update(&PoseSensor, &z, &u).unwrap();
            aug.predict(&AdditiveNoise(Unicycle), &u, 0.02).unwrap();
            aug.update(&AdditiveNoise(PoseSensor), &z, &u).unwrap();
        }
    });
    assert_eq!(n, 0, "filter steps allocated {n} times");
    // The counter works: a Vec allocates.
    let n = count(|| {
        let v: Vec<u8> = Vec::with_capacity(16);
        std::hint::black_box(v);
    });
    assert_eq!(n, 1);
}
