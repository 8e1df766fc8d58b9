//! The data of `cargo xtask real`: the slip models compared, a log with
//! its truth, and what the task computes.

use wmr_logs::estimate::Estimation;
use wmr_logs::evaluate::{Evaluation, PoseTruth};
use wmr_logs::robotlog::RobotLog;
use wmr_scenario::Scenario;
use wmr_slip::SlipDynamics;

/// The seed of the simulated log.
pub const SIM_SEED: u64 = 7;

/// The slip models compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Model {
    /// The paper's random walk, `q` per step (eq 10).
    RandomWalk,
    /// The random walk in the wheels' travel, `q` per metre.
    Travel,
    /// The Gauss–Markov slip in the wheels' travel (the library default).
    GaussMarkov,
}

impl Model {
    /// Every model.
    pub const ALL: [Model; 3] = [Model::RandomWalk, Model::Travel, Model::GaussMarkov];

    /// The label in the tables.
    pub fn label(self) -> &'static str {
        match self {
            Model::RandomWalk => "random walk (paper, eq 10)",
            Model::Travel => "travel random walk",
            Model::GaussMarkov => "travel Gauss-Markov (default)",
        }
    }

    /// The label in the CSV (no spaces or commas).
    pub fn slug(self) -> &'static str {
        match self {
            Model::RandomWalk => "random_walk",
            Model::Travel => "travel",
            Model::GaussMarkov => "gauss_markov",
        }
    }

    /// `base` with this slip model. The base's slip `q` is per step; the
    /// travel models get the same noise per metre at `speed` (m/s):
    /// `q / (speed · ts)`.
    pub fn scenario(self, base: &Scenario, speed: f64) -> Scenario {
        let mut sc = base.clone();
        let per_metre = 1.0 / (speed * sc.ts);
        let e = &mut sc.estimator;
        e.slip.dynamics = match self {
            Model::RandomWalk => SlipDynamics::RandomWalk,
            Model::Travel => SlipDynamics::Travel,
            Model::GaussMarkov => SlipDynamics::default(),
        };
        if self != Model::RandomWalk {
            for q in &mut e.q[3..] {
                *q *= per_metre;
            }
        }
        sc
    }
}

/// A log and its truth.
pub struct RealLog {
    /// The log (for the UTIAS log: odometry `v, omega` and the Vicon pose
    /// as the camera, only at real Vicon samples).
    pub log: RobotLog,
    /// The truth.
    pub truth: PoseTruth,
}

/// One log's evaluation under one slip model.
pub struct ModelResult {
    /// The model.
    pub model: Model,
    /// The scores.
    pub evaluation: Evaluation,
    /// The largest move of any slip estimate over a standstill of at least
    /// [`STILL_SECONDS`] (the UKF with the tuned noise over the whole
    /// log), and how many such standstills there are.
    pub still_move: (f64, usize),
}

/// A standstill counts from this many seconds.
pub const STILL_SECONDS: f64 = 10.0;

/// Everything `real` computes.
pub struct Computed {
    /// The UTIAS log, per model.
    pub real: Vec<ModelResult>,
    /// The simulated `paper-line` log, per model (the scenario's noise,
    /// which is the simulation's).
    pub sim: Vec<(Model, Evaluation)>,
    /// The default model's UKF with the tuned noise over the whole UTIAS
    /// log (filtered and smoothed slip).
    pub slip: Estimation,
    /// The filters as they were before this study ([`baseline`]), with the
    /// scenario's noise.
    pub baseline: Evaluation,
    /// The simulated skid-steer log, with the slip-ratio and the ICR model
    /// (Gauss–Markov dynamics).
    pub skid: Vec<(wmr_scenario::SlipModel, Evaluation)>,
}

/// The label of a parameter model in the tables.
pub fn kinematics_label(m: wmr_scenario::SlipModel) -> &'static str {
    match m {
        wmr_scenario::SlipModel::Icr => "ICR (skid-steer)",
        _ => "slip ratios (paper)",
    }
}

/// The filters as they were before this study: the paper's random walk,
/// no standstill deadband, the adaptive schemes unguarded.
pub fn baseline(base: &Scenario) -> Scenario {
    let mut sc = Model::RandomWalk.scenario(base, 0.5);
    sc.estimator.slip.standstill = 0.0;
    sc.estimator.adaptive.ratio_max = f64::INFINITY;
    sc.estimator.adaptive.consistency_window = 0;
    sc
}
