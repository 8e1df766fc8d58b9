//! The closed loop of the paper's Fig. 3: plant, sensors, estimator,
//! controller.

use avoidance_potential::{Obstacle, Obstacles, Region};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use ukf_adaptive::{
    AdaptOptions, Bounds, CovarianceMatching, ForgettingFactor, InnovationMatching, NoiseAdapter,
    ResidualMatching, SageHusa,
};
use ukf_core::dynamic::{Fixed, StaticModel};
use ukf_core::{AugmentedUkf, MeasurementModel, SigmaFilter, SquareRootUkf, Ukf, UkfError};
use unified_control::{ReferenceGovernor, UnifiedController};
use wmr_slip::filter::{
    PoseSensor, PoseVelocitySensor, SlipProcess, SlipStateSpace, VelocitySensor, idx, join_state,
    split_state,
};
use wmr_slip::{Pose, SlipParams, WheelSpeeds, body_velocity, pose_rate};

use crate::config::{FilterForm, Scenario, SensorKind};
use crate::error::{ScenarioError, StepFailure};

/// The largest adaptive window the runner supports (the window's const
/// capacity).
pub const MAX_WINDOW: usize = 200;

/// Which estimator feeds the controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterKind {
    /// Standard UKF with fixed Q, R (section 3(i)).
    Ukf,
    /// The paper's AUKF: covariance matching of eqs 19–20.
    Aukf,
    /// Innovation-based matching (Mohamed & Schwarz).
    Innovation,
    /// Residual-based matching (Mohamed & Schwarz).
    Residual,
    /// Forgetting factor (Akhlaghi et al.).
    Forgetting,
    /// Sage–Husa.
    SageHusa,
    /// The controller is given the true pose and the true slip.
    Oracle,
    /// The UKF's pose, but the controller assumes no slip.
    SlipBlind,
}

impl FilterKind {
    /// Every kind.
    pub const ALL: [FilterKind; 8] = [
        FilterKind::Ukf,
        FilterKind::Aukf,
        FilterKind::Innovation,
        FilterKind::Residual,
        FilterKind::Forgetting,
        FilterKind::SageHusa,
        FilterKind::Oracle,
        FilterKind::SlipBlind,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Ukf => "ukf",
            FilterKind::Aukf => "aukf",
            FilterKind::Innovation => "innovation",
            FilterKind::Residual => "residual",
            FilterKind::Forgetting => "forgetting",
            FilterKind::SageHusa => "sage-husa",
            FilterKind::Oracle => "oracle",
            FilterKind::SlipBlind => "slip-blind",
        }
    }

    /// Parse a command-line name.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::UnknownFilter`].
    pub fn parse(s: &str) -> Result<Self, ScenarioError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ScenarioError::UnknownFilter(s.to_string()))
    }
}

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
    /// 0 outside, 1 detection, 2 avoidance (true pose).
    pub region: u8,
    /// Whether the reference was frozen.
    pub frozen: bool,
}

/// A complete run.
#[derive(Clone, Debug)]
pub struct RunLog {
    /// The estimator used.
    pub filter: FilterKind,
    /// The seed.
    pub seed: u64,
    /// One row per step.
    pub rows: Vec<LogRow>,
    /// Steps at which the *estimated* pose was inside an avoidance region
    /// (the controller then stops the wheels).
    pub estimate_collisions: usize,
}

/// What an estimator gives the controller, plus diagnostics.
struct Estimate {
    pose: Pose,
    slip: SlipParams,
    var: [f64; 6],
    nis: f64,
}

/// The measurement available at one step (both kinds are always drawn, so
/// the random streams do not depend on the sensor configuration).
struct Measurement {
    pose: [f64; 3],
    velocity: [f64; 3],
}

trait Estimator: Send {
    fn step(
        &mut self,
        k: usize,
        m: &Measurement,
        u_prev: &SVector<f64, 2>,
        truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure>;
}

/// Any `ukf-core` filter (optionally adaptive) on the joint state with
/// measurement size M.
struct FilterEstimator<F, const M: usize, H> {
    filter: F,
    process: SlipProcess,
    h: H,
    pick: fn(&Measurement) -> SVector<f64, M>,
    adapter: Option<Box<dyn NoiseAdapter<6, M> + Send>>,
    ts: f64,
    blind: bool,
}

impl<F, const M: usize, H> Estimator for FilterEstimator<F, M, H>
where
    F: SigmaFilter<6, M, 2> + Send,
    H: MeasurementModel<6, M, 2> + Send,
{
    fn step(
        &mut self,
        k: usize,
        m: &Measurement,
        u_prev: &SVector<f64, 2>,
        _truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure> {
        if k > 0 {
            self.filter
                .predict(&self.process, u_prev, self.ts)
                .map_err(StepFailure::Predict)?;
        }
        let z = (self.pick)(m);
        let nis = self
            .filter
            .update(&self.h, &z, u_prev)
            .map_err(StepFailure::Update)?
            .nis;
        if let Some(a) = self.adapter.as_mut() {
            let spread = if a.needs_posterior_spread() {
                Some(
                    self.filter
                        .measurement_spread(&self.h, u_prev)
                        .map_err(StepFailure::PosteriorSpread)?,
                )
            } else {
                None
            };
            ukf_adaptive::adapt_step(&mut self.filter, a.as_mut(), spread.as_ref())
                .map_err(StepFailure::Adaptation)?;
        }
        let (pose, slip) = split_state(&self.filter.state());
        let p = self.filter.covariance();
        let var = core::array::from_fn(|i| p[(i, i)]);
        Ok(Estimate {
            pose,
            slip: if self.blind { SlipParams::NONE } else { slip },
            var,
            nis,
        })
    }
}

/// The controller sees the truth.
struct OracleEstimator;

impl Estimator for OracleEstimator {
    fn step(
        &mut self,
        _k: usize,
        _m: &Measurement,
        _u: &SVector<f64, 2>,
        truth: (&Pose, &SlipParams),
    ) -> Result<Estimate, StepFailure> {
        Ok(Estimate {
            pose: *truth.0,
            slip: *truth.1,
            var: [0.0; 6],
            nis: 0.0,
        })
    }
}

fn diag<const D: usize>(v: &[f64]) -> SMatrix<f64, D, D> {
    SMatrix::<f64, D, D>::from_diagonal(&SVector::<f64, D>::from_iterator(v.iter().copied()))
}

fn adapter<const M: usize>(
    kind: FilterKind,
    sc: &Scenario,
    q: SMatrix<f64, 6, 6>,
    r: SMatrix<f64, M, M>,
) -> Result<Option<Box<dyn NoiseAdapter<6, M> + Send>>, ScenarioError> {
    let a = &sc.estimator.adaptive;
    let opts = AdaptOptions {
        target: a.target,
        q_structure: a.q_structure,
        q_bounds: Bounds {
            floor: a.q_floor,
            ceiling: a.q_ceiling,
        },
        r_bounds: Bounds {
            floor: a.r_floor,
            ceiling: a.r_ceiling,
        },
        ..AdaptOptions::default()
    };
    let bad = |e: ukf_adaptive::AdaptError| ScenarioError::Invalid {
        field: "estimator.adaptive".into(),
        problem: e.to_string(),
    };
    Ok(match kind {
        FilterKind::Aukf => Some(Box::new(
            CovarianceMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts)
                .map_err(bad)?
                .with_signal(a.signal)
                .with_normalisation(a.normalisation),
        )),
        FilterKind::Innovation => Some(Box::new(
            InnovationMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts).map_err(bad)?,
        )),
        FilterKind::Residual => Some(Box::new(
            ResidualMatching::<6, M, MAX_WINDOW>::new(a.window, q, r, opts).map_err(bad)?,
        )),
        FilterKind::Forgetting => Some(Box::new(
            ForgettingFactor::<6, M>::new(a.forgetting, q, r, opts).map_err(bad)?,
        )),
        FilterKind::SageHusa => Some(Box::new(
            SageHusa::<6, M>::new(a.fading, q, r, opts).map_err(bad)?,
        )),
        _ => None,
    })
}

/// The initial state and the noise of a scenario's filter with sensor
/// standard deviations `r_std`.
struct Init<const M: usize> {
    x0: SVector<f64, 6>,
    p0: SMatrix<f64, 6, 6>,
    q: SMatrix<f64, 6, 6>,
    r: SMatrix<f64, M, M>,
}

fn init<const M: usize>(sc: &Scenario, r_std: &[f64]) -> Init<M> {
    let e = &sc.estimator;
    let rv: Vec<f64> = r_std.iter().map(|s| (s * e.r_scale).powi(2)).collect();
    Init {
        x0: join_state(&sc.initial, &e.initial_slip),
        p0: diag::<6>(&e.p0),
        q: diag::<6>(&e.q),
        r: diag::<M>(&rv),
    }
}

fn bad_estimator(err: UkfError) -> ScenarioError {
    ScenarioError::Invalid {
        field: "estimator".into(),
        problem: err.to_string(),
    }
}

/// The dynamic filter through `Fixed`, with the slip state's hooks.
type DynSlip<const M: usize> = Fixed<6, M, 2, StaticModel<SlipStateSpace, 6, 6, 2>>;

/// The scenario's filter form for measurement size `M` (the augmented form
/// has `NA = 12 + M` dimensions and `S = 2 NA + 1` points), boxed with its
/// adapter.
fn filter_estimator<const M: usize, const NA: usize, const S: usize, H>(
    kind: FilterKind,
    sc: &Scenario,
    h: H,
    r_std: &[f64],
    pick: fn(&Measurement) -> SVector<f64, M>,
) -> Result<Box<dyn Estimator>, ScenarioError>
where
    H: MeasurementModel<6, M, 2> + Send + 'static,
{
    let i = init::<M>(sc, r_std);
    let opts = sc.estimator.filter_options();
    let (x, p, q, r, sp) = (i.x0, i.p0, i.q, i.r, SlipStateSpace);
    match sc.estimator.filter {
        FilterForm::Additive => {
            let f = Ukf::<6, M, 2, 13, _>::with_space(sp, x, p, q, r, opts);
            boxed(kind, sc, &i, h, pick, f.map_err(bad_estimator)?)
        }
        FilterForm::SquareRoot => {
            let f = SquareRootUkf::<6, M, 2, 13, _>::with_space(sp, x, p, q, r, opts);
            boxed(kind, sc, &i, h, pick, f.map_err(bad_estimator)?)
        }
        FilterForm::Augmented => {
            let f = AugmentedUkf::<6, M, 2, 6, M, NA, S, _>::with_space(sp, x, p, q, r, opts);
            boxed(kind, sc, &i, h, pick, f.map_err(bad_estimator)?)
        }
        FilterForm::Dynamic => {
            let f = DynSlip::<M>::from_static(StaticModel(sp), x, p, q, r, opts);
            boxed(kind, sc, &i, h, pick, f.map_err(bad_estimator)?)
        }
    }
}

fn boxed<F, const M: usize, H>(
    kind: FilterKind,
    sc: &Scenario,
    i: &Init<M>,
    h: H,
    pick: fn(&Measurement) -> SVector<f64, M>,
    filter: F,
) -> Result<Box<dyn Estimator>, ScenarioError>
where
    F: SigmaFilter<6, M, 2> + Send + 'static,
    H: MeasurementModel<6, M, 2> + Send + 'static,
{
    Ok(Box::new(FilterEstimator {
        filter,
        process: SlipProcess {
            robot: sc.robot,
            integrator: sc.integrator,
        },
        h,
        pick,
        adapter: adapter::<M>(kind, sc, i.q, i.r)?,
        ts: sc.ts,
        blind: kind == FilterKind::SlipBlind,
    }))
}

fn pose_of(m: &Measurement) -> SVector<f64, 3> {
    SVector::<f64, 3>::from(m.pose)
}

fn velocity_of(m: &Measurement) -> SVector<f64, 3> {
    SVector::<f64, 3>::from(m.velocity)
}

fn both_of(m: &Measurement) -> SVector<f64, 6> {
    SVector::<f64, 6>::from([
        m.pose[0],
        m.pose[1],
        m.pose[2],
        m.velocity[0],
        m.velocity[1],
        m.velocity[2],
    ])
}

fn make_estimator(kind: FilterKind, sc: &Scenario) -> Result<Box<dyn Estimator>, ScenarioError> {
    if kind == FilterKind::Oracle {
        return Ok(Box::new(OracleEstimator));
    }
    let s = &sc.sensors;
    let velocity = VelocitySensor { robot: sc.robot };
    let both = PoseVelocitySensor { robot: sc.robot };
    match s.kind {
        SensorKind::Pose => {
            filter_estimator::<3, 15, 31, _>(kind, sc, PoseSensor, &s.pose_std, pose_of)
        }
        SensorKind::Velocity => {
            filter_estimator::<3, 15, 31, _>(kind, sc, velocity, &s.velocity_std, velocity_of)
        }
        SensorKind::PoseVelocity => {
            let std: Vec<f64> = s.pose_std.iter().chain(&s.velocity_std).copied().collect();
            filter_estimator::<6, 18, 37, _>(kind, sc, both, &std, both_of)
        }
    }
}

/// Seed of the slip-noise stream for a run seed (independent of the sensor
/// stream).
fn slip_seed(seed: u64) -> u64 {
    seed ^ 0x5EED_511B_u64.rotate_left(17)
}

/// Run one closed loop.
///
/// # Errors
///
/// [`ScenarioError::Simulation`] naming the step and time at which the loop
/// failed (a filter error, a non-finite plant state); invalid scenario
/// errors.
///
/// # Example
///
/// ```
/// let sc = wmr_scenario::Scenario::builtin("paper-line")?;
/// let log = wmr_scenario::simulate(&sc, wmr_scenario::FilterKind::Aukf, 0)?;
/// assert_eq!(log.rows.len(), sc.steps());
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn simulate(sc: &Scenario, kind: FilterKind, seed: u64) -> Result<RunLog, ScenarioError> {
    let obstacles: Vec<Obstacle> = sc.obstacles()?;
    let mut estimator = make_estimator(kind, sc)?;
    let cfg = sc.controller_config();
    let mut ctl = UnifiedController::new(cfg).map_err(|e| ScenarioError::Invalid {
        field: "controller".into(),
        problem: e.to_string(),
    })?;
    let mut governor = ReferenceGovernor::new(sc.reference, sc.controller.detection_policy);
    let mut sensor_rng = ChaCha8Rng::seed_from_u64(seed);
    let mut slip_rng = ChaCha8Rng::seed_from_u64(slip_seed(seed));
    let field = Obstacles(&obstacles);
    let steps = sc.steps();
    let mut rows = Vec::with_capacity(steps);
    let mut truth = sc.initial;
    // The wheels' actual speed over the last step: what the encoders report
    // to the filter, and where the actuator starts from.
    let mut u_prev = WheelSpeeds::default();
    let mut slip_prev = sc.slip.nominal(0.0);
    let mut estimate_collisions = 0;
    let fail = |step: usize, cause: StepFailure| ScenarioError::Simulation {
        step,
        time: step as f64 * sc.ts,
        cause,
    };
    for k in 0..steps {
        let t = k as f64 * sc.ts;
        let slip = sc.slip.sample(t, &mut slip_rng);
        let nominal = sc.slip.nominal(t);
        // Sensors: pose now, velocity over the last step.
        let rate = pose_rate(
            &truth,
            &slip_prev,
            &body_velocity(&sc.robot, &slip_prev, &u_prev),
        );
        let mut g = || -> f64 { StandardNormal.sample(&mut sensor_rng) };
        let ps = sc.sensors.pose_std;
        let vs = sc.sensors.velocity_std;
        let m = Measurement {
            pose: [
                truth.x + ps[0] * g(),
                truth.y + ps[1] * g(),
                wmr_slip::wrap_angle(truth.theta + ps[2] * g()),
            ],
            velocity: [
                rate.x + vs[0] * g(),
                rate.y + vs[1] * g(),
                rate.theta + vs[2] * g(),
            ],
        };
        let u_vec = SVector::<f64, 2>::new(u_prev.left, u_prev.right);
        let est = estimator
            .step(k, &m, &u_vec, (&truth, &slip))
            .map_err(|c| fail(k, c))?;
        let region_est = field.region(est.pose.x, est.pose.y);
        let reference = governor.reference(t, region_est, &obstacles);
        let (command, out) = match ctl.step(&est.pose, &est.slip, &reference, &obstacles) {
            Ok(out) => (out.wheels, Some(out)),
            Err(unified_control::ControlError::Collision { .. }) => {
                estimate_collisions += 1;
                (WheelSpeeds::default(), None)
            }
            Err(e) => return Err(fail(k, StepFailure::Controller(e))),
        };
        // The wheels follow the command through the actuator; what they do
        // is what the encoders report to the filter (u_prev).
        let wheels = sc
            .actuator
            .step(&u_prev, &command, sc.ts)
            .map_err(|e| fail(k, StepFailure::Actuator(e)))?;
        let theta_r = out.map_or(truth.theta, |o| o.theta_r);
        let region = field.region(truth.x, truth.y);
        let d_ro = obstacles
            .iter()
            .map(|o| o.distance(truth.x, truth.y))
            .fold(f64::INFINITY, f64::min);
        rows.push(LogRow {
            t,
            x: truth.x,
            y: truth.y,
            theta: truth.theta,
            i_l: slip.i_l,
            i_r: slip.i_r,
            delta: slip.delta,
            nominal_i_l: nominal.i_l,
            nominal_i_r: nominal.i_r,
            nominal_delta: nominal.delta,
            est_x: est.pose.x,
            est_y: est.pose.y,
            est_theta: est.pose.theta,
            est_i_l: est.slip.i_l,
            est_i_r: est.slip.i_r,
            est_delta: est.slip.delta,
            var_x: est.var[idx::X],
            var_y: est.var[idx::Y],
            var_theta: est.var[idx::THETA],
            var_i_r: est.var[idx::I_R],
            var_i_l: est.var[idx::I_L],
            var_delta: est.var[idx::DELTA],
            ref_x: reference.x,
            ref_y: reference.y,
            e1: truth.x - reference.x,
            e2: truth.y - reference.y,
            e3: wmr_slip::wrap_angle(truth.theta - theta_r),
            d_ro,
            lyapunov: unified_control::lyapunov::lyapunov(
                &truth, &est.slip, &reference, &obstacles, &cfg,
            ),
            v_ob: field.value(truth.x, truth.y),
            v: out.map_or(0.0, |o| o.command.v),
            omega: out.map_or(0.0, |o| o.command.omega),
            omega_l: wheels.left,
            omega_r: wheels.right,
            cmd_omega_l: command.left,
            cmd_omega_r: command.right,
            nis: est.nis,
            saturated: out.is_some_and(|o| o.saturated),
            guard_scale: out.map_or(0.0, |o| o.barrier_scale),
            region: match region {
                Region::Outside => 0,
                Region::Detection => 1,
                Region::Avoidance => 2,
            },
            frozen: governor.is_frozen(),
        });
        let body = body_velocity(&sc.robot, &slip, &wheels);
        truth = sc
            .integrator
            .step(&truth, &slip, &body, sc.ts)
            .map_err(|e| fail(k, StepFailure::Plant(e)))?;
        truth.theta = wmr_slip::wrap_angle(truth.theta);
        u_prev = wheels;
        slip_prev = slip;
    }
    Ok(RunLog {
        filter: kind,
        seed,
        rows,
        estimate_collisions,
    })
}
