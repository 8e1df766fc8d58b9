//! The faer-backed dynamic filter against the static one (n = 6, 1e-10) and
//! against the Kalman filter (n = 50, 1e-8).

mod common;

use common::{PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use faer::Mat;
use nalgebra::{DMatrix, DVector, SVector};
use ukf_core::SigmaFilter;
use ukf_core::dynamic::DynEuclidean;
use ukf_core::dynamic::{
    DynAngles, DynManifold, DynMeasurementModel, DynProcessModel, DynUkf, StaticModel,
};
use ukf_core::{CholeskyPolicy, FilterOptions, SigmaFamily, SigmaRedraw, Ukf};

fn to_faer<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Mat<f64> {
    Mat::from_fn(R, C, |i, j| m[(i, j)])
}

#[test]
fn agrees_with_the_static_filter_at_n6() {
    for family in [
        SigmaFamily::PAPER,
        SigmaFamily::Julier { kappa: -1.0 },
        SigmaFamily::Simplex,
        SigmaFamily::SphericalCubature,
    ] {
        let opts = FilterOptions {
            family,
            cholesky: CholeskyPolicy::JITTER,
            ..FilterOptions::default()
        };
        let mut s =
            Ukf::<6, 3, 2, 13, PoseSpace>::with_space(PoseSpace, x0(3.0), p0(), q(), r(), opts)
                .unwrap();
        let mut d = DynUkf::new(
            DynAngles(&[2]),
            x0(3.0).as_slice(),
            to_faer(&p0()),
            to_faer(&q()),
            to_faer(&r()),
            2,
            opts,
        )
        .unwrap();
        let f = StaticModel::<_, 6, 3, 2>(Unicycle);
        let h = DynPose;
        let u = SVector::<f64, 2>::new(1.0, 0.8);
        let mut truth = x0(3.0);
        for k in 0..60 {
            truth = ukf_core::ProcessModel::transition(&Unicycle, &truth, &u, 0.02);
            let z = SVector::<f64, 3>::new(truth[0] + 0.01 * (k as f64).sin(), truth[1], truth[2]);
            s.predict(&Unicycle, &u, 0.02).unwrap();
            d.predict(&f, u.as_slice(), 0.02).unwrap();
            let rs = *s.update(&PoseSensor, &z, &u).unwrap();
            let (nis_d, ll_d) = {
                let rd = d.update(&h, z.as_slice(), u.as_slice()).unwrap();
                (rd.nis, rd.log_likelihood)
            };
            for i in 0..6 {
                assert!(
                    (s.state()[i] - d.state()[i]).abs() < 1e-10,
                    "{family:?} step {k} x[{i}]"
                );
                for j in 0..6 {
                    assert!(
                        (s.covariance()[(i, j)] - d.covariance()[(i, j)]).abs() < 1e-10,
                        "{family:?} step {k} P[{i},{j}]"
                    );
                }
            }
            assert!(
                (rs.nis - nis_d).abs() < 1e-8 * rs.nis.max(1.0),
                "NIS {} vs {nis_d}",
                rs.nis
            );
            assert!((rs.log_likelihood - ll_d).abs() < 1e-8 * rs.log_likelihood.abs().max(1.0));
        }
        // The heading crossed +π (started at 3.0, turning left).
        assert!(s.state()[2] < 0.0);
    }
}

/// The static `PoseSensor` with the dynamic angle-aware hooks.
struct DynPose;
impl DynManifold for DynPose {
    fn residual(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        DynAngles(&[2]).residual(a, b, out)
    }
    fn mean(&self, p: faer::MatRef<'_, f64>, w: &[f64], n: usize, out: &mut [f64]) {
        DynAngles(&[2]).mean(p, w, n, out)
    }
}
impl DynMeasurementModel for DynPose {
    fn measure(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        StaticModel::<_, 6, 3, 2>(PoseSensor).measure(x, u, out)
    }
}

/// x' = F x (F = I + small coupling), z = H x (the first n/2 states).
struct Linear {
    f: DMatrix<f64>,
    h: DMatrix<f64>,
}
impl DynProcessModel for Linear {
    fn transition(&self, x: &[f64], _u: &[f64], _dt: f64, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..x.len()).map(|j| self.f[(i, j)] * x[j]).sum();
        }
    }
}
impl DynManifold for Linear {}
impl DynMeasurementModel for Linear {
    fn measure(&self, x: &[f64], _u: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..x.len()).map(|j| self.h[(i, j)] * x[j]).sum();
        }
    }
}

#[test]
fn equals_the_kalman_filter_at_n50() {
    let (n, m) = (50, 25);
    let f = DMatrix::<f64>::from_fn(n, n, |i, j| {
        if i == j {
            1.0
        } else if j == i + 1 {
            0.05
        } else if i == j + 3 {
            -0.02
        } else {
            0.0
        }
    });
    let h = DMatrix::<f64>::from_fn(m, n, |i, j| {
        if j == 2 * i {
            1.0
        } else if j == 2 * i + 1 {
            0.3
        } else {
            0.0
        }
    });
    let q = DMatrix::<f64>::from_fn(n, n, |i, j| {
        if i == j {
            1e-3 * (1.0 + (i % 5) as f64)
        } else if (i as i64 - j as i64).abs() == 1 {
            2e-4
        } else {
            0.0
        }
    });
    let r = DMatrix::<f64>::from_fn(m, m, |i, j| if i == j { 0.05 } else { 0.0 });
    let p0 = DMatrix::<f64>::identity(n, n);
    let model = Linear {
        f: f.clone(),
        h: h.clone(),
    };
    let mf = |a: &DMatrix<f64>| Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)]);
    let mut d = DynUkf::new(
        model_space(),
        &vec![0.0; n],
        mf(&p0),
        mf(&q),
        mf(&r),
        1,
        FilterOptions::default(),
    )
    .unwrap();
    let (mut x, mut p) = (DVector::<f64>::zeros(n), p0);
    for k in 0..100 {
        let z: Vec<f64> = (0..m)
            .map(|i| ((k * 7 + i * 3) as f64 * 0.37).sin())
            .collect();
        // Kalman filter (Joseph form).
        let xp = &f * &x;
        let pp = &f * &p * f.transpose() + &q;
        let s = &h * &pp * h.transpose() + &r;
        let kg = &pp * h.transpose() * s.clone().try_inverse().unwrap();
        let zv = DVector::from_vec(z.clone());
        x = &xp + &kg * (zv - &h * &xp);
        let ikh = DMatrix::<f64>::identity(n, n) - &kg * &h;
        p = &ikh * &pp * ikh.transpose() + &kg * &r * kg.transpose();
        d.predict(&model, &[0.0], 0.1).unwrap();
        d.update(&model, &z, &[0.0]).unwrap();
        for i in 0..n {
            assert!(
                (d.state()[i] - x[i]).abs() < 1e-8,
                "step {k} x[{i}]: {} vs {}",
                d.state()[i],
                x[i]
            );
            for j in 0..n {
                assert!(
                    (d.covariance()[(i, j)] - p[(i, j)]).abs() < 1e-8,
                    "step {k} P[{i},{j}]"
                );
            }
        }
    }
}

fn model_space() -> ukf_core::dynamic::DynEuclidean {
    ukf_core::dynamic::DynEuclidean
}

#[test]
fn bad_input_is_typed_and_atomic() {
    let c = |v: f64| Mat::<f64>::from_fn(2, 2, |i, j| if i == j { v } else { 0.0 });
    let lin = Linear {
        f: DMatrix::identity(2, 2),
        h: DMatrix::identity(2, 2),
    };
    let mut d = DynUkf::new(
        ukf_core::dynamic::DynEuclidean,
        &[0.0, 0.0],
        c(1.0),
        c(0.01),
        c(0.1),
        1,
        FilterOptions::default(),
    )
    .unwrap();
    d.predict(&lin, &[0.0], 0.1).unwrap();
    let before = (d.state().to_vec(), d.covariance().to_owned());
    assert!(matches!(
        d.update(&lin, &[f64::NAN, 0.0], &[0.0]),
        Err(ukf_core::UkfError::NonFinite(_))
    ));
    assert!(matches!(
        d.update(&lin, &[0.0], &[0.0]),
        Err(ukf_core::UkfError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        d.predict(&lin, &[0.0], -1.0),
        Err(ukf_core::UkfError::NonPositiveTimeStep { .. })
    ));
    assert_eq!(d.state(), before.0.as_slice());
    assert!(d.covariance() == before.1.as_ref());
    assert!(
        DynUkf::new(
            ukf_core::dynamic::DynEuclidean,
            &[0.0, 0.0],
            c(-1.0),
            c(0.01),
            c(0.1),
            1,
            FilterOptions::default()
        )
        .is_err()
    );
}

/// A pose sensor that fails (NaN) on its `fail_at`-th evaluation: after the
/// sigma points, at the posterior mean, i.e. past the factorisation of P_yy.
struct FailsLate {
    calls: std::cell::Cell<usize>,
    fail_at: usize,
}
impl DynManifold for FailsLate {}
impl DynMeasurementModel for FailsLate {
    fn measure(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        self.calls.set(self.calls.get() + 1);
        DynPose.measure(x, u, out);
        if self.calls.get() == self.fail_at {
            out[0] = f64::NAN;
        }
    }
}

#[test]
fn a_late_failure_leaves_filter_and_record_unchanged() {
    let mut d = DynUkf::new(
        DynAngles(&[2]),
        x0(0.3).as_slice(),
        to_faer(&p0()),
        to_faer(&q()),
        to_faer(&r()),
        2,
        FilterOptions::default(),
    )
    .unwrap();
    let f = StaticModel::<_, 6, 3, 2>(Unicycle);
    let u = [1.0, 0.3];
    let z = [0.02, 0.01, 0.3];
    d.predict(&f, &u, 0.02).unwrap();
    d.update(&DynPose, &z, &u).unwrap();
    d.predict(&f, &u, 0.02).unwrap();
    let (x, p, rec) = (
        d.state().to_vec(),
        d.covariance().to_owned(),
        d.last_step().clone(),
    );
    let h = FailsLate {
        calls: std::cell::Cell::new(0),
        fail_at: 14, // 13 sigma points, then the posterior mean
    };
    assert_eq!(
        d.update(&h, &z, &u).unwrap_err(),
        ukf_core::UkfError::NonFinite(ukf_core::Quantity::MeasurementModelOutput)
    );
    assert_eq!(
        h.calls.get(),
        14,
        "the failure came after the factorisation"
    );
    assert_eq!(d.state(), &x[..]);
    assert_eq!(d.covariance(), p.as_ref());
    let after = d.last_step();
    assert_eq!(after.measurement_spread, rec.measurement_spread);
    assert_eq!(after.innovation, rec.innovation);
    assert_eq!(after.measured, rec.measured);
}

/// The default hooks, not declared linear: the filter places the sigma
/// points through `add`.
struct Plain;
impl DynManifold for Plain {}

/// A chain `x'ᵢ = xᵢ + dt·sin(xᵢ₊₁)` measuring every other state.
struct SineChain;
impl DynProcessModel for SineChain {
    fn transition(&self, x: &[f64], _u: &[f64], dt: f64, out: &mut [f64]) {
        let n = x.len();
        for i in 0..n {
            out[i] = x[i] + dt * if i + 1 < n { x[i + 1].sin() } else { 0.0 };
        }
    }
}
impl DynManifold for SineChain {}
impl DynMeasurementModel for SineChain {
    fn measure(&self, x: &[f64], _u: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = x[2 * i];
        }
    }
}

/// The sine chain at n = 40 on a space declared linear and on one with the
/// default hooks, for each sigma family, 30 steps; `check` sees both
/// filters after every step.
fn linear_against_hooks(
    redraw: SigmaRedraw,
    mut check: impl FnMut(SigmaFamily, usize, &DynUkf<DynEuclidean>, &DynUkf<Plain>),
) {
    let (n, m) = (40, 20);
    let eye = |k: usize, v: f64| Mat::from_fn(k, k, |i, j| if i == j { v } else { 0.0 });
    let x0: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64).cos()).collect();
    const { assert!(DynEuclidean::LINEAR && !Plain::LINEAR) };
    for family in [
        SigmaFamily::PAPER,
        SigmaFamily::Julier { kappa: -1.0 },
        SigmaFamily::SphericalCubature,
        SigmaFamily::Simplex,
    ] {
        let opts = FilterOptions {
            family,
            redraw,
            cholesky: CholeskyPolicy::JITTER,
            ..FilterOptions::default()
        };
        let (p, q, r) = (eye(n, 0.5), eye(n, 1e-3), eye(m, 0.05));
        let a = DynUkf::new(DynEuclidean, &x0, p.clone(), q.clone(), r.clone(), 1, opts);
        let (mut a, mut b) = (
            a.unwrap(),
            DynUkf::new(Plain, &x0, p, q, r, 1, opts).unwrap(),
        );
        for k in 0..30 {
            let z: Vec<f64> = (0..m).map(|i| 0.2 * ((k + i) as f64).sin()).collect();
            for f in [&mut a as &mut dyn Stepper, &mut b] {
                f.step(&z);
            }
            check(family, k, &a, &b);
        }
    }
}

/// The state, covariance, gain and NIS of a filter, as bits.
fn bits<X: DynManifold>(f: &DynUkf<X>) -> Vec<u64> {
    let mat = |p: faer::MatRef<'_, f64>| {
        (0..p.ncols())
            .flat_map(move |j| (0..p.nrows()).map(move |i| p[(i, j)].to_bits()))
            .collect::<Vec<_>>()
    };
    let mut v: Vec<u64> = f.state().iter().map(|x| x.to_bits()).collect();
    v.extend(mat(f.covariance()));
    v.extend(mat(f.last_step().gain.as_ref()));
    v.push(f.last_step().nis.to_bits());
    v
}

#[test]
fn the_one_pass_placement_of_a_linear_space_gives_the_hooks_bits() {
    // Reused points: the update does not draw, so the prediction's
    // placement is the only place where the linear space differs.
    linear_against_hooks(SigmaRedraw::Reuse, |family, k, a, b| {
        assert_eq!(bits(a), bits(b), "{family:?} step {k}");
    });
}

#[test]
fn the_triangular_cross_covariance_agrees_with_the_deviations() {
    // Redrawn points: on the linear space P_xy = γ L Dᵀ, on the hooks the
    // deviations (x + γLₖ) − x multiplied out; equal up to rounding. The
    // simplex family takes the deviations on both.
    let mut differs = std::collections::HashSet::new();
    linear_against_hooks(SigmaRedraw::Redraw, |family, k, a, b| {
        let close = |u: f64, v: f64| (u - v).abs() <= 1e-12 * (1.0 + v.abs());
        let (ra, rb) = (a.last_step(), b.last_step());
        assert!(close(ra.nis, rb.nis), "{family:?} step {k}");
        for (u, v) in a.state().iter().zip(b.state()) {
            assert!(close(*u, *v), "{family:?} step {k}: {u} vs {v}");
        }
        let (pa, pb, ga, gb) = (
            a.covariance(),
            b.covariance(),
            ra.gain.as_ref(),
            rb.gain.as_ref(),
        );
        for j in 0..pa.ncols() {
            for i in 0..pa.nrows() {
                assert!(
                    close(pa[(i, j)], pb[(i, j)]),
                    "{family:?} step {k} P[{i},{j}]"
                );
            }
        }
        for j in 0..ga.ncols() {
            for i in 0..ga.nrows() {
                assert!(
                    close(ga[(i, j)], gb[(i, j)]),
                    "{family:?} step {k} K[{i},{j}]"
                );
            }
        }
        if bits(a) != bits(b) {
            differs.insert(format!("{family:?}"));
        }
    });
    // The triangular product ran for every family but the simplex.
    assert_eq!(differs.len(), 3, "{differs:?}");
    assert!(
        !differs.iter().any(|f| f.contains("Simplex")),
        "{differs:?}"
    );
}

/// One predict+update of the sine chain, whatever the state space.
trait Stepper {
    fn step(&mut self, z: &[f64]);
}
impl<X: DynManifold> Stepper for DynUkf<X> {
    fn step(&mut self, z: &[f64]) {
        self.predict(&SineChain, &[0.0], 0.05).unwrap();
        self.update(&SineChain, z, &[0.0]).unwrap();
    }
}

/// The heading alone, `z = θ` (a second sensor dimension).
struct DynHeading;
impl DynManifold for DynHeading {}
impl DynMeasurementModel for DynHeading {
    fn measure(&self, x: &[f64], _u: &[f64], out: &mut [f64]) {
        out[0] = x[2];
    }
}

/// Every record field of an update, as bits.
fn record_bits(rec: &ukf_core::dynamic::DynStepRecord) -> Vec<u64> {
    let mats = [
        &rec.prior_cov,
        &rec.posterior_cov,
        &rec.measurement_spread,
        &rec.innovation_cov,
        &rec.cross_cov,
        &rec.gain,
        &rec.process_noise,
        &rec.measurement_noise,
    ];
    let vecs = [
        &rec.prior_mean,
        &rec.posterior_mean,
        &rec.predicted_measurement,
        &rec.innovation,
        &rec.residual,
    ];
    let mut b: Vec<u64> = vecs
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect();
    for m in mats {
        for j in 0..m.ncols() {
            b.extend(m.col_as_slice(j).iter().map(|x| x.to_bits()));
        }
    }
    b.extend([rec.nis.to_bits(), rec.log_likelihood.to_bits()]);
    b
}

/// The record's `Q` and `R` (copied once per change, not once per step)
/// are the ones in force after every kind of change: `set_process_noise`,
/// `set_measurement_noise`, a per-call `R`, a failed change, another
/// sensor's update and its missing measurement. Each own update is also
/// compared, field by field and bit for bit, with a filter built afresh
/// with the noise in force from the same prior: it fails if an update used
/// a stale `R` or the record kept a stale buffer (`P_yy`, `P_xy` and the
/// spread move into it by swapping).
#[test]
fn the_record_holds_the_noise_in_force() {
    let opts = FilterOptions::default();
    let build = |q: Mat<f64>, r: Mat<f64>| {
        DynUkf::new(
            DynAngles(&[2]),
            x0(0.3).as_slice(),
            to_faer(&p0()),
            q,
            r,
            2,
            opts,
        )
        .unwrap()
    };
    let (qm, rm) = (to_faer(&q()), to_faer(&r()));
    let mut d = build(qm.clone(), rm.clone());
    d.reserve_sensor(1);
    let f = StaticModel::<_, 6, 3, 2>(Unicycle);
    let (u, z) = ([1.0, 0.3], [0.02, 0.01, 0.3]);
    // An own update of `d` against a fresh twin with `q` and `r`.
    let own_update = |d: &mut DynUkf<DynAngles<'static>>, q: &Mat<f64>, r: &Mat<f64>| {
        d.predict(&f, &u, 0.02).unwrap();
        assert!(d.last_step().process_noise == *q, "the predict's Q");
        let mut twin = build(q.clone(), r.clone());
        twin.set_state(d.state(), d.covariance()).unwrap();
        let want = record_bits(twin.update(&DynPose, &z, &u).unwrap());
        let rec = d.update(&DynPose, &z, &u).unwrap();
        assert!(rec.process_noise == *q && rec.measurement_noise == *r);
        // The twin's prior covariance is `set_state`'s, the same bits.
        assert_eq!(record_bits(rec), want, "the update against a fresh filter");
    };
    own_update(&mut d, &qm, &rm);
    own_update(&mut d, &qm, &rm);
    let q2 = &qm * 2.0;
    d.set_process_noise(q2.as_ref()).unwrap();
    own_update(&mut d, &q2, &rm);
    // A per-call R is in the record, and the own R is back after it.
    d.predict(&f, &u, 0.02).unwrap();
    let r3 = &rm * 3.0;
    let rec = d
        .update_with(&DynPose, Some(&z), &u, Some(r3.as_ref()))
        .unwrap();
    assert!(rec.measurement_noise == r3);
    own_update(&mut d, &q2, &rm);
    let r5 = &rm * 5.0;
    d.set_measurement_noise(r5.as_ref()).unwrap();
    own_update(&mut d, &q2, &r5);
    let bad = Mat::<f64>::from_fn(3, 3, |i, j| if i == j { f64::NAN } else { 0.0 });
    assert!(d.set_measurement_noise(bad.as_ref()).is_err());
    assert!(d.set_process_noise(bad.as_ref()).is_err());
    own_update(&mut d, &q2, &r5);
    // Another sensor: its per-call R, then Q changed and a missing
    // measurement.
    let r1 = Mat::<f64>::from_fn(1, 1, |_, _| 0.004);
    d.predict(&f, &u, 0.02).unwrap();
    let rec = d
        .update_sensor(&DynHeading, Some(&[0.31]), &u, r1.as_ref())
        .unwrap();
    assert!(rec.process_noise == q2 && rec.measurement_noise == r1);
    let q7 = &qm * 7.0;
    d.set_process_noise(q7.as_ref()).unwrap();
    d.predict(&f, &u, 0.02).unwrap();
    let rec = d.update_sensor(&DynHeading, None, &u, r1.as_ref()).unwrap();
    assert!(rec.process_noise == q7 && !rec.measured);
    own_update(&mut d, &q7, &r5);
}
