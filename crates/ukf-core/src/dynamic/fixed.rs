//! [`Fixed`]: a [`DynUkf`] whose sizes were checked once, as a
//! [`SigmaFilter`].

use faer::MatRef;
use nalgebra::SMatrix;
use nalgebra::SVector;

use crate::error::{Quantity, UkfError};
use crate::filter::{Sensor, SigmaFilter};
use crate::model::{MeasurementModel, ProcessModel};
use crate::options::FilterOptions;
use crate::record::{Records, StepRecord};

use super::filter::DynUkf;
use super::models::{DynManifold, StaticModel};
use super::record::{as_faer, load_mat};

/// A [`DynUkf`] whose sizes were checked once against `N` (state), `M`
/// (own sensor) and `U` (input), so that it implements [`SigmaFilter`] with
/// the static models and records of the other filters. The state hooks `X`
/// stay dynamic (e.g. [`DynAngles`](super::DynAngles), or any static [`Manifold`](crate::Manifold) through
/// [`StaticModel`]).
///
/// The first update with a sensor of a new dimension reserves its
/// workspace; call [`DynUkf::reserve_sensor`] before wrapping to keep every
/// step allocation-free.
///
/// # Example
///
/// ```
/// use faer::Mat;
/// use nalgebra::{SMatrix, SVector};
/// use ukf_core::dynamic::{DynEuclidean, DynUkf, Fixed};
/// use ukf_core::{FilterOptions, Manifold, MeasurementModel, ProcessModel, SigmaFilter};
/// struct Walk;
/// impl Manifold<1> for Walk {}
/// impl ProcessModel<1, 1> for Walk {
///     fn transition(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>, _dt: f64) -> SVector<f64, 1> { *x }
/// }
/// impl MeasurementModel<1, 1, 1> for Walk {
///     fn measure(&self, x: &SVector<f64, 1>, _u: &SVector<f64, 1>) -> SVector<f64, 1> { *x }
/// }
/// let c = |v: f64| Mat::<f64>::from_fn(1, 1, |_, _| v);
/// let d = DynUkf::new(DynEuclidean, &[0.0], c(1.0), c(0.01), c(0.1), 1, FilterOptions::default())?;
/// let mut f = Fixed::<1, 1, 1, _>::new(d)?;
/// let u = SVector::<f64, 1>::zeros();
/// f.predict(&Walk, &u, 0.1)?;
/// let rec = f.update(&Walk, &SVector::<f64, 1>::new(1.0), &u)?;
/// assert!((rec.posterior_mean[0] - 1.01 / 1.11).abs() < 1e-12);
/// # Ok::<(), ukf_core::UkfError>(())
/// ```
#[derive(Debug)]
pub struct Fixed<const N: usize, const M: usize, const U: usize, X> {
    pub(crate) inner: DynUkf<X>,
    pub(crate) records: Records<N, M>,
}

impl<const N: usize, const M: usize, const U: usize, X: DynManifold> Fixed<N, M, U, X> {
    /// Wrap `inner` after checking its sizes.
    ///
    /// # Errors
    ///
    /// [`UkfError::DimensionMismatch`] unless the state, own-sensor and
    /// input sizes are `N`, `M` and `U`.
    pub fn new(inner: DynUkf<X>) -> Result<Self, UkfError> {
        for (expected, found) in [(N, inner.st.n), (M, inner.own.dim()), (U, inner.st.u_dim)] {
            if expected != found {
                return Err(UkfError::DimensionMismatch { expected, found });
            }
        }
        let mut records = Records::new(SVector::zeros(), SMatrix::zeros());
        inner.own.record.to_static(records.pending());
        records.commit();
        Ok(Self { inner, records })
    }
    /// Build the dynamic filter from static matrices (the sizes are then
    /// right by construction): as [`DynUkf::new`], then [`Fixed::new`].
    ///
    /// # Errors
    ///
    /// As [`DynUkf::new`].
    pub fn from_static(
        space: X,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
        options: FilterOptions,
    ) -> Result<Self, UkfError> {
        let own = |m: MatRef<'_, f64>| m.to_owned();
        let d = DynUkf::new(
            space,
            x0.as_slice(),
            own(as_faer(&p0)),
            own(as_faer(&q)),
            own(as_faer(&r)),
            U,
            options,
        )?;
        Self::new(d)
    }
    /// The dynamic filter.
    pub fn inner(&self) -> &DynUkf<X> {
        &self.inner
    }
    /// Unwrap.
    pub fn into_inner(self) -> DynUkf<X> {
        self.inner
    }
    /// Copy the own record into the static double buffer.
    pub(crate) fn sync(&mut self) -> &StepRecord<N, M> {
        self.inner.own.record.to_static(self.records.pending());
        self.records.commit()
    }
}

impl<const N: usize, const M: usize, const U: usize, X: DynManifold> SigmaFilter<N, M, U>
    for Fixed<N, M, U, X>
{
    fn predict<F: ProcessModel<N, U> + ?Sized>(
        &mut self,
        f: &F,
        u: &SVector<f64, U>,
        dt: f64,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.inner
            .predict(&StaticModel::<&F, N, M, U>(f), u.as_slice(), dt)?;
        Ok(self.sync())
    }

    fn update_with<H: MeasurementModel<N, M, U> + ?Sized>(
        &mut self,
        h: &H,
        z: Option<&SVector<f64, M>>,
        u: &SVector<f64, U>,
        r: Option<&SMatrix<f64, M, M>>,
    ) -> Result<&StepRecord<N, M>, UkfError> {
        self.inner.update_with(
            &StaticModel::<&H, N, M, U>(h),
            z.map(|z| z.as_slice()),
            u.as_slice(),
            r.map(as_faer),
        )?;
        Ok(self.sync())
    }

    fn update_sensor<'s, const K: usize, H: MeasurementModel<N, K, U> + ?Sized>(
        &mut self,
        sensor: &'s mut Sensor<N, K>,
        h: &H,
        z: Option<&SVector<f64, K>>,
        u: &SVector<f64, U>,
    ) -> Result<&'s StepRecord<N, K>, UkfError> {
        self.inner.reserve_sensor(K);
        let rec = self.inner.update_sensor(
            &StaticModel::<&H, N, K, U>(h),
            z.map(|z| z.as_slice()),
            u.as_slice(),
            as_faer(&sensor.r),
        )?;
        rec.to_static(sensor.records.pending());
        Ok(sensor.records.commit())
    }

    fn measurement_spread<const K: usize, H: MeasurementModel<N, K, U> + ?Sized>(
        &mut self,
        h: &H,
        u: &SVector<f64, U>,
    ) -> Result<SMatrix<f64, K, K>, UkfError> {
        if K != M {
            self.inner.reserve_sensor(K);
        }
        let s = self
            .inner
            .spread_into(&StaticModel::<&H, N, K, U>(h), u.as_slice(), K)?;
        Ok(load_mat(s))
    }

    fn state(&self) -> SVector<f64, N> {
        SVector::from_column_slice(self.inner.state())
    }
    fn covariance(&self) -> SMatrix<f64, N, N> {
        load_mat(self.inner.covariance())
    }
    fn process_noise(&self) -> SMatrix<f64, N, N> {
        load_mat(self.inner.process_noise())
    }
    fn measurement_noise(&self) -> SMatrix<f64, M, M> {
        load_mat(self.inner.measurement_noise())
    }
    fn last_step(&self) -> &StepRecord<N, M> {
        self.records.current()
    }
    fn set_process_noise(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        self.inner.set_process_noise(as_faer(&q))
    }
    fn set_measurement_noise(&mut self, r: SMatrix<f64, M, M>) -> Result<(), UkfError> {
        self.inner.set_measurement_noise(as_faer(&r))
    }
    fn set_state(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        self.inner.set_state(x.as_slice(), as_faer(&p))
    }
    fn nees(&self, truth: &SVector<f64, N>) -> Result<f64, UkfError> {
        crate::finite::check_finite(truth, Quantity::State)?;
        let mut e = SVector::<f64, N>::zeros();
        self.inner
            .space()
            .residual(self.inner.state(), truth.as_slice(), e.as_mut_slice());
        crate::likelihood::nees(&e, &self.covariance())
    }
}
