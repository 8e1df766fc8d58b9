//! Estimation models for `ukf-core`: the joint pose/slip state of section 3.

use nalgebra::{SMatrix, SVector};
use ukf_core::{
    Manifold, MeasurementModel, ProcessModel, mean_with_angles, residual_with_angles, wrap_angle,
};

use crate::dynamics::{SlipDynamics, wheel_travel};
use crate::integrate::Integrator;
use crate::kinematics::{
    HeadingTrig, Pose, WheelSpeeds, body_velocity, columns_sharing_heading, pose_rate_at,
};
use crate::params::{Robot, SlipParams};
use crate::skid::IcrProcess;

/// Indices of the joint state `P̄ = [x, y, θ, i_R, i_L, δ]` (section 3; note
/// the order i_R before i_L, unlike section 5).
pub mod idx {
    /// x.
    pub const X: usize = 0;
    /// y.
    pub const Y: usize = 1;
    /// θ.
    pub const THETA: usize = 2;
    /// i_R.
    pub const I_R: usize = 3;
    /// i_L.
    pub const I_L: usize = 4;
    /// δ.
    pub const DELTA: usize = 5;
}

/// The joint state as a vector.
pub type State = SVector<f64, 6>;

/// Build the joint state from a pose and slip.
///
/// # Example
///
/// ```
/// use wmr_slip::{filter::{idx, join_state, split_state}, Pose, SlipParams};
/// let x = join_state(&Pose { x: 1.0, y: 2.0, theta: 0.3 }, &SlipParams { i_l: 0.1, i_r: -0.1, delta: 0.05 });
/// assert_eq!(x[idx::I_R], -0.1);
/// assert_eq!(split_state(&x).1.i_l, 0.1);
/// ```
pub fn join_state(pose: &Pose, slip: &SlipParams) -> State {
    State::from([pose.x, pose.y, pose.theta, slip.i_r, slip.i_l, slip.delta])
}

/// Split the joint state into pose and slip.
pub fn split_state(x: &State) -> (Pose, SlipParams) {
    (
        Pose {
            x: x[idx::X],
            y: x[idx::Y],
            theta: x[idx::THETA],
        },
        SlipParams {
            i_l: x[idx::I_L],
            i_r: x[idx::I_R],
            delta: x[idx::DELTA],
        },
    )
}

/// The state space of the joint state: θ wraps in residuals, additions and
/// means.
#[derive(Clone, Copy, Debug, Default)]
pub struct SlipStateSpace;

impl Manifold<6> for SlipStateSpace {
    fn residual(&self, a: &State, b: &State) -> State {
        residual_with_angles(a, b, &[idx::THETA])
    }
    fn add(&self, x: &State, dx: &State) -> State {
        let mut y = x + dx;
        y[idx::THETA] = wrap_angle(y[idx::THETA]);
        y
    }
    fn mean<const S: usize>(&self, p: &SMatrix<f64, 6, S>, w: &SVector<f64, S>, n: usize) -> State {
        mean_with_angles(p, w, n, &[idx::THETA])
    }
}

/// The process model of eqs 10–11: the pose moves by the slip kinematics
/// (eq 5) under wheel speeds `u = [ω_L, ω_R]`, integrated over `dt` with
/// `integrator` (the paper: Euler); the slip parameters evolve by
/// `dynamics` (the paper's random walk, eq 10, leaves them as they are:
/// their noise is in `Q`; a Gauss–Markov slip reverts towards `mean` with
/// the wheels' travel).
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_core::ProcessModel;
/// use wmr_slip::{filter::SlipProcess, Integrator, Robot, SlipDynamics, SlipParams};
/// let f = SlipProcess {
///     robot: Robot::PAPER,
///     integrator: Integrator::Euler,
///     dynamics: SlipDynamics::RandomWalk,
///     mean: SlipParams::NONE,
/// };
/// let x = f.transition(&SVector::<f64, 6>::zeros(), &SVector::<f64, 2>::new(8.0, 8.0), 0.1);
/// assert!((x[0] - 0.1).abs() < 1e-15); // v = r ω = 1 m/s
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlipProcess {
    /// Geometry.
    pub robot: Robot,
    /// Discretisation.
    pub integrator: Integrator,
    /// How the slip states evolve.
    pub dynamics: SlipDynamics,
    /// The slip a Gauss–Markov slip reverts to.
    pub mean: SlipParams,
}

impl SlipProcess {
    /// The paper's process: the random-walk slip (eq 10).
    pub fn paper(robot: Robot, integrator: Integrator) -> Self {
        Self {
            robot,
            integrator,
            dynamics: SlipDynamics::RandomWalk,
            mean: SlipParams::NONE,
        }
    }
}

/// The robot's kinematics in the filter: the paper's slip ratios (eqs
/// 5–10) or a skid-steer robot's ICRs ([`IcrProcess`]), on the same
/// six-state layout (the pose, then three parameters).
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_core::ProcessModel;
/// use wmr_slip::filter::{Kinematics, SlipProcess};
/// use wmr_slip::{Integrator, Robot};
/// let k = Kinematics::SlipRatios(SlipProcess::paper(Robot::PAPER, Integrator::Euler));
/// let x = k.transition(&SVector::<f64, 6>::zeros(), &SVector::<f64, 2>::new(8.0, 8.0), 0.1);
/// assert!((x[0] - 0.1).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kinematics {
    /// Slip ratios `i_R, i_L` and lateral slip δ (the paper).
    SlipRatios(SlipProcess),
    /// A skid-steer robot's ICR coordinates `y_L, y_R, x_v`.
    Icr(IcrProcess),
}

impl Kinematics {
    /// The robot.
    pub fn robot(&self) -> Robot {
        match self {
            Kinematics::SlipRatios(p) => p.robot,
            Kinematics::Icr(p) => p.robot,
        }
    }

    /// How the three parameters evolve.
    pub fn dynamics(&self) -> SlipDynamics {
        match self {
            Kinematics::SlipRatios(p) => p.dynamics,
            Kinematics::Icr(p) => p.dynamics,
        }
    }
}

impl ProcessModel<6, 2> for Kinematics {
    #[inline]
    fn transition(&self, x: &State, u: &SVector<f64, 2>, dt: f64) -> State {
        match self {
            Kinematics::SlipRatios(p) => p.transition(x, u, dt),
            Kinematics::Icr(p) => p.transition(x, u, dt),
        }
    }
    #[inline]
    fn transition_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 6, S>,
        count: usize,
        u: &SVector<f64, 2>,
        dt: f64,
        out: &mut SMatrix<f64, 6, S>,
    ) {
        match self {
            Kinematics::SlipRatios(p) => p.transition_columns(points, count, u, dt, out),
            Kinematics::Icr(p) => p.transition_columns(points, count, u, dt, out),
        }
    }
}

fn wheels(u: &SVector<f64, 2>) -> WheelSpeeds {
    WheelSpeeds {
        left: u[0],
        right: u[1],
    }
}

impl ProcessModel<6, 2> for SlipProcess {
    #[inline]
    fn transition(&self, x: &State, u: &SVector<f64, 2>, dt: f64) -> State {
        self.transition_with(x, u, dt, &mut HeadingTrig::default())
    }
    /// Every point with the first point's heading reuses its sine and
    /// cosine (the same bits as [`transition`](Self::transition)).
    #[inline]
    fn transition_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 6, S>,
        count: usize,
        u: &SVector<f64, 2>,
        dt: f64,
        out: &mut SMatrix<f64, 6, S>,
    ) {
        columns_sharing_heading(points, count, out, |x, trig| {
            self.transition_with(x, u, dt, trig)
        });
    }
}

impl SlipProcess {
    /// [`ProcessModel::transition`] with the heading's sine and cosine from
    /// `trig`. Always inlined into the batch of sigma points: as a call it
    /// cost about 50 instructions a point (`docs/performance.md`).
    #[inline(always)]
    fn transition_with(
        &self,
        x: &State,
        u: &SVector<f64, 2>,
        dt: f64,
        trig: &mut HeadingTrig,
    ) -> State {
        // A step that is not a positive, finite time: a non-finite model
        // output, which the filter turns into a typed error. Non-finite
        // states and inputs need no check of their own: they reach the
        // output (`Integrator::advance`; the slip states are carried over),
        // as the test `non_finite_input_gives_non_finite_output` holds for
        // every component, integrator and slip dynamics.
        if !(dt > 0.0 && dt < f64::INFINITY) {
            return State::repeat(f64::NAN);
        }
        let (pose, slip) = split_state(x);
        let body = body_velocity(&self.robot, &slip, &wheels(u));
        let p = self.integrator.advance_with(&pose, &slip, &body, dt, trig);
        let mut y = *x;
        y[idx::X] = p.x;
        y[idx::Y] = p.y;
        y[idx::THETA] = wrap_angle(p.theta);
        if !self.dynamics.is_random_walk() {
            let d = wheel_travel(&self.robot, [u[0], u[1]], dt);
            let m = &self.mean;
            let s = [x[idx::I_R], x[idx::I_L], x[idx::DELTA]];
            let a = self.dynamics.advance(s, [m.i_r, m.i_l, m.delta], d);
            (y[idx::I_R], y[idx::I_L], y[idx::DELTA]) = (a[0], a[1], a[2]);
        }
        y
    }
}

/// Pose measurement `z = [x, y, θ]` (camera / encoder odometry), wrapped
/// heading residual.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseSensor;

impl Manifold<3> for PoseSensor {
    fn residual(&self, a: &SVector<f64, 3>, b: &SVector<f64, 3>) -> SVector<f64, 3> {
        residual_with_angles(a, b, &[2])
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 3, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 3> {
        mean_with_angles(p, w, n, &[2])
    }
}

impl MeasurementModel<6, 3, 2> for PoseSensor {
    /// `z` is the state's `[x, y, θ]`, so the update takes eq 18's moments
    /// in closed form.
    const SELECTS: Option<[usize; 3]> = Some([idx::X, idx::Y, idx::THETA]);
    fn measure(&self, x: &State, _u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(x[idx::X], x[idx::Y], x[idx::THETA])
    }
}

/// Heading measurement `z = [θ]` (a camera's orientation, as in section
/// 5.2), wrapped residual.
///
/// # Example
///
/// ```
/// use nalgebra::SVector;
/// use ukf_core::{Manifold, MeasurementModel};
/// use wmr_slip::filter::HeadingSensor;
/// let x = SVector::<f64, 6>::from([1.0, 2.0, 3.1, 0.0, 0.0, 0.0]);
/// assert_eq!(HeadingSensor.measure(&x, &SVector::zeros())[0], 3.1);
/// let r = HeadingSensor.residual(&SVector::from([-3.1]), &SVector::from([3.1]));
/// assert!((r[0] - (2.0 * std::f64::consts::PI - 6.2)).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct HeadingSensor;

impl Manifold<1> for HeadingSensor {
    fn residual(&self, a: &SVector<f64, 1>, b: &SVector<f64, 1>) -> SVector<f64, 1> {
        residual_with_angles(a, b, &[0])
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 1, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 1> {
        mean_with_angles(p, w, n, &[0])
    }
}

impl MeasurementModel<6, 1, 2> for HeadingSensor {
    /// `z` is the state's `θ`, so the update takes eq 18's moments in
    /// closed form.
    const SELECTS: Option<[usize; 1]> = Some([idx::THETA]);
    fn measure(&self, x: &State, _u: &SVector<f64, 2>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(x[idx::THETA])
    }
}

/// The paper's "observed output" `y = [ẋ, ẏ, θ̇]` (section 3): the
/// velocities of eq 5, which depend on the wheel-speed input `u`.
#[derive(Clone, Copy, Debug)]
pub struct VelocitySensor {
    /// Geometry.
    pub robot: Robot,
}

impl Manifold<3> for VelocitySensor {}

fn velocities(robot: &Robot, x: &State, u: &SVector<f64, 2>, trig: &mut HeadingTrig) -> [f64; 3] {
    let (pose, slip) = split_state(x);
    let body = body_velocity(robot, &slip, &wheels(u));
    let r = pose_rate_at(trig.of(pose.theta), &slip, &body);
    [r.x, r.y, r.theta]
}

impl MeasurementModel<6, 3, 2> for VelocitySensor {
    fn measure(&self, x: &State, u: &SVector<f64, 2>) -> SVector<f64, 3> {
        SVector::<f64, 3>::from(velocities(&self.robot, x, u, &mut HeadingTrig::default()))
    }
    /// The points that share the first point's heading share its sine and
    /// cosine (the same bits as [`measure`](Self::measure)).
    fn measure_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 6, S>,
        count: usize,
        u: &SVector<f64, 2>,
        out: &mut SMatrix<f64, 3, S>,
    ) {
        columns_sharing_heading(points, count, out, |x, trig| {
            SVector::<f64, 3>::from(velocities(&self.robot, x, u, trig))
        });
    }
}

/// Pose and velocity together, `z = [x, y, θ, ẋ, ẏ, θ̇]`.
#[derive(Clone, Copy, Debug)]
pub struct PoseVelocitySensor {
    /// Geometry.
    pub robot: Robot,
}

impl Manifold<6> for PoseVelocitySensor {
    fn residual(&self, a: &SVector<f64, 6>, b: &SVector<f64, 6>) -> SVector<f64, 6> {
        residual_with_angles(a, b, &[2])
    }
    fn mean<const S: usize>(
        &self,
        p: &SMatrix<f64, 6, S>,
        w: &SVector<f64, S>,
        n: usize,
    ) -> SVector<f64, 6> {
        mean_with_angles(p, w, n, &[2])
    }
}

impl PoseVelocitySensor {
    fn measure_with(
        &self,
        x: &State,
        u: &SVector<f64, 2>,
        trig: &mut HeadingTrig,
    ) -> SVector<f64, 6> {
        let v = velocities(&self.robot, x, u, trig);
        SVector::<f64, 6>::from([x[idx::X], x[idx::Y], x[idx::THETA], v[0], v[1], v[2]])
    }
}

impl MeasurementModel<6, 6, 2> for PoseVelocitySensor {
    /// The pose rows are the state's `[x, y, θ]`: the filter takes their
    /// moments in closed form, the velocities' through the points.
    const SELECTS_LEADING: &'static [usize] = &[idx::X, idx::Y, idx::THETA];
    fn measure(&self, x: &State, u: &SVector<f64, 2>) -> SVector<f64, 6> {
        self.measure_with(x, u, &mut HeadingTrig::default())
    }
    /// As [`VelocitySensor::measure_columns`]: one sine and cosine for the
    /// points that share the first point's heading.
    fn measure_columns<const S: usize>(
        &self,
        points: &SMatrix<f64, 6, S>,
        count: usize,
        u: &SVector<f64, 2>,
        out: &mut SMatrix<f64, 6, S>,
    ) {
        columns_sharing_heading(points, count, out, |x, trig| self.measure_with(x, u, trig));
    }
}
