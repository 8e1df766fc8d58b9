//! The scenario's reference ([`ScenarioReference`]) and controller
//! ([`Controller`]) on their own, as the closed loop steps them: for a
//! user's loop (a robot, another simulator, Python) that holds its own
//! plant and estimator.

use avoidance_potential::{Obstacle, Obstacles};
use unified_control::{
    Belief, ControlOutput, ControllerConfig, Filtered, Reference, ReferenceGovernor, SafetyFilter,
    TimeScaled, UnicycleReference, UnifiedController,
};
use wmr_slip::filter::idx;
use wmr_slip::{Actuator, Pose, SlipParams, WheelSpeeds};

use crate::config::Scenario;
use crate::error::{Problem, ScenarioError, StepFailure};

/// The scenario's reference trajectory (eq 25) behind its detection policy
/// (Assumption 4): the reference the controller tracks at each tick.
///
/// # Example
///
/// ```
/// use wmr_scenario::{Scenario, ScenarioReference};
/// let sc = Scenario::builtin("paper-line")?;
/// let mut r = ScenarioReference::new(&sc);
/// let at = r.at(1.0, &sc.initial, &sc.obstacles()?);
/// assert!((at.xdot.hypot(at.ydot) - 2.0).abs() < 1e-12);
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
///
/// # References
///
/// - Cui et al., eq 25 and Assumption 4.
#[derive(Clone, Debug)]
pub struct ScenarioReference {
    governor: ReferenceGovernor<TimeScaled<UnicycleReference>>,
}

impl ScenarioReference {
    /// The reference of `sc` on its clock (`reference_timing`) with its
    /// `controller.detection_policy`.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            governor: ReferenceGovernor::new(sc.timed_reference(), sc.controller.detection_policy),
        }
    }

    /// The reference at time `t` for a robot estimated at `pose` among the
    /// `known` obstacles (the region of the estimate decides whether the
    /// reference waits).
    pub fn at(&mut self, t: f64, pose: &Pose, known: &[Obstacle]) -> Reference {
        let region = Obstacles(known).region(pose.x, pose.y);
        self.governor.reference(t, region, known)
    }

    /// Whether the reference is waiting (the detection policy froze it).
    pub fn is_frozen(&self) -> bool {
        self.governor.is_frozen()
    }
}

/// One tick of the [`Controller`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// The wheel command: the law's saturated wheels, or stopped wheels
    /// when the estimate lies inside an avoidance region.
    pub wheels: WheelSpeeds,
    /// Everything the law computed; none when the estimate lies inside an
    /// avoidance region (`d < l`, a predicted collision).
    pub out: Option<ControlOutput>,
    /// What the safety filter did (none when the scenario has it off);
    /// [`wheels`](Self::wheels) is its output.
    pub safety: Option<Filtered>,
}

/// The scenario's controller: its law and gains, the obstacles and their
/// potential (eqs 21–24), the guards, saturation and rate limits (eqs
/// 26–34), and the safety filter behind the law (R29), fed the estimated
/// pose and slip with their variances once per tick.
///
/// # Example
///
/// ```
/// use wmr_scenario::{Controller, Scenario, ScenarioReference};
/// let sc = Scenario::builtin("paper-line")?;
/// let (mut ctl, mut r) = (Controller::new(&sc)?, ScenarioReference::new(&sc));
/// let at = r.at(0.0, &sc.initial, ctl.obstacles());
/// let obstacles = ctl.obstacles().to_vec();
/// let c = ctl.command(&sc.initial, &wmr_slip::SlipParams::NONE, &[0.0; 6], &at, &obstacles)?;
/// assert!(c.wheels.left.abs() <= sc.controller.omega_max);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # References
///
/// - Cui et al., eqs 21–34; `docs/reproduction.md` R29 (the safety filter).
#[derive(Clone, Debug)]
pub struct Controller {
    ctl: UnifiedController,
    obstacles: Vec<Obstacle>,
    safety: Option<SafetyFilter>,
    /// The drive the safety filter predicts the wheels with.
    actuator: Actuator,
    /// The wheels' speeds as the drive model predicts them from the
    /// commands sent (the plant starts at rest).
    wheels: WheelSpeeds,
}

impl Controller {
    /// The controller of `sc`, knowing all of its obstacles.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming `controller` or the obstacle.
    pub fn new(sc: &Scenario) -> Result<Self, ScenarioError> {
        let ctl = UnifiedController::new(sc.controller_config())
            .map_err(|e| ScenarioError::invalid("controller", Problem::Control(e)))?;
        let safety = sc.controller.safety;
        let safety = safety
            .enabled
            .then(|| {
                let omega = sc.controller.omega_max;
                SafetyFilter::new(sc.actuator, sc.ts, omega, sc.robot.r, safety.margins())
            })
            .transpose()
            .map_err(|e| ScenarioError::invalid("controller.safety", Problem::Control(e)))?;
        Ok(Self {
            ctl,
            obstacles: sc.obstacles()?,
            safety,
            actuator: sc.actuator,
            wheels: WheelSpeeds::default(),
        })
    }

    /// The controller's configuration, as it runs
    /// ([`ControllerConfig::scheduled`]).
    pub fn config(&self) -> &ControllerConfig {
        self.ctl.config()
    }

    /// The scenario's obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The command for the estimated `pose` and `slip` (with the filter's
    /// variances `var`, in [`idx`] order) tracking `reference` among the
    /// `known` obstacles.
    ///
    /// # Errors
    ///
    /// [`StepFailure::Controller`] for anything the law refuses but a
    /// predicted collision (which stops the wheels, [`Command::out`] none).
    pub fn command(
        &mut self,
        pose: &Pose,
        slip: &SlipParams,
        var: &[f64; 6],
        reference: &Reference,
        known: &[Obstacle],
    ) -> Result<Command, StepFailure> {
        if var.iter().any(|v| !v.is_finite()) {
            let e = unified_control::ControlError::NonFinite(
                "the estimate's variances (safety filter)",
            );
            return Err(StepFailure::Controller(e));
        }
        let (nominal, out) = match self.ctl.step(pose, slip, reference, known) {
            Ok(out) => (out.wheels, Some(out)),
            Err(unified_control::ControlError::Collision { .. }) => (WheelSpeeds::default(), None),
            Err(e) => return Err(StepFailure::Controller(e)),
        };
        let safety = match &self.safety {
            Some(f) => {
                let sd = |i: usize| var[i].max(0.0).sqrt();
                let belief = Belief::new(
                    pose.x,
                    pose.y,
                    self.wheels,
                    [sd(idx::X), sd(idx::Y)],
                    slip,
                    [sd(idx::I_L), sd(idx::I_R), sd(idx::DELTA)],
                    f.margins().sigmas,
                );
                Some(
                    f.filter(&belief, &nominal, known)
                        .map_err(StepFailure::Controller)?,
                )
            }
            None => None,
        };
        let wheels = safety.map_or(nominal, |s| s.wheels);
        if safety.is_some_and(|s| s.active) {
            self.ctl.sent(&wheels);
        }
        self.wheels = self
            .actuator
            .step(&self.wheels, &wheels, self.ctl.config().ts)
            .map_err(StepFailure::Actuator)?;
        Ok(Command {
            wheels,
            out,
            safety,
        })
    }
}
