//! A nonlinear unicycle with slip-like parameters, shared by tests and benches.
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use ukf_core::{Manifold, MeasurementModel, ProcessModel, mean_with_angles, residual_with_angles};

/// State [x, y, θ, s_v, s_ω, δ]; input [v, ω]:
/// ẋ = s_v v (cos θ + δ sin θ), ẏ = s_v v (sin θ − δ cos θ), θ̇ = s_ω ω,
/// parameters are random walks.
#[derive(Clone, Copy, Debug, Default)]
pub struct Unicycle;

/// The state space: heading (index 2) wraps.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseSpace;

impl Manifold<6> for PoseSpace {
    fn residual(&self, a: &SVector<f64, 6>, b: &SVector<f64, 6>) -> SVector<f64, 6> {
        residual_with_angles(a, b, &[2])
    }
    fn add(&self, x: &SVector<f64, 6>, dx: &SVector<f64, 6>) -> SVector<f64, 6> {
        let mut y = x + dx;
        y[2] = ukf_core::wrap_angle(y[2]);
        y
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 6, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 6> {
        mean_with_angles(p, w, n, &[2])
    }
}

impl ProcessModel<6, 2> for Unicycle {
    fn transition(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>, dt: f64) -> SVector<f64, 6> {
        let (s, c) = x[2].sin_cos();
        let v = x[3] * u[0];
        let mut y = *x;
        y[0] += dt * v * (c + x[5] * s);
        y[1] += dt * v * (s - x[5] * c);
        y[2] = ukf_core::wrap_angle(x[2] + dt * x[4] * u[1]);
        y
    }
}

/// Pose measurement [x, y, θ] with a wrapped heading residual.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseSensor;

impl Manifold<3> for PoseSensor {
    fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
        residual_with_angles(a, b, &[2])
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 3, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 3> {
        mean_with_angles(p, w, n, &[2])
    }
}

impl MeasurementModel<6, 3, 2> for PoseSensor {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(x[0], x[1], x[2])
    }
}

/// [`PoseSensor`] declaring that it selects `[x, y, θ]`
/// (`MeasurementModel::SELECTS`): the additive filter's closed-form update.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseSelect;

impl Manifold<3> for PoseSelect {
    fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
        PoseSensor.residual(a, b)
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 3, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 3> {
        PoseSensor.mean(p, w, n)
    }
}

impl MeasurementModel<6, 3, 2> for PoseSelect {
    const SELECTS: Option<[usize; 3]> = Some([0, 1, 2]);
    fn measure(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>) -> SVector<f64, 3> {
        PoseSensor.measure(x, u)
    }
}

pub fn p0() -> SMatrix<f64, 6, 6> {
    SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::new(0.1, 0.1, 0.05, 0.01, 0.01, 0.01))
}
pub fn q() -> SMatrix<f64, 6, 6> {
    SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::new(1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5))
}
pub fn r() -> SMatrix<f64, 3, 3> {
    SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(0.01, 0.01, 0.005))
}
pub fn x0(theta: f64) -> SVector<f64, 6> {
    SVector::<f64, 6>::new(0.0, 0.0, theta, 1.0, 1.0, 0.0)
}

/// The paper's slip kinematics (eqs 5 and 9, explicit Euler) on the joint
/// state `[x, y, θ, i_R, i_L, δ]` with wheel speeds `[ω_L, ω_R]` as input,
/// written out here because `wmr-slip` depends on this crate; the workspace
/// test `tests/paper_model.rs` checks it against `wmr_slip::filter::SlipProcess`.
#[derive(Clone, Copy, Debug)]
pub struct PaperSlip {
    /// Wheel radius (m).
    pub r: f64,
    /// Wheel base (m).
    pub b: f64,
}

impl PaperSlip {
    /// The paper's robot: r = 0.125 m, b = 0.5 m.
    pub const PAPER: PaperSlip = PaperSlip { r: 0.125, b: 0.5 };
}

impl ProcessModel<6, 2> for PaperSlip {
    fn transition(&self, x: &SVector<f64, 6>, u: &SVector<f64, 2>, dt: f64) -> SVector<f64, 6> {
        let (i_r, i_l, delta) = (x[3], x[4], x[5]);
        let vl = self.r * (1.0 - i_l) * u[0];
        let vr = self.r * (1.0 - i_r) * u[1];
        let v = 0.5 * (vl + vr);
        let omega = (vr - vl) / self.b;
        let (s, c) = libm::sincos(x[2]);
        let mut y = *x;
        y[0] = x[0] + dt * (v * (c + delta * s));
        y[1] = x[1] + dt * (v * (s - delta * c));
        y[2] = ukf_core::wrap_angle(x[2] + dt * omega);
        y
    }
}

/// The paper-model filter's initial state: at the origin heading π/4, no
/// slip estimate.
pub fn paper_x0() -> SVector<f64, 6> {
    SVector::<f64, 6>::new(0.0, 0.0, core::f64::consts::FRAC_PI_4, 0.0, 0.0, 0.0)
}

/// The default state hooks, not declared linear: the filters go through
/// them (the reference for the `Manifold::LINEAR` fast path).
#[derive(Clone, Copy, Debug, Default)]
pub struct Hooks;
impl Manifold<6> for Hooks {}

/// The pose `[x, y, θ]` read without wrapping the heading, on a space
/// declared linear (the fast path).
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseFixLinear;
impl Manifold<3> for PoseFixLinear {
    const LINEAR: bool = true;
}
impl MeasurementModel<6, 3, 2> for PoseFixLinear {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(x[0], x[1], x[2])
    }
}

/// [`PoseFixLinear`] through the default hooks.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseFixHooks;
impl Manifold<3> for PoseFixHooks {}
impl MeasurementModel<6, 3, 2> for PoseFixHooks {
    fn measure(&self, x: &SVector<f64, 6>, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(x[0], x[1], x[2])
    }
}
