//! Steps of the scaling benchmark's chain model (`benches/chain`) on the
//! faer-backed `DynUkf` and on the nalgebra `DMatrix` baseline, for
//! instruction counts and times: `cargo run --release -p ukf-core --example
//! dyn_loop -- <steps> <backend>_<link>_<n>`, e.g. `faer_sine_60` or
//! `dmatrix_rational_120` (`cargo xtask callgrind` runs it under valgrind).
//! Both backends run the same additive UKF (paper weights, redraw) with
//! m = n/2 from the same start, so their checksums agree to rounding.

#[path = "../benches/chain/mod.rs"]
mod chain;

use chain::{Chain, DMatrixUkf, DT, Link, Rational, Sine};
use faer::Mat;
use nalgebra::DVector;
use ukf_core::FilterOptions;
use ukf_core::dynamic::{DynEuclidean, DynUkf};

/// `steps` predict+update steps of the faer filter; the sum of the
/// posterior's first state.
fn faer<L: Link>(link: L, n: usize, steps: usize) -> f64 {
    let m = n / 2;
    let eye = |k: usize, v: f64| Mat::from_fn(k, k, |i, j| if i == j { v } else { 0.0 });
    let opts = FilterOptions::default();
    let (p, q, r) = (eye(n, 1.0), eye(n, 1e-3), eye(m, 0.1));
    let mut f = DynUkf::new(DynEuclidean, &vec![0.1; n], p, q, r, 1, opts).expect("filter");
    let (z, model) = (vec![0.2; m], Chain(link));
    let mut acc = 0.0;
    for _ in 0..steps {
        f.predict(&model, &[0.0], DT).expect("predict");
        acc += f.update(&model, &z, &[0.0]).expect("update").posterior_mean[0];
    }
    acc
}

/// The same on the `DMatrix` baseline; the sum of its first state.
fn dmatrix<L: Link>(n: usize, steps: usize) -> f64 {
    let mut d = DMatrixUkf::new(n, n / 2);
    let z = DVector::from_element(n / 2, 0.2);
    let mut acc = 0.0;
    for _ in 0..steps {
        acc += d.step::<L>(&z);
    }
    acc
}

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let case = args.next().unwrap_or_else(|| "faer_sine_60".into());
    let parts: Vec<&str> = case.split('_').collect();
    let n = parts.get(2).and_then(|s| s.parse::<usize>().ok());
    let t = std::time::Instant::now();
    let acc = match (parts.first(), parts.get(1), n) {
        (Some(&"faer"), Some(&"sine"), Some(n)) if n >= 2 => faer(Sine, n, steps),
        (Some(&"faer"), Some(&"rational"), Some(n)) if n >= 2 => faer(Rational, n, steps),
        (Some(&"dmatrix"), Some(&"sine"), Some(n)) if n >= 2 => dmatrix::<Sine>(n, steps),
        (Some(&"dmatrix"), Some(&"rational"), Some(n)) if n >= 2 => dmatrix::<Rational>(n, steps),
        _ => {
            eprintln!("unknown case `{case}` (<faer|dmatrix>_<sine|rational>_<n ≥ 2>)");
            std::process::exit(2);
        }
    };
    let el = t.elapsed();
    println!(
        "{case}: {steps} steps, {:.3} µs/step (checksum {acc})",
        el.as_secs_f64() * 1e6 / steps.max(1) as f64
    );
}
