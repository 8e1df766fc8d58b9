//! A simulated skid-steer robot for `cargo xtask real`: a plant whose turns
//! are mostly skid (the ICR kinematics of `wmr_slip::IcrProcess` with an
//! effective track 1.8 × the geometric one, as issue 22's four-wheel robot
//! measured), and its log, evaluated with the slip-ratio and the ICR model.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use wmr_logs::evaluate::PoseTruth;
use wmr_logs::robotlog::{Channel, Input, RobotLog, Sample};
use wmr_scenario::{Scenario, SlipModel};
use wmr_slip::{IcrParams, Robot};

use super::data::RealLog;

/// The robot: r = 0.1 m, a geometric track of 0.58 m.
pub const ROBOT: Robot = Robot { r: 0.1, b: 0.58 };

/// The plant's true ICRs: an effective track of 1.04 m and the vehicle's
/// ICR 4 cm ahead of the axle centre.
pub const TRUE_ICR: IcrParams = IcrParams {
    y_l: 0.52,
    y_r: -0.52,
    x_v: 0.04,
};

/// The log's rate (s), length (s), the camera's noise (m, m, rad) and the
/// encoders' (rad/s).
const DT: f64 = 0.05;
const LENGTH: f64 = 400.0;
const POSE_STD: [f64; 3] = [0.01, 0.01, 0.01];
const WHEEL_STD: f64 = 0.05;

/// The wheel speeds at `t`: drives with slow weaving, sharper turns and a
/// turn on the spot every 40 s (rad/s).
fn wheels(t: f64) -> [f64; 2] {
    let phase = t % 40.0;
    if (30.0..33.0).contains(&phase) {
        return [-4.0, 4.0];
    }
    let forward = 6.0 + 2.0 * (0.11 * t).sin();
    let turn = 2.5 * (0.37 * t).sin() + 1.5 * (0.05 * t).cos();
    [forward - turn, forward + turn]
}

/// The simulated log and its truth (seed `seed`): the plant integrated in
/// ten Euler substeps per row, the encoders and the camera with white
/// noise.
pub fn log(seed: u64) -> RealLog {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut n = move || -> f64 { StandardNormal.sample(&mut rng) };
    let rows = (LENGTH / DT) as usize;
    let mut pose = [0.0_f64; 3];
    let mut log = RobotLog {
        input: Input::Wheels,
        channels: vec![Channel::Pose],
        samples: Vec::with_capacity(rows),
    };
    let mut truth = PoseTruth::default();
    for k in 0..rows {
        let t = k as f64 * DT;
        let w = wheels(t);
        if k > 0 {
            for _ in 0..10 {
                let [vx, vy, om] = TRUE_ICR.body_velocity(&ROBOT, w);
                let (s, c) = pose[2].sin_cos();
                let h = DT / 10.0;
                pose = [
                    pose[0] + h * (vx * c - vy * s),
                    pose[1] + h * (vx * s + vy * c),
                    pose[2] + h * om,
                ];
            }
        }
        let mut s = Sample {
            t,
            wheels: Some([w[0] + WHEEL_STD * n(), w[1] + WHEEL_STD * n()]),
            readings: [None; 4],
        };
        let z = [0, 1, 2].map(|i| pose[i] + POSE_STD[i] * n());
        s.set_reading(Channel::Pose, [z[0], z[1], wmr_slip::wrap_angle(z[2])]);
        log.samples.push(s);
        truth.t.push(t);
        truth
            .pose
            .push([pose[0], pose[1], wmr_slip::wrap_angle(pose[2])]);
    }
    RealLog { log, truth }
}

/// The skid-steer log's scenario with parameter model `model`: the UTIAS
/// scenario's filter on this robot, at this rate, with the camera's noise.
pub fn scenario(base: &Scenario, model: SlipModel) -> Scenario {
    let mut sc = base.clone();
    sc.name = "skid-steer-sim".into();
    sc.robot = ROBOT;
    sc.ts = DT;
    sc.initial = wmr_slip::Pose::default();
    sc.sensors.stream[0].std = POSE_STD.to_vec();
    sc.estimator.slip.model = model;
    sc.estimator.slip.standstill = 0.0;
    if model == SlipModel::Icr {
        // The ICRs' prior: 0.1 m, so that no sigma point puts the left
        // tread's ICR right of the right one's.
        for p in &mut sc.estimator.p0[3..] {
            *p = 1e-2;
        }
    }
    sc
}
