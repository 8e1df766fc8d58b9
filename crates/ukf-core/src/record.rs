//! The per-step record every filter exposes ([`StepRecord`]), and the
//! pair of records a filter keeps ([`Records`]).

use nalgebra::{SMatrix, SVector};

use crate::chol::Repair;

/// Everything one predict+update produced: what adaptive schemes and
/// diagnostics need. A plain `Copy` struct of fixed-size matrices; filling it
/// allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord<const N: usize, const M: usize> {
    /// Prior mean `x⁻` (eq 15).
    pub prior_mean: SVector<f64, N>,
    /// Prior covariance `P⁻` (eq 15, including `Q`).
    pub prior_cov: SMatrix<f64, N, N>,
    /// Posterior mean `x⁺` (eq 18).
    pub posterior_mean: SVector<f64, N>,
    /// Posterior covariance `P⁺ = P⁻ − K P_yy Kᵀ` (eq 18), computed as
    /// `P⁻ − P_xy Kᵀ` on the lower triangle and mirrored: exactly symmetric.
    pub posterior_cov: SMatrix<f64, N, N>,
    /// Predicted measurement `ŷ⁻ = Σ Wᵐ 𝒴ᵢ`.
    pub predicted_measurement: SVector<f64, M>,
    /// Innovation `ν = z ⊖ ŷ⁻` (prior).
    pub innovation: SVector<f64, M>,
    /// Residual `ε = z ⊖ h(x⁺, u)` (posterior).
    pub residual: SVector<f64, M>,
    /// The sigma-point spread of the predicted measurement,
    /// `Σ Wᶜ (𝒴ᵢ − ŷ⁻)(𝒴ᵢ − ŷ⁻)ᵀ`, i.e. `P_yy − R` in the additive form
    /// (the sum in eq 19).
    pub measurement_spread: SMatrix<f64, M, M>,
    /// Innovation covariance `P_yy` (eq 18, including `R`).
    pub innovation_cov: SMatrix<f64, M, M>,
    /// Cross covariance `P_xy` (eq 18).
    pub cross_cov: SMatrix<f64, N, M>,
    /// Gain `K = P_xy P_yy⁻¹` (eq 18).
    pub gain: SMatrix<f64, N, M>,
    /// The `Q` used in this step's prediction.
    pub process_noise: SMatrix<f64, N, N>,
    /// The `R` used in this step's update.
    pub measurement_noise: SMatrix<f64, M, M>,
    /// Normalised innovation squared `νᵀ P_yy⁻¹ ν` (χ²_M under consistency).
    pub nis: f64,
    /// Gaussian log-likelihood `−½(NIS + ln det(2π P_yy))` of the measurement.
    pub log_likelihood: f64,
    /// `false` if the update was skipped (missing measurement).
    pub measured: bool,
    /// Repair applied to `P` when drawing the prediction's sigma points.
    pub predict_repair: Repair,
    /// Repair applied to `P⁻` (redraw) or `P_yy` in the update.
    pub update_repair: Repair,
}

impl<const N: usize, const M: usize> StepRecord<N, M> {
    pub(crate) fn new(x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Self {
        Self {
            prior_mean: x,
            prior_cov: p,
            posterior_mean: x,
            posterior_cov: p,
            predicted_measurement: SVector::zeros(),
            innovation: SVector::zeros(),
            residual: SVector::zeros(),
            measurement_spread: SMatrix::zeros(),
            innovation_cov: SMatrix::zeros(),
            cross_cov: SMatrix::zeros(),
            gain: SMatrix::zeros(),
            process_noise: SMatrix::zeros(),
            measurement_noise: SMatrix::zeros(),
            nis: 0.0,
            log_likelihood: 0.0,
            measured: false,
            predict_repair: Repair::None,
            update_repair: Repair::None,
        }
    }

    /// A prediction's covariance fields in one pass, with `prior_cov`
    /// holding the points' spread `Σ Wᶜ dx dxᵀ`: `prior_cov` becomes
    /// `P⁻ = spread + Q` (eq 15), `posterior_cov` the same `P⁻` (nothing
    /// measured yet) and `process_noise` `Q`. Each element is stored where
    /// it is kept as it is formed, instead of a copy of each matrix after.
    #[inline]
    pub(crate) fn set_prior_with_noise(&mut self, q: &SMatrix<f64, N, N>) {
        let (pr, po, qn) = (
            self.prior_cov.as_mut_slice(),
            self.posterior_cov.as_mut_slice(),
            self.process_noise.as_mut_slice(),
        );
        for (((a, b), c), &qk) in pr.iter_mut().zip(po).zip(qn).zip(q.as_slice()) {
            let v = *a + qk;
            (*a, *b, *c) = (v, v, qk);
        }
    }

    /// The state correction `K ν` applied in the update.
    pub fn correction(&self) -> SVector<f64, N> {
        self.gain * self.innovation
    }

    /// A skipped update of another sensor: prior and posterior are the
    /// current estimate, the prediction's `Q` and repair come from `prior`.
    pub(crate) fn set_skipped_after<const M2: usize>(
        &mut self,
        x: SVector<f64, N>,
        p: SMatrix<f64, N, N>,
        prior: &StepRecord<N, M2>,
    ) {
        self.prior_mean = x;
        self.prior_cov = p;
        self.process_noise = prior.process_noise;
        self.predict_repair = prior.predict_repair;
        self.set_skipped(x, p);
    }

    pub(crate) fn set_skipped(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) {
        self.posterior_mean = x;
        self.posterior_cov = p;
        self.innovation = SVector::zeros();
        self.residual = SVector::zeros();
        self.gain = SMatrix::zeros();
        self.nis = 0.0;
        self.log_likelihood = 0.0;
        self.measured = false;
        self.update_repair = Repair::None;
    }
}

/// Two step records, one current and one being written: a step fills the
/// pending one and flips only on success, so a failed step leaves the
/// current record (and the filter) untouched without copying records.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Records<const N: usize, const M: usize> {
    slots: [StepRecord<N, M>; 2],
    cur: usize,
}

impl<const N: usize, const M: usize> Records<N, M> {
    pub(crate) fn new(x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Self {
        let r = StepRecord::new(x, p);
        Self {
            slots: [r, r],
            cur: 0,
        }
    }
    pub(crate) fn current(&self) -> &StepRecord<N, M> {
        &self.slots[self.cur]
    }
    pub(crate) fn pending(&mut self) -> &mut StepRecord<N, M> {
        &mut self.slots[1 - self.cur]
    }
    /// The current record and the pending one, for an update that reads the
    /// prediction's record while writing the next.
    pub(crate) fn split(&mut self) -> (&StepRecord<N, M>, &mut StepRecord<N, M>) {
        let [a, b] = &mut self.slots;
        if self.cur == 0 { (a, b) } else { (b, a) }
    }
    /// Make the pending record current.
    pub(crate) fn commit(&mut self) -> &StepRecord<N, M> {
        self.cur = 1 - self.cur;
        &self.slots[self.cur]
    }
    /// A skipped update: the pending record is the current one, marked unmeasured.
    pub(crate) fn skip(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> &StepRecord<N, M> {
        let cur = self.slots[self.cur];
        let pend = self.pending();
        *pend = cur;
        pend.set_skipped(x, p);
        self.commit()
    }
    /// A skipped update of another sensor after the filter's record `prior`
    /// ([`StepRecord::set_skipped_after`] on a copy of the current record).
    pub(crate) fn skip_after<const M2: usize>(
        &mut self,
        x: SVector<f64, N>,
        p: SMatrix<f64, N, N>,
        prior: &StepRecord<N, M2>,
    ) -> &StepRecord<N, M> {
        let cur = self.slots[self.cur];
        let pend = self.pending();
        *pend = cur;
        pend.set_skipped_after(x, p, prior);
        self.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prior_pass_writes_each_field_as_its_own_sum() {
        let spread = SMatrix::<f64, 3, 3>::from_fn(|i, j| 0.1 + (i * 3 + j) as f64 / 7.0);
        let q = SMatrix::<f64, 3, 3>::from_fn(|i, j| 1e-3 * (1 + i + j) as f64);
        let mut rec = StepRecord::<3, 2>::new(SVector::zeros(), SMatrix::repeat(f64::NAN));
        rec.prior_cov = spread;
        rec.process_noise = SMatrix::repeat(f64::NAN);
        rec.set_prior_with_noise(&q);
        assert_eq!(rec.prior_cov, spread + q);
        assert_eq!(rec.posterior_cov, spread + q);
        assert_eq!(rec.process_noise, q);
    }
}
