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
