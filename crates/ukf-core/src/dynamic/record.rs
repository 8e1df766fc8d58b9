//! The dynamic step record, and conversions to and from nalgebra.

use faer::{Mat, MatRef};
use nalgebra::SMatrix;
use nalgebra::SVector;

use crate::chol::Repair;
use crate::record::StepRecord;

/// Every matrix the dynamic record holds, preallocated.
#[derive(Clone, Debug)]
pub struct DynStepRecord {
    /// Prior mean x⁻.
    pub prior_mean: Vec<f64>,
    /// Prior covariance P⁻.
    pub prior_cov: Mat<f64>,
    /// Posterior mean x⁺.
    pub posterior_mean: Vec<f64>,
    /// Posterior covariance P⁺.
    pub posterior_cov: Mat<f64>,
    /// Predicted measurement ŷ⁻.
    pub predicted_measurement: Vec<f64>,
    /// Innovation ν = z ⊖ ŷ⁻.
    pub innovation: Vec<f64>,
    /// Residual ε = z ⊖ h(x⁺).
    pub residual: Vec<f64>,
    /// `P_yy − R`.
    pub measurement_spread: Mat<f64>,
    /// `P_yy`.
    pub innovation_cov: Mat<f64>,
    /// `P_xy`.
    pub cross_cov: Mat<f64>,
    /// Gain K.
    pub gain: Mat<f64>,
    /// The `Q` of the last prediction.
    pub process_noise: Mat<f64>,
    /// The `R` of this update.
    pub measurement_noise: Mat<f64>,
    /// NIS.
    pub nis: f64,
    /// Log-likelihood.
    pub log_likelihood: f64,
    /// Whether a measurement was used.
    pub measured: bool,
    /// Repair of P in the prediction.
    pub predict_repair: Repair,
    /// Repair of P⁻ or P_yy in the update.
    pub update_repair: Repair,
}

impl DynStepRecord {
    pub(crate) fn new(n: usize, m: usize) -> Self {
        Self {
            prior_mean: vec![0.0; n],
            prior_cov: Mat::zeros(n, n),
            posterior_mean: vec![0.0; n],
            posterior_cov: Mat::zeros(n, n),
            predicted_measurement: vec![0.0; m],
            innovation: vec![0.0; m],
            residual: vec![0.0; m],
            measurement_spread: Mat::zeros(m, m),
            innovation_cov: Mat::zeros(m, m),
            cross_cov: Mat::zeros(n, m),
            gain: Mat::zeros(n, m),
            process_noise: Mat::zeros(n, n),
            measurement_noise: Mat::zeros(m, m),
            nis: 0.0,
            log_likelihood: 0.0,
            measured: false,
            predict_repair: Repair::None,
            update_repair: Repair::None,
        }
    }

    /// Copy into a static record of the same sizes.
    pub(crate) fn to_static<const N: usize, const K: usize>(&self, out: &mut StepRecord<N, K>) {
        let v = |s: &[f64]| SVector::<f64, N>::from_column_slice(s);
        let w = |s: &[f64]| SVector::<f64, K>::from_column_slice(s);
        out.prior_mean = v(&self.prior_mean);
        out.posterior_mean = v(&self.posterior_mean);
        out.prior_cov = load_mat(self.prior_cov.as_ref());
        out.posterior_cov = load_mat(self.posterior_cov.as_ref());
        out.predicted_measurement = w(&self.predicted_measurement);
        out.innovation = w(&self.innovation);
        out.residual = w(&self.residual);
        out.measurement_spread = load_mat(self.measurement_spread.as_ref());
        out.innovation_cov = load_mat(self.innovation_cov.as_ref());
        out.cross_cov = load_mat(self.cross_cov.as_ref());
        out.gain = load_mat(self.gain.as_ref());
        out.process_noise = load_mat(self.process_noise.as_ref());
        out.measurement_noise = load_mat(self.measurement_noise.as_ref());
        out.nis = self.nis;
        out.log_likelihood = self.log_likelihood;
        out.measured = self.measured;
        out.predict_repair = self.predict_repair;
        out.update_repair = self.update_repair;
    }
}

pub(crate) fn load_mat<const R: usize, const C: usize>(m: MatRef<'_, f64>) -> SMatrix<f64, R, C> {
    SMatrix::<f64, R, C>::from_fn(|i, j| m[(i, j)])
}

pub(crate) fn as_faer<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(m.as_slice(), R, C)
}
