//! A closed loop recorded as a robot log: what the robot's sensors gave,
//! at the steps they were taken.

use wmr_scenario::{
    Estimator, Observer, Problem, RunLog, Scenario, ScenarioError, SensorKind, StepView,
    simulate_observed,
};

use crate::error::LogError;
use crate::robotlog::{Channel, RobotLog, Sample};

/// Builds a [`RobotLog`] from a closed loop's steps: the encoders' wheel
/// speeds at every step, and every measurement under the step it was
/// taken at (a late reading too, as a robot timestamps it).
#[derive(Debug)]
pub struct Recorder {
    /// The channel of each multi-rate stream.
    stream_channels: Vec<Channel>,
    /// The rows so far.
    pub samples: Vec<Sample>,
}

impl Recorder {
    /// A recorder for `sc`'s sensors, and the log's channels.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming `sensors.stream` for a multi-rate
    /// scenario with two streams of one kind (a log has one column group
    /// per kind).
    pub fn new(sc: &Scenario) -> Result<(Self, Vec<Channel>), LogError> {
        let stream_channels: Vec<Channel> = sc
            .sensors
            .stream
            .iter()
            .map(|st| Channel::of_stream(st.kind))
            .collect();
        let channels = match sc.sensors.kind {
            SensorKind::Pose => vec![Channel::Pose],
            SensorKind::Velocity => vec![Channel::Velocity],
            SensorKind::PoseVelocity => vec![Channel::Pose, Channel::Velocity],
            SensorKind::MultiRate => {
                let mut c = stream_channels.clone();
                c.sort();
                if c.windows(2).any(|w| w[0] == w[1]) {
                    let p = Problem::TwoStreamsOfOneKind;
                    return Err(ScenarioError::invalid("sensors.stream", p).into());
                }
                c
            }
        };
        let samples = Vec::with_capacity(sc.steps());
        Ok((
            Self {
                stream_channels,
                samples,
            },
            channels,
        ))
    }
}

impl Observer for Recorder {
    fn observe(&mut self, s: &StepView<'_>) {
        let mut sample = Sample {
            t: s.t,
            wheels: s.encoders,
            readings: [None; 4],
        };
        if let Some(z) = s.pose {
            sample.set_reading(Channel::Pose, z);
        }
        if let Some(z) = s.velocity {
            sample.set_reading(Channel::Velocity, z);
        }
        self.samples.push(sample);
        for a in s.arrivals {
            let ch = self.stream_channels[a.stream];
            if let Some(row) = self.samples.get_mut(a.taken) {
                row.set_reading(ch, a.z);
            }
        }
    }
}

/// Run one closed loop and record what its robot's sensors gave, as a
/// robot log ([`RobotLog`]).
///
/// # Errors
///
/// As [`wmr_scenario::simulate`]; as [`Recorder::new`].
///
/// # Example
///
/// ```
/// use wmr_logs::robotlog::Channel;
/// let sc = wmr_scenario::Scenario::builtin("paper-line")?;
/// let (run, log) = wmr_logs::simulate_with_log(&sc, wmr_scenario::Estimator::Ukf, 0)?;
/// assert_eq!(log.samples.len(), run.rows.len());
/// assert_eq!(log.channels, vec![Channel::Pose, Channel::Velocity]);
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
pub fn simulate_with_log(
    sc: &Scenario,
    kind: Estimator,
    seed: u64,
) -> Result<(RunLog, RobotLog), LogError> {
    let (mut rec, channels) = Recorder::new(sc)?;
    let run = simulate_observed(sc, kind, seed, &mut rec)?;
    let samples = rec.samples;
    Ok((
        run,
        RobotLog {
            input: crate::robotlog::Input::Wheels,
            channels,
            samples,
        },
    ))
}
