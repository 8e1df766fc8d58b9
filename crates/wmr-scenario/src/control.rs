//! The scenario's reference ([`ScenarioReference`]) and controller
//! ([`Controller`]) on their own, as the closed loop steps them: for a
//! user's loop (a robot, another simulator, Python) that holds its own
//! plant and estimator.

use avoidance_potential::{Obstacle, Obstacles};
use unified_control::{
    ControlOutput, ControllerConfig, Reference, ReferenceGovernor, UnicycleReference,
    UnifiedController,
};
use wmr_slip::{Pose, SlipParams, WheelSpeeds};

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
    governor: ReferenceGovernor<UnicycleReference>,
}

impl ScenarioReference {
    /// The reference of `sc` with its `controller.detection_policy`.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            governor: ReferenceGovernor::new(sc.reference, sc.controller.detection_policy),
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
}

/// The scenario's controller: its law and gains, the obstacles and their
/// potential (eqs 21–24), the guards, saturation and rate limits (eqs
/// 26–34), fed the estimated pose and slip once per tick.
///
/// # Example
///
/// ```
/// use wmr_scenario::{Controller, Scenario, ScenarioReference};
/// let sc = Scenario::builtin("paper-line")?;
/// let (mut ctl, mut r) = (Controller::new(&sc)?, ScenarioReference::new(&sc));
/// let at = r.at(0.0, &sc.initial, ctl.obstacles());
/// let obstacles = ctl.obstacles().to_vec();
/// let c = ctl.command(&sc.initial, &wmr_slip::SlipParams::NONE, &at, &obstacles)?;
/// assert!(c.wheels.left.abs() <= sc.controller.omega_max);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # References
///
/// - Cui et al., eqs 21–34.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    ctl: UnifiedController,
    obstacles: Vec<Obstacle>,
}

impl Controller {
    /// The controller of `sc`, knowing all of its obstacles.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming `controller` or the obstacle.
    pub fn new(sc: &Scenario) -> Result<Self, ScenarioError> {
        let cfg = sc.controller_config();
        let ctl = UnifiedController::new(cfg)
            .map_err(|e| ScenarioError::invalid("controller", Problem::Control(e)))?;
        Ok(Self {
            cfg,
            ctl,
            obstacles: sc.obstacles()?,
        })
    }

    /// The controller's configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The scenario's obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The command for the estimated `pose` and `slip` tracking `reference`
    /// among the `known` obstacles.
    ///
    /// # Errors
    ///
    /// [`StepFailure::Controller`] for anything the law refuses but a
    /// predicted collision (which stops the wheels, [`Command::out`] none).
    pub fn command(
        &mut self,
        pose: &Pose,
        slip: &SlipParams,
        reference: &Reference,
        known: &[Obstacle],
    ) -> Result<Command, StepFailure> {
        match self.ctl.step(pose, slip, reference, known) {
            Ok(out) => Ok(Command {
                wheels: out.wheels,
                out: Some(out),
            }),
            Err(unified_control::ControlError::Collision { .. }) => Ok(Command {
                wheels: WheelSpeeds::default(),
                out: None,
            }),
            Err(e) => Err(StepFailure::Controller(e)),
        }
    }
}
