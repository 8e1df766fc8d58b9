//! A run-time-sized additive UKF on faer (feature `dynamic`): the same
//! algorithm, options, Cholesky policies and step record as [`Ukf`](crate::Ukf),
//! for state sizes known only at run time (fleets, large augmented states).
//!
//! Everything is allocated in [`DynUkf::new`]; a predict+update runs in that
//! workspace and allocates nothing (`tests/no_alloc.rs`). The
//! covariance products are faer GEMMs and the factorisations faer's blocked
//! Cholesky, which is what makes it faster than a nalgebra `DMatrix` filter
//! at n ≥ 60 (`docs/performance.md`).

mod checks;
mod filter;
mod fixed;
mod linalg;
mod models;
mod record;
mod simd;
mod state;
mod work;

pub use filter::DynUkf;
pub use fixed::Fixed;
pub use models::{
    DynAngles, DynEuclidean, DynManifold, DynMeasurementModel, DynProcessModel, StaticModel,
};
pub use record::DynStepRecord;
