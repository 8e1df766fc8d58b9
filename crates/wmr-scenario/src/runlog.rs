//! The records of a run: one [`LogRow`] per step, and the [`RunLog`].

use serde::{Serialize, Serializer};

use crate::kind::Estimator;

/// One logged step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LogRow {
    /// Time (s).
    pub t: f64,
    /// True pose.
    pub x: f64,
    /// True pose.
    pub y: f64,
    /// True heading.
    pub theta: f64,
    /// True (noisy) slip i_L.
    pub i_l: f64,
    /// True (noisy) slip i_R.
    pub i_r: f64,
    /// True (noisy) slip δ.
    pub delta: f64,
    /// Noise-free nominal i_L.
    pub nominal_i_l: f64,
    /// Noise-free nominal i_R.
    pub nominal_i_r: f64,
    /// Noise-free nominal δ.
    pub nominal_delta: f64,
    /// Estimated x.
    pub est_x: f64,
    /// Estimated y.
    pub est_y: f64,
    /// Estimated θ.
    pub est_theta: f64,
    /// Estimated i_L.
    pub est_i_l: f64,
    /// Estimated i_R.
    pub est_i_r: f64,
    /// Estimated δ.
    pub est_delta: f64,
    /// Posterior variance of x.
    pub var_x: f64,
    /// Posterior variance of y.
    pub var_y: f64,
    /// Posterior variance of θ.
    pub var_theta: f64,
    /// Posterior variance of i_R.
    pub var_i_r: f64,
    /// Posterior variance of i_L.
    pub var_i_l: f64,
    /// Posterior variance of δ.
    pub var_delta: f64,
    /// Reference x_r (after the detection policy).
    pub ref_x: f64,
    /// Reference y_r.
    pub ref_y: f64,
    /// The x of the position reading that arrived at this step (a camera
    /// pose of a multi-rate scenario, or the single sensor's pose): what
    /// the robot itself could see of its position; none at steps without
    /// one.
    pub meas_x: Option<f64>,
    /// Its y.
    pub meas_y: Option<f64>,
    /// True e₁ = x − x_r.
    pub e1: f64,
    /// True e₂ = y − y_r.
    pub e2: f64,
    /// True e₃ = θ − θ_r (θ_r of the controller).
    pub e3: f64,
    /// Elliptical distance of the true robot to the nearest obstacle.
    pub d_ro: f64,
    /// V (eq 40) at the true pose.
    pub lyapunov: f64,
    /// V_ob at the true pose.
    pub v_ob: f64,
    /// Commanded v.
    pub v: f64,
    /// Commanded ω.
    pub omega: f64,
    /// The left wheel's actual speed over the step (the command through the
    /// actuator; equal to `cmd_omega_l` with the ideal actuator).
    pub omega_l: f64,
    /// The right wheel's actual speed over the step.
    pub omega_r: f64,
    /// The controller's left wheel command (after saturation and guards).
    pub cmd_omega_l: f64,
    /// The controller's right wheel command.
    pub cmd_omega_r: f64,
    /// NIS of the update (0 without a filter).
    pub nis: f64,
    /// Whether a wheel command saturated.
    pub saturated: bool,
    /// The factor the discrete guards applied to `v` (1: inactive).
    pub guard_scale: f64,
    /// The obstacle region of the true pose (logged as its code: 0
    /// outside, 1 detection, 2 avoidance).
    pub region: Region,
    /// Whether the reference was frozen.
    pub frozen: bool,
    /// Whether the true robot was on a terrain patch.
    pub on_patch: bool,
    /// Obstacles the controller knew of (all of them without ultrasonic
    /// sensing).
    pub known_obstacles: usize,
    /// Readings fused at this step (1 per step for the single-sensor
    /// kinds).
    pub fused: usize,
    /// Readings rejected by the innovation gate at this step.
    pub gated: usize,
}

/// A complete run.
#[derive(Clone, Debug)]
pub struct RunLog {
    /// The estimator used.
    pub filter: Estimator,
    /// The seed.
    pub seed: u64,
    /// One row per step.
    pub rows: Vec<LogRow>,
    /// Steps at which the *estimated* pose was inside an avoidance region
    /// (the controller then stops the wheels).
    pub estimate_collisions: usize,
}

/// The obstacle region a logged pose is in (eq 22's regions), logged as
/// its code.
///
/// # Example
///
/// ```
/// use wmr_scenario::Region;
/// assert_eq!(Region::Avoidance.code(), 2);
/// assert_eq!(Region::of(avoidance_potential::Region::Detection), Region::Detection);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Region {
    /// Outside every detection region (code 0).
    Outside,
    /// Inside a detection region, outside every avoidance region (code 1).
    Detection,
    /// Inside an avoidance region: a collision (code 2).
    Avoidance,
}

impl Region {
    /// The region of `avoidance-potential`.
    pub fn of(r: avoidance_potential::Region) -> Self {
        match r {
            avoidance_potential::Region::Outside => Region::Outside,
            avoidance_potential::Region::Detection => Region::Detection,
            avoidance_potential::Region::Avoidance => Region::Avoidance,
        }
    }

    /// The code written in `log.csv`.
    pub fn code(self) -> u8 {
        match self {
            Region::Outside => 0,
            Region::Detection => 1,
            Region::Avoidance => 2,
        }
    }
}

impl Serialize for Region {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(self.code())
    }
}
