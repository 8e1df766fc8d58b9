//! # wmr-slip
//!
//! Kinematics of a differential-drive wheeled mobile robot whose wheels slip
//! (Cui et al., section 2, eqs 1–9): longitudinal slip ratios `i_L`, `i_R`
//! and lateral slip `δ = tan α`.
//!
//! - [`SlipParams`] (named fields, Assumptions 1–2 with margins) and
//!   [`Robot`] geometry.
//! - [`t_matrix`] / [`t_inverse`] (eqs 6–8, typed error near `i = 1`),
//!   [`body_velocity`], [`wheel_speeds`], [`pose_rate`] (eq 9),
//!   [`kinematics`] (eq 5).
//! - Wheel-speed saturation with a per-wheel `ω_max` ([`WheelLimits`]) and a
//!   policy ([`Saturation`]): clip each wheel, or scale both to keep the
//!   curvature (Remark 6, generalised).
//! - [`Actuator`]: each wheel's drive as a first-order lag with an
//!   acceleration limit (ideal by default), for the plant.
//! - [`Integrator`]: explicit Euler (the paper), RK4, and the exact arc for
//!   held inputs.
//! - [`Gearmotor`]: a motor's speed limit through a reduction gear, as a
//!   wheel-speed limit.
//! - [`Terrain`]: slip that depends on the position, from [`Patch`]es
//!   (circles or polygons, e.g. sand) with their own profiles.
//! - [`SlipProfile`]: the true slip over time from composable, serde-able
//!   [`Profile`]s with clipped Gaussian noise from a seeded RNG.
//! - [`SlipDynamics`]: how the estimated slip evolves (the paper's random
//!   walk, or driven by the wheels' travel, optionally mean-reverting) and
//!   [`SlipBounds`] that keep it physical.
//! - [`IcrProcess`]: a skid-steer robot's kinematics by instantaneous
//!   centres of rotation (Martínez 2005, Mandow 2007), the ICRs as states.
//! - [`filter`]: `ukf-core` models on the joint state
//!   `[x, y, θ, i_R, i_L, δ]` (eqs 10–11) with pose, velocity, or
//!   pose+velocity measurements and wrapped headings.
//!
//! `no_std` + `alloc` (profiles use `Box`/`Vec`); `std` is the default.
//!
//! # Example
//!
//! ```
//! use wmr_slip::{body_velocity, wheel_speeds, BodyVelocity, Integrator, Pose, Robot, SlipParams};
//! let slip = SlipParams { i_l: 0.15, i_r: -0.15, delta: 0.1 };
//! // Wheel speeds that realise v = 2 m/s, ω = 0 despite the slip (eq 8).
//! let w = wheel_speeds(&Robot::PAPER, &slip, &BodyVelocity { v: 2.0, omega: 0.0 }, 1e-6)?;
//! let body = body_velocity(&Robot::PAPER, &slip, &w);
//! let p = Integrator::Exact.step(&Pose::default(), &slip, &body, 1.0)?;
//! // The lateral slip pushes the robot off its heading by α = atan 0.1.
//! assert!((p.y / p.x + 0.1).abs() < 1e-12);
//! # Ok::<(), wmr_slip::SlipError>(())
//! ```

#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

extern crate alloc;

mod actuator;
mod dynamics;
mod error;
pub mod filter;
mod integrate;
mod kinematics;
mod params;
mod profile;
mod skid;
mod terrain;

pub use actuator::{Actuator, Gearmotor};
pub use dynamics::{SlipBounds, SlipDynamics, standstill, wheel_travel};
pub use error::{SlipError, SlipField};
pub use integrate::Integrator;
pub use kinematics::{
    BodyVelocity, Pose, PoseRate, Saturation, WheelLimits, WheelSpeeds, body_velocity, kinematics,
    motion_direction, pose_rate, saturate, t_inverse, t_matrix, wheel_speeds,
};
pub use params::{Robot, SlipParams};
pub use profile::{Profile, Segment, SlipNoise, SlipProfile};
pub use skid::{IcrParams, IcrProcess};
pub use terrain::{Patch, Shape, Terrain};
/// Wrap an angle into `[-π, π)` (re-exported from `ukf-core`).
pub use ukf_core::wrap_angle;
