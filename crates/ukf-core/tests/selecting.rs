//! `MeasurementModel::SELECTS` and `SELECTS_LEADING`: the additive
//! filter's closed-form update for a measurement that picks state
//! components (all its rows, or its leading rows with the others through
//! the sigma points), against the sigma-point update it replaces (the same
//! sensor without the declaration) and against an independently written
//! Kalman filter.

mod common;

use common::{PaperSlip, PoseSelect, PoseSensor, PoseSpace, p0, paper_x0, q, r};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use ukf_core::{
    FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFamily, SigmaFilter, SigmaRedraw,
    StepRecord, Ukf,
};

type Pose = Ukf<6, 3, 2, 13, PoseSpace>;

fn families() -> [SigmaFamily; 5] {
    [
        SigmaFamily::PAPER,
        SigmaFamily::MerweScaled {
            alpha: 0.5,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaFamily::Julier { kappa: 1.0 },
        SigmaFamily::Simplex,
        SigmaFamily::SphericalCubature,
    ]
}

fn filter(x: SVector<f64, 6>, p: SMatrix<f64, 6, 6>, family: SigmaFamily) -> Pose {
    let opts = FilterOptions {
        family,
        ..FilterOptions::default()
    };
    Pose::with_space(PoseSpace, x, p, q(), r(), opts).unwrap()
}

/// The largest difference between two records' matrices and scores, each
/// relative to the larger of 1 and the sigma-point record's entry size.
fn record_gap<const M: usize>(a: &StepRecord<6, M>, b: &StepRecord<6, M>) -> f64 {
    fn gap<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
        (a - b).amax() / b.amax().max(1.0)
    }
    let scores = [
        (a.nis - b.nis).abs() / b.nis.abs().max(1.0),
        (a.log_likelihood - b.log_likelihood).abs() / b.log_likelihood.abs().max(1.0),
    ];
    [
        gap(&a.posterior_mean, &b.posterior_mean),
        gap(&a.posterior_cov, &b.posterior_cov),
        gap(&a.gain, &b.gain),
        gap(&a.cross_cov, &b.cross_cov),
        gap(&a.measurement_spread, &b.measurement_spread),
        gap(&a.innovation_cov, &b.innovation_cov),
        gap(&a.predicted_measurement, &b.predicted_measurement),
        gap(&a.innovation, &b.innovation),
        gap(&a.residual, &b.residual),
    ]
    .into_iter()
    .chain(scores)
    .fold(0.0, f64::max)
}

/// A random positive definite `P`: `0.1 A Aᵀ + 1e-3 I` of 36 entries of `A`.
fn prior(v: Vec<f64>) -> SMatrix<f64, 6, 6> {
    let a = SMatrix::<f64, 6, 6>::from_iterator(v);
    ukf_core::symmetrize(&(a * a.transpose() * 0.1 + SMatrix::<f64, 6, 6>::identity() * 1e-3))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// One update from a random `(x, P)` (the heading anywhere, the fix's
    /// heading across ±π from it as often as not): every field of the
    /// record agrees with the sigma points' to 1e-12, for five families.
    #[test]
    fn the_closed_form_update_agrees_with_the_sigma_points(
        v in prop::collection::vec(-1.0..1.0f64, 36),
        x in prop::collection::vec(-3.0..3.0f64, 6),
        dz in prop::collection::vec(-0.5..0.5f64, 3),
        across in any::<bool>(),
        fam in 0..5usize,
    ) {
        let p = prior(v);
        let x = SVector::<f64, 6>::from_iterator(x);
        let mut z = SVector::<f64, 3>::new(x[0] + dz[0], x[1] + dz[1], x[2] + dz[2]);
        if across {
            // The same heading fix, written one turn away.
            z[2] -= 2.0 * core::f64::consts::PI * z[2].signum();
        }
        let family = families()[fam];
        let u = SVector::<f64, 2>::new(16.0, 17.0);
        let (mut points, mut closed) = (filter(x, p, family), filter(x, p, family));
        let want = *points.update(&PoseSensor, &z, &u).unwrap();
        let got = *closed.update(&PoseSelect, &z, &u).unwrap();
        let g = record_gap(&got, &want);
        prop_assert!(g < 1e-12, "{family:?}: records differ by {g:e}");
        prop_assert_eq!(got.measured, want.measured);
        prop_assert_eq!(got.update_repair, want.update_repair);
    }

    /// One update from a random `(x, P)` (the heading anywhere, the fix's
    /// heading a turn away as often as not): every field of the record
    /// agrees with the sigma points' to 1e-12, for five families, and the
    /// leading rows' blocks are `P⁻`'s and `P_xy`'s own entries.
    #[test]
    fn the_leading_rows_in_closed_form_agree_with_the_sigma_points(
        v in prop::collection::vec(-1.0..1.0f64, 36),
        x in prop::collection::vec(-3.0..3.0f64, 6),
        dz in prop::collection::vec(-0.5..0.5f64, 6),
        across in any::<bool>(),
        fam in 0..5usize,
    ) {
        let p = prior(v);
        let x = SVector::<f64, 6>::from_iterator(x);
        let u = SVector::<f64, 2>::new(16.0, 17.0);
        let mut z = PoseVelocity::<false>.measure(&x, &u) + SVector::<f64, 6>::from_iterator(dz);
        if across {
            z[2] -= 2.0 * core::f64::consts::PI * z[2].signum();
        }
        let opts = FilterOptions { family: families()[fam], ..FilterOptions::default() };
        let (mut points, mut closed) = (filter6(x, p, opts), filter6(x, p, opts));
        let want = *points.update(&PoseVelocity::<false>, &z, &u).unwrap();
        let got = *closed.update(&PoseVelocity::<true>, &z, &u).unwrap();
        let g = record_gap(&got, &want);
        prop_assert!(g < 1e-12, "{:?}: records differ by {:e}", opts.family, g);
        for k in 0..3 {
            prop_assert_eq!(got.predicted_measurement[k], x[k]);
            for l in 0..6 {
                prop_assert_eq!(got.cross_cov[(l, k)], p[(l, k)]);
            }
            for l in 0..3 {
                prop_assert_eq!(got.measurement_spread[(l, k)], p[(l, k)]);
            }
            for j in 3..6 {
                prop_assert_eq!(got.measurement_spread[(j, k)], got.cross_cov[(k, j)]);
                prop_assert_eq!(got.measurement_spread[(k, j)], got.cross_cov[(k, j)]);
            }
        }
        // The velocity rows are the points' own, so they match exactly.
        for j in 3..6 {
            for l in 0..6 {
                prop_assert_eq!(got.cross_cov[(l, j)], want.cross_cov[(l, j)]);
            }
            for l in 3..6 {
                prop_assert_eq!(got.measurement_spread[(l, j)], want.measurement_spread[(l, j)]);
            }
        }
    }
}

/// `steps` steps of two filters on the paper's slip model, `points`
/// updating with `ha` and `closed` with `hb`; `input(t)` is each step's
/// `(u, z)`. The records `(closed, points)` of each step.
fn paired<const M: usize, A, B>(
    (points, closed): (
        &mut Ukf<6, M, 2, 13, PoseSpace>,
        &mut Ukf<6, M, 2, 13, PoseSpace>,
    ),
    (ha, hb): (&A, &B),
    steps: u32,
    input: impl Fn(f64) -> (SVector<f64, 2>, SVector<f64, M>),
) -> Vec<(StepRecord<6, M>, StepRecord<6, M>)>
where
    A: MeasurementModel<6, M, 2>,
    B: MeasurementModel<6, M, 2>,
{
    (0..steps)
        .map(|k| {
            let (u, z) = input(f64::from(k) * 0.02);
            points.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
            closed.predict(&PaperSlip::PAPER, &u, 0.02).unwrap();
            let want = *points.update(ha, &z, &u).unwrap();
            (*closed.update(hb, &z, &u).unwrap(), want)
        })
        .collect()
}

/// The largest record gap over a run, and whether the closed form moved
/// any posterior (so it was taken).
fn run_gap<const M: usize>(recs: &[(StepRecord<6, M>, StepRecord<6, M>)]) -> (f64, bool) {
    let worst = recs
        .iter()
        .map(|(g, w)| record_gap(g, w))
        .fold(0.0, f64::max);
    (
        worst,
        recs.iter().any(|(g, w)| g.posterior_cov != w.posterior_cov),
    )
}

/// 500 steps of the paper's slip model with a pose fix every step: the two
/// updates stay within 1e-10 of each other for every family, and do differ
/// in the last bits (the closed form is not the points' arithmetic).
#[test]
fn the_closed_form_tracks_the_sigma_points_over_a_run() {
    for family in families() {
        let (mut points, mut closed) = (
            filter(paper_x0(), p0(), family),
            filter(paper_x0(), p0(), family),
        );
        let recs = paired(
            (&mut points, &mut closed),
            (&PoseSensor, &PoseSelect),
            500,
            |t| {
                let u = SVector::<f64, 2>::new(16.0 + t.sin(), 17.0 - t.cos());
                (
                    u,
                    SVector::<f64, 3>::new(0.4 * t, 0.3 * t, 0.8 + 0.3 * t.sin()),
                )
            },
        );
        let (worst, differed) = run_gap(&recs);
        assert!(worst < 1e-10, "{family:?}: {worst:e}");
        assert!(differed, "{family:?}: the closed form was never taken");
    }
}

/// Under `SigmaRedraw::Reuse` the update after a prediction uses the
/// propagated points (whose spread is `P⁻ − Q`, not `P⁻`): the declaration
/// is ignored there, bit for bit.
#[test]
fn reused_points_ignore_the_declaration_bit_for_bit() {
    let opts = FilterOptions {
        redraw: SigmaRedraw::Reuse,
        ..FilterOptions::default()
    };
    let make = || Pose::with_space(PoseSpace, paper_x0(), p0(), q(), r(), opts).unwrap();
    let (mut points, mut closed) = (make(), make());
    let recs = paired(
        (&mut points, &mut closed),
        (&PoseSensor, &PoseSelect),
        200,
        |t| {
            let u = SVector::<f64, 2>::new(16.0, 17.0 + t.cos());
            (u, SVector::<f64, 3>::new(0.4 * t, 0.3 * t, 0.8))
        },
    );
    for (k, (got, want)) in recs.iter().enumerate() {
        assert_eq!(got, want, "step {k}");
    }
    // A second update of the same step draws afresh, so it takes the
    // closed form, and agrees to rounding.
    let z = SVector::<f64, 3>::new(0.0, 0.1, 0.7);
    let u = SVector::<f64, 2>::zeros();
    let want = *points.update(&PoseSensor, &z, &u).unwrap();
    let got = *closed.update(&PoseSelect, &z, &u).unwrap();
    assert!(got != want && record_gap(&got, &want) < 1e-12);
}

const N: usize = 4;

/// One textbook Kalman filter step (Joseph form, no ukf-core code) of
/// `x' = F x + B u`, `z = H x`.
fn kalman_step<const M: usize>(
    (f, b, h): &(SMatrix<f64, N, N>, SMatrix<f64, N, 1>, SMatrix<f64, M, N>),
    (qn, rn): (&SMatrix<f64, N, N>, &SMatrix<f64, M, M>),
    (x, p): (SVector<f64, N>, SMatrix<f64, N, N>),
    u: &SVector<f64, 1>,
    z: &SVector<f64, M>,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let x = f * x + b * u;
    let p = f * p * f.transpose() + qn;
    let s = h * p * h.transpose() + rn;
    let gain = p * h.transpose() * s.try_inverse().unwrap();
    let x = x + gain * (z - h * x);
    let i_kh = SMatrix::<f64, N, N>::identity() - gain * h;
    (
        x,
        i_kh * p * i_kh.transpose() + gain * rn * gain.transpose(),
    )
}

/// A constant-velocity pair of axes: `x = [p₁, v₁, p₂, v₂]`.
struct ConstVel;
impl ProcessModel<N, 1> for ConstVel {
    fn transition(&self, x: &SVector<f64, N>, u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, N> {
        let dt = 0.1;
        SVector::<f64, N>::new(x[0] + dt * x[1], x[1] + dt * u[0], x[2] + dt * x[3], x[3])
    }
}

/// Positions `[p₂, p₁]` (out of order, to catch a row mix-up).
struct Positions;
impl Manifold<2> for Positions {}
impl MeasurementModel<N, 2, 1> for Positions {
    const SELECTS: Option<[usize; 2]> = Some([2, 0]);
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[2], x[0])
    }
}

/// The selecting update is the Kalman filter's: 200 steps against a
/// textbook Kalman filter (Joseph form, no ukf-core code) to 1e-9, every
/// family.
#[test]
fn a_selecting_sensor_equals_the_kalman_filter() {
    let f = SMatrix::<f64, N, N>::new(
        1.0, 0.1, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.1, //
        0.0, 0.0, 0.0, 1.0,
    );
    let b = SMatrix::<f64, N, 1>::new(0.0, 0.1, 0.0, 0.0);
    let h = SMatrix::<f64, 2, N>::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let qn = SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::new(1e-3, 2e-3, 1e-3, 3e-3));
    let rn = SMatrix::<f64, 2, 2>::new(0.04, 0.01, 0.01, 0.09);
    let p0 = SMatrix::<f64, N, N>::identity() * 2.0;
    for family in families() {
        let opts = FilterOptions {
            family,
            ..FilterOptions::default()
        };
        let mut ukf = Ukf::<N, 2, 1, 9>::new(SVector::zeros(), p0, qn, rn, opts).unwrap();
        let (mut x, mut p) = (SVector::<f64, N>::zeros(), p0);
        for k in 0..200 {
            let t = f64::from(k) * 0.1;
            let u = SVector::<f64, 1>::new(t.sin());
            let z = SVector::<f64, 2>::new(0.3 * t + 0.1 * t.cos(), 0.5 * t - 0.2 * t.sin());
            ukf.predict(&ConstVel, &u, 0.1).unwrap();
            ukf.update(&Positions, &z, &u).unwrap();
            (x, p) = kalman_step(&(f, b, h), (&qn, &rn), (x, p), &u, &z);
            approx::assert_relative_eq!(ukf.state(), x, epsilon = 1e-9);
            approx::assert_relative_eq!(ukf.covariance(), p, epsilon = 1e-9);
        }
    }
}

/// The paper's pose-and-velocity sensor on the test's slip state
/// `[x, y, θ, i_R, i_L, δ]`: the pose, then the velocities eq 9 gives
/// (nonlinear in θ and the slip), `m = 6`, so its products are past the
/// registers (the blocked sums). With `LEADING` it declares its pose rows.
#[derive(Clone, Copy, Debug, Default)]
struct PoseVelocity<const LEADING: bool>;

impl<const LEADING: bool> Manifold<6> for PoseVelocity<LEADING> {
    fn residual(&self, a: &SVector<f64, 6>, b: &SVector<f64, 6>) -> SVector<f64, 6> {
        ukf_core::residual_with_angles(a, b, &[2])
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 6, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 6> {
        ukf_core::mean_with_angles(p, w, n, &[2])
    }
}

impl<const LEADING: bool> MeasurementModel<6, 6, 2> for PoseVelocity<LEADING> {
    const SELECTS_LEADING: &'static [usize] = if LEADING { &[0, 1, 2] } else { &[] };
    fn measure(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, 6> {
        let m = PaperSlip::PAPER;
        let vl = m.r * (1.0 - x[4]) * u[0];
        let vr = m.r * (1.0 - x[3]) * u[1];
        let (v, omega) = (0.5 * (vl + vr), (vr - vl) / m.b);
        let (s, c) = libm::sincos(x[2]);
        SVector::<f64, 6>::from([
            x[0],
            x[1],
            x[2],
            v * (c + x[5] * s),
            v * (s - x[5] * c),
            omega,
        ])
    }
}

type PoseVel = Ukf<6, 6, 2, 13, PoseSpace>;

fn r6() -> SMatrix<f64, 6, 6> {
    SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::new(
        0.01, 0.01, 0.005, 0.04, 0.04, 0.02,
    ))
}

fn filter6(x: SVector<f64, 6>, p: SMatrix<f64, 6, 6>, opts: FilterOptions) -> PoseVel {
    PoseVel::with_space(PoseSpace, x, p, q(), r6(), opts).unwrap()
}

/// 500 steps of the paper's slip model with a pose-and-velocity fix every
/// step: the two updates stay within 1e-10 of each other for every family,
/// and do differ in the last bits (the closed form was taken).
#[test]
fn the_leading_rows_track_the_sigma_points_over_a_run() {
    for family in families() {
        let opts = FilterOptions {
            family,
            ..FilterOptions::default()
        };
        let (mut points, mut closed) = (
            filter6(paper_x0(), p0(), opts),
            filter6(paper_x0(), p0(), opts),
        );
        let h = (&PoseVelocity::<false>, &PoseVelocity::<true>);
        let recs = paired((&mut points, &mut closed), h, 500, |t| {
            let u = SVector::<f64, 2>::new(16.0 + t.sin(), 17.0 - t.cos());
            let z = [
                0.4 * t,
                0.3 * t,
                0.8 + 0.3 * t.sin(),
                1.6,
                1.2,
                0.3 * t.cos(),
            ];
            (u, SVector::<f64, 6>::from(z))
        });
        let (worst, differed) = run_gap(&recs);
        assert!(worst < 1e-10, "{family:?}: {worst:e}");
        assert!(differed, "{family:?}: the closed form was never taken");
    }
}

/// Under `SigmaRedraw::Reuse` the update after a prediction uses the
/// propagated points: the declaration is ignored there, bit for bit; a
/// second update of the step draws afresh and takes the closed form.
#[test]
fn reused_points_ignore_the_leading_rows_bit_for_bit() {
    let opts = FilterOptions {
        redraw: SigmaRedraw::Reuse,
        ..FilterOptions::default()
    };
    let (mut points, mut closed) = (
        filter6(paper_x0(), p0(), opts),
        filter6(paper_x0(), p0(), opts),
    );
    let h = (&PoseVelocity::<false>, &PoseVelocity::<true>);
    let recs = paired((&mut points, &mut closed), h, 200, |t| {
        let u = SVector::<f64, 2>::new(16.0, 17.0 + t.cos());
        (
            u,
            SVector::<f64, 6>::from([0.4 * t, 0.3 * t, 0.8, 1.6, 1.2, 0.2]),
        )
    });
    for (k, (got, want)) in recs.iter().enumerate() {
        assert_eq!(got, want, "step {k}");
    }
    let z = SVector::<f64, 6>::from([0.0, 0.1, 0.7, 1.5, 1.1, 0.1]);
    let u = SVector::<f64, 2>::zeros();
    let want = *points.update(&PoseVelocity::<false>, &z, &u).unwrap();
    let got = *closed.update(&PoseVelocity::<true>, &z, &u).unwrap();
    assert!(got != want && record_gap(&got, &want) < 1e-12);
}

/// Positions `[p₂, p₁]` (out of order, to catch a row mix-up), then the sum
/// of the velocities: linear, with a row that selects nothing. `m = 3`, so
/// its products fit the registers (the one-pass sums).
struct PositionsAndSpeed;
impl Manifold<3> for PositionsAndSpeed {}
impl MeasurementModel<N, 3, 1> for PositionsAndSpeed {
    const SELECTS_LEADING: &'static [usize] = &[2, 0];
    fn measure(&self, x: &SVector<f64, N>, _u: &SVector<f64, 1>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(x[2], x[0], x[1] + x[3])
    }
}

/// The update with leading selecting rows is the Kalman filter's: 200 steps
/// against a textbook Kalman filter (Joseph form, no ukf-core code) to
/// 1e-9, every family.
#[test]
fn leading_selecting_rows_equal_the_kalman_filter() {
    let f = SMatrix::<f64, N, N>::new(
        1.0, 0.1, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.1, //
        0.0, 0.0, 0.0, 1.0,
    );
    let b = SMatrix::<f64, N, 1>::new(0.0, 0.1, 0.0, 0.0);
    let h = SMatrix::<f64, 3, N>::new(
        0.0, 0.0, 1.0, 0.0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 1.0,
    );
    let qn = SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::new(1e-3, 2e-3, 1e-3, 3e-3));
    let rn = SMatrix::<f64, 3, 3>::new(0.04, 0.01, 0.0, 0.01, 0.09, 0.0, 0.0, 0.0, 0.02);
    let p0 = SMatrix::<f64, N, N>::identity() * 2.0;
    for family in families() {
        let opts = FilterOptions {
            family,
            ..FilterOptions::default()
        };
        let mut ukf = Ukf::<N, 3, 1, 9>::new(SVector::zeros(), p0, qn, rn, opts).unwrap();
        let (mut x, mut p) = (SVector::<f64, N>::zeros(), p0);
        for k in 0..200 {
            let t = f64::from(k) * 0.1;
            let u = SVector::<f64, 1>::new(t.sin());
            let z = SVector::<f64, 3>::new(
                0.3 * t + 0.1 * t.cos(),
                0.5 * t - 0.2 * t.sin(),
                0.8 + 0.1 * t.sin(),
            );
            ukf.predict(&ConstVel, &u, 0.1).unwrap();
            let rec = *ukf.update(&PositionsAndSpeed, &z, &u).unwrap();
            (x, p) = kalman_step(&(f, b, h), (&qn, &rn), (x, p), &u, &z);
            approx::assert_relative_eq!(ukf.state(), x, epsilon = 1e-9);
            approx::assert_relative_eq!(ukf.covariance(), p, epsilon = 1e-9);
            // The leading rows' cross covariance is P⁻'s columns 2 and 0.
            assert_eq!(rec.cross_cov.column(0), rec.prior_cov.column(2));
            assert_eq!(rec.cross_cov.column(1), rec.prior_cov.column(0));
        }
    }
}
