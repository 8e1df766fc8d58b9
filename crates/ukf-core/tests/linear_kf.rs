//! On a linear-Gaussian model every UKF form must equal an independently
//! written Kalman filter (to 1e-9 over 200 steps).

use approx::assert_relative_eq;
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use ukf_core::SigmaFilter;
use ukf_core::{
    AdditiveNoise, AugmentedUkf, FactorOrder, FilterOptions, Manifold, MeasurementModel,
    ProcessModel, SigmaFamily, SigmaRedraw, SquareRootUkf, Ukf,
};

const N: usize = 4;
const M: usize = 2;
const U: usize = 1;

#[derive(Clone, Copy)]
struct Linear {
    f: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, U>,
    h: SMatrix<f64, M, N>,
    d: SMatrix<f64, M, U>,
}
impl Manifold<M> for Linear {}
impl ProcessModel<N, U> for Linear {
    fn transition(&self, x: &SVector<f64, N>, u: &SVector<f64, U>, _dt: f64) -> SVector<f64, N> {
        self.f * x + self.b * u
    }
}
impl MeasurementModel<N, M, U> for Linear {
    fn measure(&self, x: &SVector<f64, N>, u: &SVector<f64, U>) -> SVector<f64, M> {
        self.h * x + self.d * u
    }
}

/// Textbook Kalman filter, written without any ukf-core code.
struct Kf {
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
}
impl Kf {
    fn step(
        &mut self,
        m: &Linear,
        q: &SMatrix<f64, N, N>,
        r: &SMatrix<f64, M, M>,
        u: &SVector<f64, U>,
        z: &SVector<f64, M>,
    ) {
        let x = m.f * self.x + m.b * u;
        let p = m.f * self.p * m.f.transpose() + q;
        let s = m.h * p * m.h.transpose() + r;
        let k = p * m.h.transpose() * s.try_inverse().unwrap();
        self.x = x + k * (z - m.h * x - m.d * u);
        let i_kh = SMatrix::<f64, N, N>::identity() - k * m.h;
        // Joseph form: independent of the UKF's P - K S Kᵀ.
        self.p = i_kh * p * i_kh.transpose() + k * r * k.transpose();
    }
}

fn model() -> Linear {
    let dt = 0.1;
    Linear {
        f: SMatrix::<f64, N, N>::new(
            1.0, dt, 0.0, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, dt, //
            0.02, 0.0, -0.05, 0.98,
        ),
        b: SMatrix::<f64, N, U>::new(0.0, dt, 0.0, 0.5 * dt),
        h: SMatrix::<f64, M, N>::new(1.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0, 0.1),
        d: SMatrix::<f64, M, U>::new(0.0, 0.2),
    }
}

fn noises() -> (SMatrix<f64, N, N>, SMatrix<f64, M, M>, SMatrix<f64, N, N>) {
    let a = SMatrix::<f64, N, N>::new(
        0.1, 0.0, 0.0, 0.0, 0.02, 0.2, 0.0, 0.0, 0.0, 0.01, 0.1, 0.0, 0.01, 0.0, 0.03, 0.15,
    );
    let q = a * a.transpose();
    let r = SMatrix::<f64, M, M>::new(0.3, 0.05, 0.05, 0.2);
    let p0 = SMatrix::<f64, N, N>::identity() * 2.0;
    (q, r, p0)
}

fn data(seed: u64) -> Vec<(SVector<f64, U>, SVector<f64, M>)> {
    let m = model();
    let (q, r, _) = noises();
    let lq = q.cholesky().unwrap().l();
    let lr = r.cholesky().unwrap().l();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut x = SVector::<f64, N>::new(1.0, -0.5, 0.3, 0.0);
    (0..200)
        .map(|k| {
            let u = SVector::<f64, U>::new((k as f64 * 0.05).sin());
            x = m.f * x + m.b * u + lq * SVector::<f64, N>::from_fn(|_, _| g());
            let z = m.h * x + m.d * u + lr * SVector::<f64, M>::from_fn(|_, _| g());
            (u, z)
        })
        .collect()
}

fn families() -> Vec<SigmaFamily> {
    vec![
        SigmaFamily::PAPER,
        SigmaFamily::MerweScaled {
            alpha: 0.5,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaFamily::Julier {
            kappa: 3.0 - N as f64,
        },
        SigmaFamily::Simplex,
        SigmaFamily::SphericalCubature,
    ]
}

#[test]
fn additive_ukf_equals_kalman_filter() {
    let m = model();
    let (q, r, p0) = noises();
    for (family, factor) in families()
        .into_iter()
        .flat_map(|f| [(f, FactorOrder::Sequential), (f, FactorOrder::Pipelined)])
    {
        let opts = FilterOptions {
            family,
            factor,
            ..FilterOptions::default()
        };
        let mut ukf = Ukf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, opts).unwrap();
        let mut kf = Kf {
            x: SVector::zeros(),
            p: p0,
        };
        for (u, z) in data(7) {
            ukf.predict(&m, &u, 0.1).unwrap();
            ukf.update(&m, &z, &u).unwrap();
            kf.step(&m, &q, &r, &u, &z);
            assert_relative_eq!(ukf.state(), kf.x, epsilon = 1e-9);
            assert_relative_eq!(ukf.covariance(), kf.p, epsilon = 1e-9);
        }
    }
}

#[test]
fn augmented_ukf_equals_kalman_filter_with_and_without_redraw() {
    let m = AdditiveNoise(model());
    let (q, r, p0) = noises();
    for (redraw, factor) in [
        (SigmaRedraw::Redraw, FactorOrder::Sequential),
        (SigmaRedraw::Reuse, FactorOrder::Sequential),
        (SigmaRedraw::Redraw, FactorOrder::Pipelined),
    ] {
        for family in families() {
            let opts = FilterOptions {
                family,
                redraw,
                factor,
                ..FilterOptions::default()
            };
            // NA = 4 + 4 + 2 = 10, S = 21.
            let mut ukf =
                AugmentedUkf::<N, M, U, N, M, 10, 21>::new(SVector::zeros(), p0, q, r, opts)
                    .unwrap();
            let mut kf = Kf {
                x: SVector::zeros(),
                p: p0,
            };
            for (u, z) in data(11) {
                ukf.predict_noisy(&m, &u, 0.1).unwrap();
                ukf.update_noisy(&m, &z, &u).unwrap();
                kf.step(&m.0, &q, &r, &u, &z);
                assert_relative_eq!(ukf.state(), kf.x, epsilon = 1e-9);
                assert_relative_eq!(ukf.covariance(), kf.p, epsilon = 1e-9);
            }
        }
    }
}

#[test]
fn square_root_ukf_equals_kalman_filter() {
    let m = model();
    let (q, r, p0) = noises();
    for family in families() {
        let opts = FilterOptions {
            family,
            ..FilterOptions::default()
        };
        let mut ukf = SquareRootUkf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, opts).unwrap();
        let mut kf = Kf {
            x: SVector::zeros(),
            p: p0,
        };
        for (u, z) in data(13) {
            ukf.predict(&m, &u, 0.1).unwrap();
            let rec = *ukf.update(&m, &z, &u).unwrap();
            kf.step(&m, &q, &r, &u, &z);
            assert_relative_eq!(ukf.state(), kf.x, epsilon = 1e-9);
            assert_relative_eq!(ukf.covariance(), kf.p, epsilon = 1e-9);
            assert_relative_eq!(rec.posterior_cov, kf.p, epsilon = 1e-9);
            // S stays lower triangular.
            let s = ukf.sqrt_covariance();
            for i in 0..N {
                for j in (i + 1)..N {
                    assert_eq!(s[(i, j)], 0.0);
                }
            }
        }
    }
}

#[test]
fn negative_centre_weight_square_root_still_matches() {
    // Julier with κ = -1 at n = 4 has W0 = -1/3 < 0: exercises the downdate path.
    let m = model();
    let (q, r, p0) = noises();
    let opts = FilterOptions {
        family: SigmaFamily::Julier { kappa: -1.0 },
        ..FilterOptions::default()
    };
    let mut ukf = SquareRootUkf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, opts).unwrap();
    assert!(
        ukf_core::SigmaFamily::Julier { kappa: -1.0 }
            .weights::<9>(N)
            .unwrap()
            .cov[0]
            < 0.0
    );
    let mut kf = Kf {
        x: SVector::zeros(),
        p: p0,
    };
    for (u, z) in data(17) {
        ukf.predict(&m, &u, 0.1).unwrap();
        ukf.update(&m, &z, &u).unwrap();
        kf.step(&m, &q, &r, &u, &z);
    }
    assert_relative_eq!(ukf.state(), kf.x, epsilon = 1e-9);
    assert_relative_eq!(ukf.covariance(), kf.p, epsilon = 1e-9);
}

#[test]
fn reusing_points_in_the_additive_form_is_not_the_kalman_filter() {
    // Documents why Redraw is the default: without it P_xy misses Q.
    let m = model();
    let (q, r, p0) = noises();
    let opts = FilterOptions {
        redraw: SigmaRedraw::Reuse,
        ..FilterOptions::default()
    };
    let mut ukf = Ukf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, opts).unwrap();
    let mut kf = Kf {
        x: SVector::zeros(),
        p: p0,
    };
    let mut worst = 0.0_f64;
    for (u, z) in data(7) {
        ukf.predict(&m, &u, 0.1).unwrap();
        ukf.update(&m, &z, &u).unwrap();
        kf.step(&m, &q, &r, &u, &z);
        worst = worst.max((ukf.covariance() - kf.p).norm());
    }
    assert!(worst > 1e-3, "reuse unexpectedly matched the KF: {worst}");
}

#[test]
fn consistency_measures_match_closed_form() {
    // NIS and log-likelihood of the first update against the KF's S and ν.
    let m = model();
    let (q, r, p0) = noises();
    let mut ukf =
        Ukf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, FilterOptions::default()).unwrap();
    let (u, z) = data(3)[0];
    ukf.predict(&m, &u, 0.1).unwrap();
    let rec = *ukf.update(&m, &z, &u).unwrap();
    let p = m.f * p0 * m.f.transpose() + q;
    let s = m.h * p * m.h.transpose() + r;
    // x⁻ = F·0 + B u, so ν = z − H B u − D u.
    let nu = z - m.h * (m.b * u) - m.d * u;
    let nis = (nu.transpose() * s.try_inverse().unwrap() * nu)[(0, 0)];
    let ll = -0.5 * (nis + (2.0 * std::f64::consts::PI).ln() * M as f64 + s.determinant().ln());
    assert_relative_eq!(rec.nis, nis, epsilon = 1e-10);
    assert_relative_eq!(rec.log_likelihood, ll, epsilon = 1e-10);
    assert_relative_eq!(rec.innovation, nu, epsilon = 1e-12);
    assert_relative_eq!(
        rec.measurement_spread,
        m.h * p * m.h.transpose(),
        epsilon = 1e-10
    );
    // NEES against a truth one standard deviation away along x0 is 1/P00.
    let mut truth = ukf.state();
    truth[0] += 1.0;
    let pinv = ukf.covariance().try_inverse().unwrap();
    assert_relative_eq!(ukf.nees(&truth).unwrap(), pinv[(0, 0)], epsilon = 1e-10);
}

/// A second sensor: one scalar, `z_b = c x + v`, `v ~ N(0, 0.05)`.
const K: usize = 1;
#[derive(Clone, Copy)]
struct Scalar {
    c: SMatrix<f64, K, N>,
}
impl Manifold<K> for Scalar {}
impl MeasurementModel<N, K, U> for Scalar {
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, U>) -> SVector<f64, K> {
        self.c * x
    }
}

/// The Kalman update of any linear sensor (Joseph form).
fn kf_update<const D: usize>(
    kf: &mut Kf,
    h: &SMatrix<f64, D, N>,
    offset: &SVector<f64, D>,
    r: &SMatrix<f64, D, D>,
    z: &SVector<f64, D>,
) {
    let s = h * kf.p * h.transpose() + r;
    let k = kf.p * h.transpose() * s.try_inverse().unwrap();
    kf.x += k * (z - h * kf.x - offset);
    let i_kh = SMatrix::<f64, N, N>::identity() - k * h;
    kf.p = i_kh * kf.p * i_kh.transpose() + k * r * k.transpose();
}

/// Odometry-like sensor A every step, sensor B every fifth step (and a
/// missing A every seventh), through `SigmaFilter` only; the Kalman filter
/// runs the same schedule.
fn two_rates<F: SigmaFilter<N, M, U>>(mut f: F, what: &str) {
    let m = model();
    let (q, r, p0) = noises();
    let b = Scalar {
        c: SMatrix::<f64, K, N>::new(0.0, 1.0, 0.0, 0.5),
    };
    let rb = SMatrix::<f64, K, K>::new(0.05);
    let mut sensor = ukf_core::Sensor::<N, K>::new(rb).unwrap();
    let mut kf = Kf {
        x: SVector::zeros(),
        p: p0,
    };
    let mut fused = 0;
    for (k, (u, z)) in data(23).into_iter().enumerate() {
        f.predict(&m, &u, 0.1).unwrap();
        kf.x = m.f * kf.x + m.b * u;
        kf.p = m.f * kf.p * m.f.transpose() + q;
        let za = (k % 7 != 3).then_some(z);
        f.update_with(&m, za.as_ref(), &u, None).unwrap();
        if let Some(za) = za {
            kf_update(&mut kf, &m.h, &(m.d * u), &r, &za);
        }
        let zb = (k % 5 == 0).then(|| SVector::<f64, K>::new(z[0] - z[1]));
        let rec = *f.update_sensor(&mut sensor, &b, zb.as_ref(), &u).unwrap();
        assert_eq!(rec.measured, zb.is_some());
        // Prior, posterior and the prediction's Q are this step's either way.
        assert_eq!(rec.posterior_mean, f.state(), "{what}");
        assert_relative_eq!(rec.process_noise, q, epsilon = 1e-15);
        if zb.is_none() {
            assert_eq!((rec.prior_mean, rec.nis), (f.state(), 0.0), "{what}");
        }
        if let Some(zb) = zb {
            kf_update(&mut kf, &b.c, &SVector::zeros(), &rb, &zb);
            fused += 1;
        }
        assert_relative_eq!(f.state(), kf.x, epsilon = 1e-9);
        assert_relative_eq!(f.covariance(), kf.p, epsilon = 1e-9);
    }
    assert_eq!(fused, 40, "{what}");
}

#[test]
fn two_sensors_at_different_rates_equal_the_kalman_filter_for_every_filter() {
    let (q, r, p0) = noises();
    let opts = FilterOptions::default();
    two_rates(
        Ukf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, opts).unwrap(),
        "additive",
    );
    two_rates(
        SquareRootUkf::<N, M, U, 9>::new(SVector::zeros(), p0, q, r, opts).unwrap(),
        "square root",
    );
    two_rates(
        AugmentedUkf::<N, M, U, N, M, 10, 21>::new(SVector::zeros(), p0, q, r, opts).unwrap(),
        "augmented",
    );
    let faer = |m: &[f64], d: usize| faer::Mat::<f64>::from_fn(d, d, |i, j| m[i + d * j]);
    let mut d = ukf_core::dynamic::DynUkf::new(
        ukf_core::dynamic::DynEuclidean,
        &[0.0; N],
        faer(p0.as_slice(), N),
        faer(q.as_slice(), N),
        faer(r.as_slice(), M),
        U,
        opts,
    )
    .unwrap();
    d.reserve_sensor(K);
    two_rates(
        ukf_core::dynamic::Fixed::<N, M, U, _>::new(d).unwrap(),
        "dynamic",
    );
}
