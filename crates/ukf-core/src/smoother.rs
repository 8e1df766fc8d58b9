//! The unscented Rauch–Tung–Striebel smoother (Särkkä 2008): a backward pass
//! over the posteriors of any forward filter.

use nalgebra::{SMatrix, SVector};

use crate::chol::{CholeskyPolicy, cholesky, symmetrize};
use crate::error::{Quantity, UkfError};
use crate::finite::{check_dt, check_finite};
use crate::model::{Manifold, ProcessModel};
use crate::options::FilterOptions;
use crate::sigma::SigmaWeights;
use crate::transform::unscented_transform_on;

/// One step of a forward pass, as the smoother reads it: the filtered
/// posterior at this step, and the prediction that led *into* it (its input,
/// time step and process noise; ignored for the first step).
///
/// [`UnscentedRts::smooth`] replaces `mean` and `cov` with the smoothed ones.
///
/// # Example
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// let s = ukf_core::RtsStep::<2, 1> {
///     mean: SVector::zeros(),
///     cov: SMatrix::identity(),
///     u: SVector::zeros(),
///     dt: 0.1,
///     q: SMatrix::identity() * 1e-3,
/// };
/// assert_eq!(s.cov[(1, 1)], 1.0);
/// ```
///
/// # References
///
/// S. Särkkä, "Unscented Rauch–Tung–Striebel smoother", IEEE Trans.
/// Automatic Control 53(3), 2008, eqs 21–24.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RtsStep<const N: usize, const U: usize> {
    /// The filtered mean `m_k` (after every update at this step).
    pub mean: SVector<f64, N>,
    /// The filtered covariance `P_k`.
    pub cov: SMatrix<f64, N, N>,
    /// The input of the prediction from the previous step into this one.
    pub u: SVector<f64, U>,
    /// The time step of that prediction (irregular steps are fine).
    pub dt: f64,
    /// The process noise `Q` of that prediction, as the forward filter used
    /// it (an adaptive filter's `Q` of the time: [`StepRecord::process_noise`](crate::StepRecord::process_noise)).
    pub q: SMatrix<f64, N, N>,
}

/// The unscented RTS smoother for a process model with additive noise
/// (eq 11): `x_{k+1} = f(x_k, u, dt) + w`, `w ~ N(0, Q_k)`.
///
/// For each step `k`, backwards from the last but one, with the sigma points
/// of `N(m_k, P_k)` (Särkkä 2008, eqs 21–24):
///
/// - `m⁻ = Σ Wᵐ f(𝒳ᵢ)`, `P⁻ = Σ Wᶜ (f(𝒳ᵢ) ⊖ m⁻)(…)ᵀ + Q_{k+1}`,
///   `C = Σ Wᶜ (𝒳ᵢ ⊖ m_k)(f(𝒳ᵢ) ⊖ m⁻)ᵀ`;
/// - `G = C (P⁻)⁻¹`;
/// - `mˢ_k = m_k ⊕ G (mˢ_{k+1} ⊖ m⁻)`,
///   `Pˢ_k = P_k + G (Pˢ_{k+1} − P⁻) Gᵀ`.
///
/// The smoother needs only the posteriors, so it works after any forward
/// filter of this crate (additive, square-root, augmented with additive
/// noise, adaptive), with several sensors, and with steps where nothing was
/// measured (the posterior is then the prior). Each step's own `Q` is used:
/// a step with more process noise trusts the future less. It works on fixed
/// sizes and allocates nothing; the caller owns the slice of steps.
///
/// # Example
///
/// A 1-D random walk measured at both ends: the smoothed middle is pulled
/// towards the last measurement and is more certain than the filtered one.
///
/// ```
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::{Euclidean, FilterOptions, ProcessModel, RtsStep, UnscentedRts};
/// struct Walk;
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// let q = SMatrix::<f64, 1, 1>::new(0.1);
/// let step = |m: f64, p: f64| RtsStep { mean: SVector::<f64, 1>::new(m), cov: SMatrix::<f64, 1, 1>::new(p), u: SVector::zeros(), dt: 1.0, q };
/// // Filtered: 0 measured, then two predictions, then 1 measured precisely.
/// let mut steps = [step(0.0, 0.01), step(0.0, 0.11), step(0.9, 0.001)];
/// let rts = UnscentedRts::<1, 3, _>::new(Euclidean, FilterOptions::default())?;
/// rts.smooth(&Walk, &mut steps)?;
/// assert!(steps[1].mean[0] > 0.0 && steps[1].cov[(0, 0)] < 0.11);
/// assert_eq!(steps[2].mean[0], 0.9); // the last step is already smoothed
/// # Ok::<(), ukf_core::UkfError>(())
/// ```
///
/// # References
///
/// - S. Särkkä, "Unscented Rauch–Tung–Striebel smoother", IEEE Trans.
///   Automatic Control 53(3), 845–849, 2008.
/// - H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of
///   linear dynamic systems", AIAA Journal 3(8), 1965 (the linear smoother
///   this one equals on linear models).
/// - FilterPy's `UnscentedKalmanFilter.rts_smoother` accepts per-step `Qs`
///   but uses the filter's own `Q` (FilterPy pull request #279); here the
///   step's `q` is what enters `P⁻`.
#[derive(Clone, Debug)]
pub struct UnscentedRts<const N: usize, const S: usize, X> {
    space: X,
    weights: SigmaWeights<S>,
    cholesky: CholeskyPolicy,
}

impl<const N: usize, const S: usize, X: Manifold<N>> UnscentedRts<N, S, X> {
    /// A smoother on the state hooks `space` with the sigma-point family and
    /// Cholesky policy of `options` (use the forward filter's).
    ///
    /// # Errors
    ///
    /// Sigma-family and policy errors, as for the filters.
    pub fn new(space: X, options: FilterOptions) -> Result<Self, UkfError> {
        options.cholesky.validate()?;
        Ok(Self {
            space,
            weights: options.family.weights::<S>(N)?,
            cholesky: options.cholesky,
        })
    }

    /// Smooth `steps` in place, in one backward pass: on return every `mean`
    /// and `cov` is the smoothed one. The last step's posterior is its own
    /// smoothed estimate.
    ///
    /// # Errors
    ///
    /// [`UkfError::Smoothing`] naming the step and the quantity:
    ///
    /// - a non-finite mean, covariance, input or `Q`, or a `dt ≤ 0`: found
    ///   before anything is written, so the steps are unchanged;
    /// - a covariance the Cholesky policy does not factorise, or a
    ///   non-finite output of `f`, at step `k`: steps after `k` are then
    ///   smoothed and steps up to `k` are as given.
    pub fn smooth<const U: usize, F: ProcessModel<N, U> + ?Sized>(
        &self,
        f: &F,
        steps: &mut [RtsStep<N, U>],
    ) -> Result<(), UkfError> {
        for (k, s) in steps.iter().enumerate() {
            let at = |quantity| UkfError::Smoothing { step: k, quantity };
            check_finite(&s.mean, Quantity::State).map_err(|_| at(Quantity::State))?;
            if !crate::all_finite(s.cov.as_slice()) {
                return Err(at(Quantity::StateCovariance));
            }
            if k > 0 {
                check_dt(s.dt).map_err(|_| at(Quantity::TimeStep))?;
                check_finite(&s.u, Quantity::Input).map_err(|_| at(Quantity::Input))?;
                if !crate::all_finite(s.q.as_slice()) {
                    return Err(at(Quantity::ProcessNoise));
                }
            }
        }
        // Step k reads its own filtered values and only the prediction
        // (u, dt, Q) of step k + 1, so the pass can overwrite as it goes.
        for k in (0..steps.len().saturating_sub(1)).rev() {
            let (here, ahead) = steps[k..].split_at_mut(1);
            self.backward(f, &mut here[0], &ahead[0], k)?;
        }
        Ok(())
    }

    /// One backward step (eqs 21–24 of Särkkä 2008) from the filtered
    /// `here` and the already smoothed `ahead` (with the prediction into
    /// it), written over `here` (whose filtered values are read first). On
    /// error `here` is unchanged.
    fn backward<const U: usize, F: ProcessModel<N, U> + ?Sized>(
        &self,
        f: &F,
        here: &mut RtsStep<N, U>,
        ahead: &RtsStep<N, U>,
        k: usize,
    ) -> Result<(), UkfError> {
        let at = |quantity| UkfError::Smoothing { step: k, quantity };
        let t = unscented_transform_on(
            &self.weights,
            &here.mean,
            &here.cov,
            self.cholesky,
            &self.space,
            &self.space,
            |x| f.transition(x, &ahead.u, ahead.dt),
        )
        .map_err(|e| match e {
            UkfError::NonFinite(_) => at(Quantity::ProcessModelOutput),
            _ => at(Quantity::StateCovariance),
        })?;
        let p_pred = symmetrize(&(t.cov + ahead.q));
        let factor = cholesky(&p_pred, self.cholesky, Quantity::StateCovariance)
            .map_err(|_| at(Quantity::StateCovariance))?;
        // G = C (P⁻)⁻¹, from P⁻ Gᵀ = Cᵀ.
        let g = factor.solve(&t.cross_cov.transpose()).transpose();
        let dm = self.space.residual(&ahead.mean, &t.mean);
        let m = self.space.add(&here.mean, &(g * dm));
        let p = symmetrize(&(here.cov + g * (ahead.cov - factor.matrix) * g.transpose()));
        if !crate::all_finite(m.as_slice()) || !crate::all_finite(p.as_slice()) {
            return Err(at(Quantity::ProcessModelOutput));
        }
        (here.mean, here.cov) = (m, p);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;
    use crate::{Euclidean, MeasurementModel, SigmaFilter, Ukf};

    /// A constant-velocity model with an acceleration input: linear.
    struct Cv;
    impl Manifold<1> for Cv {}
    impl ProcessModel<2, 1> for Cv {
        fn transition(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>, dt: f64) -> SVector<f64, 2> {
            a_of(dt) * x + b_of(dt) * u
        }
    }
    impl MeasurementModel<2, 1, 1> for Cv {
        fn measure(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(x[0])
        }
    }
    fn a_of(dt: f64) -> SMatrix<f64, 2, 2> {
        SMatrix::<f64, 2, 2>::new(1.0, dt, 0.0, 1.0)
    }
    fn b_of(dt: f64) -> SMatrix<f64, 2, 1> {
        SMatrix::<f64, 2, 1>::new(0.5 * dt * dt, dt)
    }
    fn q_of(dt: f64, s: f64) -> SMatrix<f64, 2, 2> {
        SMatrix::<f64, 2, 2>::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * s
    }

    /// The data: irregular steps, a Q that changes along the pass, and
    /// steps without a measurement.
    fn data() -> Vec<(f64, f64, f64, Option<f64>)> {
        (0..60)
            .map(|k| {
                let kf = k as f64;
                let dt = 0.05 + 0.03 * ((kf * 0.7).sin() + 1.0);
                let s = if k < 30 { 0.2 } else { 3.0 };
                let u = (kf * 0.3).cos();
                let z = (k % 4 != 2).then(|| (kf * 0.11).sin() * 2.0 + 0.1 * (kf * 1.7).cos());
                (dt, s, u, z)
            })
            .collect()
    }

    /// The linear Kalman filter and RTS smoother, written out with matrix
    /// inverses: an implementation independent of the sigma points.
    fn linear_rts(r: f64) -> Vec<(SVector<f64, 2>, SMatrix<f64, 2, 2>)> {
        let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let mut m = SVector::<f64, 2>::new(0.0, 1.0);
        let mut p = SMatrix::<f64, 2, 2>::identity();
        let mut filt = Vec::new();
        let mut preds = Vec::new();
        for (k, (dt, s, u, z)) in data().into_iter().enumerate() {
            if k > 0 {
                m = a_of(dt) * m + b_of(dt) * SVector::<f64, 1>::new(u);
                p = a_of(dt) * p * a_of(dt).transpose() + q_of(dt, s);
            }
            preds.push((m, p));
            if let Some(z) = z {
                let sy = (h * p * h.transpose())[(0, 0)] + r;
                let kg = p * h.transpose() / sy;
                m += kg * (z - (h * m)[(0, 0)]);
                p -= kg * sy * kg.transpose();
            }
            filt.push((m, p));
        }
        let d = data();
        let mut out = filt.clone();
        for k in (0..out.len() - 1).rev() {
            let a = a_of(d[k + 1].0);
            let (mp, pp) = preds[k + 1];
            let g = filt[k].1 * a.transpose() * pp.try_inverse().unwrap();
            out[k].0 = filt[k].0 + g * (out[k + 1].0 - mp);
            out[k].1 = filt[k].1 + g * (out[k + 1].1 - pp) * g.transpose();
        }
        out
    }

    fn forward(r: f64) -> Vec<RtsStep<2, 1>> {
        let mut f = Ukf::<2, 1, 1, 5>::new(
            SVector::<f64, 2>::new(0.0, 1.0),
            SMatrix::identity(),
            q_of(0.1, 1.0),
            SMatrix::<f64, 1, 1>::new(r),
            FilterOptions::default(),
        )
        .unwrap();
        let mut steps = Vec::new();
        for (k, (dt, s, u, z)) in data().into_iter().enumerate() {
            let u = SVector::<f64, 1>::new(u);
            if k > 0 {
                f.set_process_noise(q_of(dt, s)).unwrap();
                f.predict(&Cv, &u, dt).unwrap();
            }
            let z = z.map(SVector::<f64, 1>::new);
            f.update_with(&Cv, z.as_ref(), &u, None).unwrap();
            steps.push(RtsStep {
                mean: f.state(),
                cov: f.covariance(),
                u,
                dt,
                q: q_of(dt, s),
            });
        }
        steps
    }

    #[test]
    fn equals_the_linear_rts_smoother_on_a_linear_model() {
        let r = 0.04;
        let mut steps = forward(r);
        let rts = UnscentedRts::<2, 5, _>::new(Euclidean, FilterOptions::default()).unwrap();
        rts.smooth(&Cv, &mut steps).unwrap();
        let lin = linear_rts(r);
        for (k, (s, (m, p))) in steps.iter().zip(&lin).enumerate() {
            assert!((s.mean - m).amax() < 1e-9, "step {k}: {} vs {m}", s.mean);
            assert!((s.cov - p).amax() < 1e-9, "step {k}");
        }
        // The smoother did something: the first step moved from its filtered value.
        assert!((forward(r)[0].mean - steps[0].mean).amax() > 1e-3);
    }

    #[test]
    fn each_step_uses_its_own_q() {
        // FilterPy's rts_smoother ignores its Qs: smoothing with one Q for
        // every step would not match the linear smoother with the real ones.
        let r = 0.04;
        let mut wrong = forward(r);
        for s in &mut wrong {
            s.q = q_of(0.1, 1.0);
        }
        let rts = UnscentedRts::<2, 5, _>::new(Euclidean, FilterOptions::default()).unwrap();
        rts.smooth(&Cv, &mut wrong).unwrap();
        let lin = linear_rts(r);
        let worst = wrong
            .iter()
            .zip(&lin)
            .map(|(s, (m, _))| (s.mean - m).amax())
            .fold(0.0, f64::max);
        assert!(worst > 1e-3, "{worst}");
    }

    #[test]
    fn a_bad_step_is_named_and_nothing_changes() {
        let mut steps = forward(0.04);
        steps[17].dt = 0.0;
        let before = steps.clone();
        let rts = UnscentedRts::<2, 5, _>::new(Euclidean, FilterOptions::default()).unwrap();
        assert_eq!(
            rts.smooth(&Cv, &mut steps),
            Err(UkfError::Smoothing {
                step: 17,
                quantity: Quantity::TimeStep
            })
        );
        assert_eq!(steps, before);
        steps[17].dt = 0.1;
        steps[5].cov[(0, 0)] = -1.0;
        let before = steps.clone();
        let e = rts.smooth(&Cv, &mut steps).unwrap_err();
        assert_eq!(
            e,
            UkfError::Smoothing {
                step: 5,
                quantity: Quantity::StateCovariance
            }
        );
        // Up to the failing step, the steps are as given.
        assert_eq!(steps[..=5], before[..=5]);
        // An empty pass and a single step are fine.
        rts.smooth(&Cv, &mut []).unwrap();
        let mut one = [before[0]];
        rts.smooth(&Cv, &mut one).unwrap();
        assert_eq!(one[0], before[0]);
    }
}
