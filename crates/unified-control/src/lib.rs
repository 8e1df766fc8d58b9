//! # unified-control
//!
//! The unified tracking and obstacle-avoidance controller of Cui et al.
//! (section 4, eqs 25–48) for a differential-drive robot with slip:
//!
//! - `E = e + ∇V_ob` (eq 26), `θ_r` from `E` in the stable sign convention
//!   ([`SignConvention`]; the paper's printed signs make `V̇ > 0`);
//! - a causal `θ̇_r` ([`ThetaRate`]; eq 29 as printed is a forward
//!   difference), computed on the unwrapped `θ_r`;
//! - three tracking laws ([`Law`]): the paper's eq 33 as printed, the
//!   repaired feed-forward law (default; the tracking error converges to
//!   zero outside the detection region and the commands stay smooth), and
//!   the Kanayama et al. (1990) baseline, each computed by one function per
//!   equation in [`equations`];
//! - `v`, `ω` and the wheel speeds through the estimated `T̂⁻¹`
//!   (eq 34) with saturation, and the `E = 0` singularity (Remark 7);
//! - the reference inside the detection region ([`DetectionPolicy`]:
//!   Assumption 4's freeze, a freeze that resumes, or a reference that keeps
//!   moving);
//! - an optional discrete-time barrier against tunnelling through the
//!   avoidance radius ([`DiscreteBarrier`]);
//! - the Lyapunov function and its derivative ([`lyapunov`]);
//! - a safety filter behind any law ([`SafetyFilter`]): the closest wheel
//!   command from which the robot can still stop outside every avoidance
//!   region under the drive's lag and acceleration limit (R29).
//!
//! `no_std`.
//!
//! # Example
//!
//! ```
//! use avoidance_potential::Obstacle;
//! use unified_control::{ControllerConfig, DetectionPolicy, ReferenceGovernor, UnicycleReference, UnifiedController};
//! use wmr_slip::{Pose, SlipParams};
//! let ob = [Obstacle::circle(8.0, 10.0, 2.0, 4.0)?];
//! let line = UnicycleReference { x0: 0.0, y0: 0.0, theta0: core::f64::consts::FRAC_PI_4, v: 2.0, omega: 0.0 };
//! let mut gov = ReferenceGovernor::new(line, DetectionPolicy::default());
//! let mut ctl = UnifiedController::new(ControllerConfig::paper())?;
//! let pose = Pose { x: -2.0, y: -2.0, theta: core::f64::consts::FRAC_PI_4 };
//! let r = gov.reference(0.0, ob[0].region(pose.x, pose.y), &ob);
//! let out = ctl.step(&pose, &SlipParams::NONE, &r, &ob)?;
//! assert!(out.saturated); // 2.8 m behind with k₁ = 50: the wheels are at ω_max
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod config;
pub mod equations;
mod error;
mod law;
pub mod lyapunov;
mod reference;
mod safety;

pub use config::{
    ControlOutput, ControllerConfig, DRIVE_SPEED_LENGTH, DRIVE_SPEED_TIME, DiscreteBarrier, Gains,
    KanayamaGains, Law, Parking, Reference, SCHEDULE_ACCEL_SHARE, SCHEDULE_MIN_FEEDBACK,
    SignConvention, ThetaRate,
};
pub use error::ControlError;
pub use law::UnifiedController;
pub use reference::{
    DetectionPolicy, RefSample, ReferenceGovernor, Stop, TimeScaled, Trajectory, UnicycleReference,
};
pub use safety::{Belief, Filtered, Guarded, SafetyFilter, SafetyMargins, WheelLaw};
