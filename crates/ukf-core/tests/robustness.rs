//! Bad input gets a typed error and leaves the filter unchanged; Cholesky
//! policies behave as documented inside the filters; headings wrap.

mod common;

use approx::assert_relative_eq;
use common::{PoseSensor, PoseSpace, Unicycle, p0, q, r, x0};
use core::f64::consts::PI;
use nalgebra::{SMatrix, SVector};
use ukf_core::SigmaFilter;
use ukf_core::{
    AdditiveNoise, AugmentedUkf, CholeskyPolicy, FilterOptions, Manifold, MeasurementModel,
    ProcessModel, Quantity, Repair, SigmaFamily, SquareRootUkf, Ukf, UkfError,
};

type Filter = Ukf<6, 3, 2, 13, PoseSpace>;

fn filter(opts: FilterOptions) -> Filter {
    Filter::with_space(PoseSpace, x0(0.3), p0(), q(), r(), opts).unwrap()
}

fn u() -> SVector<f64, 2> {
    SVector::<f64, 2>::new(1.0, 0.2)
}

fn snapshot(
    f: &Filter,
) -> (
    SVector<f64, 6>,
    SMatrix<f64, 6, 6>,
    ukf_core::StepRecord<6, 3>,
) {
    (f.state(), f.covariance(), *f.last_step())
}

#[test]
fn bad_inputs_are_typed_errors_and_change_nothing() {
    let mut f = filter(FilterOptions::default());
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let before = snapshot(&f);
    let nan_u = SVector::<f64, 2>::new(f64::NAN, 0.0);
    assert_eq!(
        f.predict(&Unicycle, &nan_u, 0.02).unwrap_err(),
        UkfError::NonFinite(Quantity::Input)
    );
    assert_eq!(
        f.predict(&Unicycle, &u(), f64::INFINITY).unwrap_err(),
        UkfError::NonFinite(Quantity::TimeStep)
    );
    assert_eq!(
        f.predict(&Unicycle, &u(), 0.0).unwrap_err(),
        UkfError::NonPositiveTimeStep { dt: 0.0 }
    );
    assert_eq!(
        f.predict(&Unicycle, &u(), -0.1).unwrap_err(),
        UkfError::NonPositiveTimeStep { dt: -0.1 }
    );
    let z_nan = SVector::<f64, 3>::new(0.0, f64::NAN, 0.0);
    assert_eq!(
        f.update(&PoseSensor, &z_nan, &u()).unwrap_err(),
        UkfError::NonFinite(Quantity::Measurement)
    );
    let z_inf = SVector::<f64, 3>::new(f64::NEG_INFINITY, 0.0, 0.0);
    assert_eq!(
        f.update(&PoseSensor, &z_inf, &u()).unwrap_err(),
        UkfError::NonFinite(Quantity::Measurement)
    );
    let bad_r = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1.0, -1.0, 1.0));
    assert_eq!(
        f.update_with(&PoseSensor, Some(&SVector::zeros()), &u(), Some(&bad_r))
            .unwrap_err(),
        UkfError::NotPositiveDefinite(Quantity::MeasurementNoise)
    );
    assert_eq!(snapshot(&f), before, "a failed call changed the filter");
}

/// A model that returns NaN once the heading passes a threshold.
struct Poisoned;
impl ProcessModel<6, 2> for Poisoned {
    fn transition(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>, dt: f64) -> SVector<f64, 6> {
        let y = Unicycle.transition(x, u, dt);
        if x[0] > 0.2 {
            SVector::repeat(f64::NAN)
        } else {
            y
        }
    }
}
struct PoisonedSensor;
impl Manifold<3> for PoisonedSensor {}
impl MeasurementModel<6, 3, 2> for PoisonedSensor {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(x[0], f64::INFINITY, x[2])
    }
}

#[test]
fn non_finite_model_output_is_rejected_atomically() {
    let mut f = filter(FilterOptions::default());
    let before = snapshot(&f);
    assert_eq!(
        f.predict(&Poisoned, &u(), 0.02).unwrap_err(),
        UkfError::NonFinite(Quantity::ProcessModelOutput)
    );
    assert_eq!(snapshot(&f), before);
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let before = snapshot(&f);
    assert_eq!(
        f.update(&PoisonedSensor, &SVector::zeros(), &u())
            .unwrap_err(),
        UkfError::NonFinite(Quantity::MeasurementModelOutput)
    );
    assert_eq!(snapshot(&f), before);
}

#[test]
fn construction_rejects_bad_covariances_and_parameters() {
    let mut asym = p0();
    asym[(0, 1)] = 0.05;
    assert!(matches!(
        Filter::with_space(PoseSpace, x0(0.0), asym, q(), r(), FilterOptions::default()),
        Err(UkfError::NotSymmetric {
            what: Quantity::StateCovariance,
            ..
        })
    ));
    let mut indef = p0();
    indef[(3, 3)] = -1.0;
    assert_eq!(
        Filter::with_space(
            PoseSpace,
            x0(0.0),
            indef,
            q(),
            r(),
            FilterOptions::default()
        )
        .unwrap_err(),
        UkfError::NotPositiveDefinite(Quantity::StateCovariance)
    );
    let mut qneg = q();
    qneg[(0, 0)] = -1e-3;
    assert_eq!(
        Filter::with_space(
            PoseSpace,
            x0(0.0),
            p0(),
            qneg,
            r(),
            FilterOptions::default()
        )
        .unwrap_err(),
        UkfError::NotPositiveDefinite(Quantity::ProcessNoise)
    );
    // Q = 0 is a valid (PSD) process noise.
    assert!(
        Filter::with_space(
            PoseSpace,
            x0(0.0),
            p0(),
            SMatrix::zeros(),
            r(),
            FilterOptions::default()
        )
        .is_ok()
    );
    let mut xnan = x0(0.0);
    xnan[4] = f64::NAN;
    assert_eq!(
        Filter::with_space(PoseSpace, xnan, p0(), q(), r(), FilterOptions::default()).unwrap_err(),
        UkfError::NonFinite(Quantity::State)
    );
    let bad_family = FilterOptions {
        family: SigmaFamily::Julier { kappa: -6.0 },
        ..FilterOptions::default()
    };
    assert!(matches!(
        Filter::with_space(PoseSpace, x0(0.0), p0(), q(), r(), bad_family),
        Err(UkfError::InvalidSigmaParameters { .. })
    ));
    assert!(matches!(
        Ukf::<6, 3, 2, 7>::new(x0(0.0), p0(), q(), r(), FilterOptions::default()),
        Err(UkfError::SigmaCapacity {
            needed: 13,
            capacity: 7
        })
    ));
    assert!(matches!(
        AugmentedUkf::<6, 3, 2, 6, 3, 14, 31>::new(
            x0(0.0),
            p0(),
            q(),
            r(),
            FilterOptions::default()
        ),
        Err(UkfError::DimensionMismatch {
            expected: 15,
            found: 14
        })
    ));
}

/// Measures a constant: P_yy = R only, so its definiteness is R's.
struct Constant;
impl Manifold<3> for Constant {}
impl MeasurementModel<6, 3, 2> for Constant {
    fn measure(&self, _x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::zeros()
    }
}

/// `100 (x − c)²` centred on the prior mean. With a negative centre weight
/// (Julier κ = −5.5 at n = 6: W₀ = −11, Wᵢ = 1, γ = √0.5) its sigma spread
/// is −2g² < 0, so `P_yy = spread + R` is indefinite although R is SPD.
struct Quadratic(f64);
impl Manifold<3> for Quadratic {}
impl MeasurementModel<6, 3, 2> for Quadratic {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        let d = x[0] - self.0;
        SVector::<f64, 3>::new(d * d * 100.0, 0.0, 0.0)
    }
}

#[test]
fn cholesky_policies_inside_the_filter() {
    let family = SigmaFamily::Julier { kappa: -5.5 };
    let tiny_r = SMatrix::<f64, 3, 3>::identity() * 1e-6;
    let mk = |policy| {
        let mut f = Filter::with_space(
            PoseSpace,
            x0(0.0),
            p0(),
            q(),
            tiny_r,
            FilterOptions {
                family,
                cholesky: policy,
                ..FilterOptions::default()
            },
        )
        .unwrap();
        f.predict(&Unicycle, &u(), 0.02).unwrap();
        f
    };
    let z = SVector::<f64, 3>::new(0.5, 0.0, 0.0);

    let mut f = mk(CholeskyPolicy::Fail);
    let before = snapshot(&f);
    let h = Quadratic(f.state()[0]);
    assert_eq!(
        f.update(&h, &z, &u()).unwrap_err(),
        UkfError::NotPositiveDefinite(Quantity::InnovationCovariance)
    );
    assert_eq!(snapshot(&f), before);

    for policy in [CholeskyPolicy::JITTER, CholeskyPolicy::NEAREST_SPD] {
        let mut f = mk(policy);
        let h = Quadratic(f.state()[0]);
        let rec = *f.update(&h, &z, &u()).unwrap();
        match policy {
            CholeskyPolicy::Jitter { .. } => {
                assert!(matches!(rec.update_repair, Repair::Jitter { added } if added > 0.0))
            }
            _ => assert_eq!(rec.update_repair, Repair::NearestSpd),
        }
        assert!(rec.posterior_mean.iter().all(|v| v.is_finite()));
        assert!(rec.posterior_cov.iter().all(|v| v.is_finite()));
        assert!(
            rec.innovation_cov.cholesky().is_some(),
            "repaired P_yy must be PD"
        );
    }
    // A well-posed update reports no repair.
    let mut f = filter(FilterOptions::default());
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let rec = *f.update(&Constant, &SVector::zeros(), &u()).unwrap();
    assert_eq!(rec.update_repair, Repair::None);
}

#[test]
fn missing_measurement_keeps_the_prior() {
    let mut f = filter(FilterOptions::default());
    let prior = *f.predict(&Unicycle, &u(), 0.02).unwrap();
    let rec = *f.update_with(&PoseSensor, None, &u(), None).unwrap();
    assert!(!rec.measured);
    assert_eq!(rec.posterior_mean, prior.prior_mean);
    assert_eq!(f.covariance(), prior.prior_cov);
}

#[test]
fn per_call_r_is_used_once() {
    let mut a = filter(FilterOptions::default());
    let mut b = filter(FilterOptions::default());
    let big = r() * 100.0;
    let z = SVector::<f64, 3>::new(0.1, 0.05, 0.35);
    a.predict(&Unicycle, &u(), 0.02).unwrap();
    b.predict(&Unicycle, &u(), 0.02).unwrap();
    b.set_measurement_noise(big).unwrap();
    let ra = *a
        .update_with(&PoseSensor, Some(&z), &u(), Some(&big))
        .unwrap();
    let rb = *b.update(&PoseSensor, &z, &u()).unwrap();
    assert_relative_eq!(ra.posterior_mean, rb.posterior_mean, epsilon = 1e-15);
    assert_eq!(a.measurement_noise(), r(), "per-call R must not persist");
}

#[test]
fn heading_across_the_wrap_does_not_jump() {
    // Drive a circle through θ = ±π with pose measurements; the estimate
    // must follow the truth on the circle without 2π jumps, for all forms.
    let dt = 0.02;
    let uu = SVector::<f64, 2>::new(1.0, 1.0);
    let mut truth = x0(PI - 0.2);
    let mut add =
        Filter::with_space(PoseSpace, truth, p0(), q(), r(), FilterOptions::default()).unwrap();
    let mut sr = SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(
        PoseSpace,
        truth,
        p0(),
        q(),
        r(),
        FilterOptions::default(),
    )
    .unwrap();
    let mut aug = AugmentedUkf::<6, 3, 2, 6, 3, 15, 31, PoseSpace>::with_space(
        PoseSpace,
        truth,
        p0(),
        q(),
        r(),
        FilterOptions::default(),
    )
    .unwrap();
    let mut crossed = false;
    let mut last = [truth[2]; 3];
    for _ in 0..40 {
        truth = Unicycle.transition(&truth, &uu, dt);
        let z = SVector::<f64, 3>::new(truth[0], truth[1], truth[2]);
        add.predict(&Unicycle, &uu, dt).unwrap();
        add.update(&PoseSensor, &z, &uu).unwrap();
        sr.predict(&Unicycle, &uu, dt).unwrap();
        sr.update(&PoseSensor, &z, &uu).unwrap();
        aug.predict_noisy(&AdditiveNoise(Unicycle), &uu, dt)
            .unwrap();
        aug.update_noisy(&AdditiveNoise(PoseSensor), &z, &uu)
            .unwrap();
        for (k, th) in [add.state()[2], sr.state()[2], aug.state()[2]]
            .into_iter()
            .enumerate()
        {
            assert!((-PI..PI).contains(&th));
            assert!(
                ukf_core::wrap_angle(th - truth[2]).abs() < 0.05,
                "form {k}: {th} vs {}",
                truth[2]
            );
            assert!(
                ukf_core::wrap_angle(th - last[k]).abs() < 0.1,
                "form {k} jumped"
            );
            last[k] = th;
        }
        crossed |= truth[2] < 0.0;
    }
    assert!(crossed, "the test must actually cross ±π");
}

/// A check run on the additive, square-root and augmented filters, each
/// from the same `x0(0.3)`, `P0`, `Q`, `R` and default options.
trait OnEveryForm {
    fn run<F: SigmaFilter<6, 3, 2> + Clone>(&self, f: F);
}

fn on_every_form(check: impl OnEveryForm) {
    let opts = FilterOptions::default();
    check.run(filter(opts));
    check.run(
        SquareRootUkf::<6, 3, 2, 13, PoseSpace>::with_space(
            PoseSpace,
            x0(0.3),
            p0(),
            q(),
            r(),
            opts,
        )
        .unwrap(),
    );
    check.run(
        AugmentedUkf::<6, 3, 2, 6, 3, 15, 31, PoseSpace>::with_space(
            PoseSpace,
            x0(0.3),
            p0(),
            q(),
            r(),
            opts,
        )
        .unwrap(),
    );
}

struct SetCheckedNoiseIsSetNoise;
impl OnEveryForm for SetCheckedNoiseIsSetNoise {
    fn run<F: SigmaFilter<6, 3, 2> + Clone>(&self, f: F) {
        set_checked_noise_is_set_noise(f);
    }
}

struct SetNoiseIsAtomic;
impl OnEveryForm for SetNoiseIsAtomic {
    fn run<F: SigmaFilter<6, 3, 2> + Clone>(&self, f: F) {
        set_noise_is_atomic(f);
    }
}

struct FailedSensorUpdateChangesNothing;
impl OnEveryForm for FailedSensorUpdateChangesNothing {
    fn run<F: SigmaFilter<6, 3, 2> + Clone>(&self, f: F) {
        a_failed_sensor_update_changes_nothing(f);
    }
}

/// `set_noise` on any filter: both or neither, Q's error before R's.
fn set_noise_is_atomic<F: SigmaFilter<6, 3, 2>>(mut f: F) {
    let (q0, r0) = (f.process_noise(), f.measurement_noise());
    let mut bad_q = q();
    bad_q[(0, 0)] = -1.0;
    let mut bad_r = r();
    bad_r[(1, 1)] = f64::NAN;
    let q_err = UkfError::NotPositiveDefinite(Quantity::ProcessNoise);
    let r_err = UkfError::NonFinite(Quantity::MeasurementNoise);
    assert_eq!(f.set_noise(bad_q, r() * 2.0).unwrap_err(), q_err);
    assert_eq!(f.set_noise(bad_q, bad_r).unwrap_err(), q_err);
    assert_eq!(f.set_noise(q() * 3.0, bad_r).unwrap_err(), r_err);
    assert_eq!(f.process_noise(), q0, "a failed set_noise kept Q");
    assert_eq!(f.measurement_noise(), r0, "a failed set_noise kept R");
    f.set_noise(q() * 3.0, r() * 2.0).unwrap();
    assert_eq!(f.process_noise(), q() * 3.0);
    assert_eq!(f.measurement_noise(), r() * 2.0);
    // The installed pair is the one the filter steps with.
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    assert_eq!(f.last_step().process_noise, q() * 3.0);
    let z = SVector::<f64, 3>::new(0.01, 0.02, 0.3);
    assert_eq!(
        f.update(&PoseSensor, &z, &u()).unwrap().measurement_noise,
        r() * 2.0
    );
}

/// `set_checked_noise` on any filter: the pair a filter steps with is the
/// one `set_noise` installs (the same bits through a predict and an
/// update), whether `R` was checked (`new`) or proven definite by a lift
/// (which the additive form installs without factorising it), and a
/// singular `R` leaves the old noise.
fn set_checked_noise_is_set_noise<F: SigmaFilter<6, 3, 2> + Clone>(f: F) {
    use ukf_core::CheckedCovariance;
    let (q1, r1) = (q() * 3.0 + SMatrix::identity() * 1e-7, r() * 2.0);
    let cq = CheckedCovariance::lifted(&(q() * 3.0), 1e-7).unwrap();
    let cr = CheckedCovariance::new(&r1, Quantity::MeasurementNoise).unwrap();
    let cr_lifted = CheckedCovariance::lifted(&r1, 0.0).unwrap();
    assert_eq!(*cq.matrix(), q1);
    assert_eq!(*cr_lifted.matrix(), r1);
    assert!(cr_lifted.is_definite() && !cr.is_definite());
    let (mut plain, mut checked, mut lifted) = (f.clone(), f.clone(), f);
    plain.set_noise(q1, r1).unwrap();
    checked.set_checked_noise(&cq, &cr).unwrap();
    lifted.set_checked_noise(&cq, &cr_lifted).unwrap();
    let z = SVector::<f64, 3>::new(0.01, 0.02, 0.3);
    for g in [&mut plain, &mut checked, &mut lifted] {
        g.predict(&Unicycle, &u(), 0.02).unwrap();
        g.update(&PoseSensor, &z, &u()).unwrap();
        // A per-call R, whose factor the update forms, gives its bits too.
        g.update_with(&PoseSensor, Some(&z), &u(), Some(&(r1 * 0.5)))
            .unwrap();
    }
    for g in [&checked, &lifted] {
        assert_eq!(g.last_step(), plain.last_step());
        assert_eq!(g.covariance(), plain.covariance());
        assert_eq!(g.measurement_noise(), r1);
    }
    // A PSD but singular R passes the check and is refused by the filter,
    // which keeps both old matrices.
    let singular = CheckedCovariance::new(&SMatrix::zeros(), Quantity::MeasurementNoise).unwrap();
    let q2 = CheckedCovariance::lifted(&(q() * 5.0), 0.0).unwrap();
    assert_eq!(
        checked.set_checked_noise(&q2, &singular).unwrap_err(),
        UkfError::NotPositiveDefinite(Quantity::MeasurementNoise)
    );
    assert_eq!(checked.process_noise(), plain.process_noise());
    assert_eq!(checked.measurement_noise(), r1);
}

#[test]
fn set_checked_noise_installs_what_set_noise_does() {
    on_every_form(SetCheckedNoiseIsSetNoise);
}

#[test]
fn set_noise_installs_both_or_neither() {
    on_every_form(SetNoiseIsAtomic);
}

/// The pose, measured exactly until the call numbered `fail_at`, then
/// infinite: set `fail_at` to the last call of an update (`h` at the
/// posterior mean, for the residual) and the update fails after every
/// matrix of its record has been written.
struct LateInfinity {
    calls: core::cell::Cell<usize>,
    fail_at: core::cell::Cell<usize>,
}
impl Manifold<3> for LateInfinity {
    fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
        PoseSensor.residual(a, b)
    }
}
impl MeasurementModel<6, 3, 2> for LateInfinity {
    fn measure(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, 3> {
        let k = self.calls.get();
        self.calls.set(k + 1);
        if k >= self.fail_at.get() {
            SVector::repeat(f64::INFINITY)
        } else {
            PoseSensor.measure(x, u)
        }
    }
}

/// A sensor update that fails late (`h` at the posterior is infinite, after
/// the record's matrices are formed) leaves the sensor's record and the
/// filter as they were.
fn a_failed_sensor_update_changes_nothing<F: SigmaFilter<6, 3, 2>>(mut f: F) {
    let mut sensor = ukf_core::Sensor::<6, 3>::new(r() * 2.0).unwrap();
    let h = LateInfinity {
        calls: core::cell::Cell::new(0),
        fail_at: core::cell::Cell::new(usize::MAX),
    };
    let z = SVector::<f64, 3>::new(0.01, 0.02, 0.3);
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let good = *f.update_sensor(&mut sensor, &h, Some(&z), &u()).unwrap();
    assert!(good.measured);
    let calls = h.calls.replace(0);
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let (x, p, rec) = (f.state(), f.covariance(), *f.last_step());
    h.fail_at.set(calls - 1);
    assert_eq!(
        f.update_sensor(&mut sensor, &h, Some(&z), &u())
            .unwrap_err(),
        UkfError::NonFinite(Quantity::MeasurementModelOutput)
    );
    assert_eq!(h.calls.get(), calls, "the update failed at its last call");
    assert_eq!(*sensor.last_step(), good, "a late failure kept the record");
    assert_eq!((f.state(), f.covariance(), *f.last_step()), (x, p, rec));
    // A refused measurement (NaN) keeps it too.
    h.fail_at.set(usize::MAX);
    let nan_z = SVector::<f64, 3>::new(0.0, f64::NAN, 0.0);
    assert!(
        f.update_sensor(&mut sensor, &h, Some(&nan_z), &u())
            .is_err()
    );
    assert_eq!(*sensor.last_step(), good, "a refused input kept the record");
    // A success after the failures is recorded.
    let again = *f.update_sensor(&mut sensor, &h, Some(&z), &u()).unwrap();
    assert_eq!(again.prior_mean, x);
    assert!(again.measured);
}

#[test]
fn a_failed_sensor_update_leaves_the_sensors_record() {
    on_every_form(FailedSensorUpdateChangesNothing);
}

/// With `CholeskyPolicy::Fail`, an innovation covariance that does not
/// factorise (the `Quadratic` sensor under Julier κ = −5.5) fails the
/// sensor update after its spread and cross covariance are formed; the
/// sensor's record is the last successful one.
#[test]
fn a_sensor_update_whose_innovation_does_not_factorise_keeps_the_record() {
    let tiny_r = SMatrix::<f64, 3, 3>::identity() * 1e-6;
    let mut f = Filter::with_space(
        PoseSpace,
        x0(0.0),
        p0(),
        q(),
        tiny_r,
        FilterOptions {
            family: SigmaFamily::Julier { kappa: -5.5 },
            cholesky: CholeskyPolicy::Fail,
            ..FilterOptions::default()
        },
    )
    .unwrap();
    let mut sensor = ukf_core::Sensor::<6, 3>::new(tiny_r).unwrap();
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let z = SVector::<f64, 3>::new(0.5, 0.0, 0.0);
    let good = *f
        .update_sensor(&mut sensor, &Constant, Some(&z), &u())
        .unwrap();
    f.predict(&Unicycle, &u(), 0.02).unwrap();
    let h = Quadratic(f.state()[0]);
    assert_eq!(
        f.update_sensor(&mut sensor, &h, Some(&z), &u())
            .unwrap_err(),
        UkfError::NotPositiveDefinite(Quantity::InnovationCovariance)
    );
    assert_eq!(*sensor.last_step(), good);
}
