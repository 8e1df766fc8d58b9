//! Sequences of UKF steps on the paper's slip model with arbitrary f64
//! (NaN, ±∞, 1e300, subnormals, zero dt): predict, update and adapt. What
//! must hold: no panic; after a step that succeeds the state and covariance
//! are finite; after a step that fails the filter is unchanged (state,
//! covariance, Q and R, bit for bit).
#![no_main]

use libfuzzer_sys::fuzz_target;
use nalgebra::{SMatrix, SVector};
use ukf_adaptive::{AdaptOptions, CovarianceMatching};
use ukf_core::{FilterOptions, SigmaFilter, Ukf};
use wmr_slip::filter::{PoseSensor, SlipProcess, SlipStateSpace};
use wmr_slip::{Integrator, Robot};

/// Bytes to values: a tag byte picks a special value or the next 8 bytes.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn byte(&mut self) -> Option<u8> {
        let (b, rest) = self.0.split_first()?;
        self.0 = rest;
        Some(*b)
    }
    fn f64(&mut self) -> f64 {
        match self.byte().unwrap_or(0) % 10 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 1e300,
            4 => -1e300,
            5 => 5e-324,
            6 => 0.0,
            7 => f64::from(self.byte().unwrap_or(0)) / 16.0 - 8.0,
            _ => {
                let mut b = [0u8; 8];
                for x in &mut b {
                    *x = self.byte().unwrap_or(0);
                }
                f64::from_le_bytes(b)
            }
        }
    }
}

type Snapshot = (
    SVector<f64, 6>,
    SMatrix<f64, 6, 6>,
    SMatrix<f64, 6, 6>,
    SMatrix<f64, 3, 3>,
);

fn same(a: &Snapshot, b: &Snapshot) -> bool {
    let bits = |s: &[f64], t: &[f64]| s.iter().zip(t).all(|(x, y)| x.to_bits() == y.to_bits());
    bits(a.0.as_slice(), b.0.as_slice())
        && bits(a.1.as_slice(), b.1.as_slice())
        && bits(a.2.as_slice(), b.2.as_slice())
        && bits(a.3.as_slice(), b.3.as_slice())
}

fuzz_target!(|data: &[u8]| {
    let mut bytes = Bytes(data);
    let q = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from([2e-6, 2e-6, 2e-6, 1e-4, 1e-4, 1e-4]));
    let r = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from([4e-4, 4e-4, 1e-4]));
    let p0 = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from([1e-4, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2]));
    let Ok(mut f) = Ukf::<6, 3, 2, 13, _>::with_space(
        SlipStateSpace,
        SVector::zeros(),
        p0,
        q,
        r,
        FilterOptions::default(),
    ) else {
        return;
    };
    let Ok(mut adapter) = CovarianceMatching::<6, 3, 8>::new(4, q, r, AdaptOptions::default()) else {
        return;
    };
    let model = SlipProcess::paper(Robot::PAPER, Integrator::Euler);
    for _ in 0..64 {
        let Some(op) = bytes.byte() else {
            break;
        };
        let before: Snapshot = (
            f.state(),
            f.covariance(),
            f.process_noise(),
            f.measurement_noise(),
        );
        let ok = match op % 3 {
            0 => {
                let u = SVector::<f64, 2>::new(bytes.f64(), bytes.f64());
                let dt = bytes.f64();
                f.predict(&model, &u, dt).is_ok()
            }
            1 => {
                let z = SVector::<f64, 3>::new(bytes.f64(), bytes.f64(), bytes.f64());
                let u = SVector::<f64, 2>::new(bytes.f64(), bytes.f64());
                f.update(&PoseSensor, &z, &u).is_ok()
            }
            _ => ukf_adaptive::adapt_step(&mut f, &mut adapter, None).is_ok(),
        };
        let after: Snapshot = (
            f.state(),
            f.covariance(),
            f.process_noise(),
            f.measurement_noise(),
        );
        if ok {
            assert!(ukf_core::all_finite(after.0.as_slice()), "state {:?}", after.0);
            assert!(ukf_core::all_finite(after.1.as_slice()), "covariance {:?}", after.1);
        } else {
            assert!(same(&before, &after), "a failed step changed the filter (op {op})");
        }
    }
});
