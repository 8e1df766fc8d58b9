//! The robot's sensors in the closed loop: the single-sensor kinds'
//! measurement, the multi-rate streams with their rates, latencies and
//! faults, the encoders and the ultrasonic obstacle sensing.

use avoidance_potential::Obstacle;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use wmr_slip::{Pose, WheelSpeeds};

use crate::config::{Fault, ObstacleSpec, SensorStream, StreamKind, UltrasonicSpec, Wheel};
use crate::error::StepFailure;

/// The measurement available at one step (both kinds are always drawn, so
/// the random streams do not depend on the sensor configuration).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Measurement {
    pub(crate) pose: [f64; 3],
    pub(crate) velocity: [f64; 3],
}

/// A reading of a multi-rate stream that reaches the filter at this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arrival {
    /// Index of the stream in `sensors.stream`.
    pub stream: usize,
    /// The step at which the reading was taken.
    pub taken: usize,
    /// The reading (the first `dim` entries).
    pub z: [f64; 3],
}

/// What the sensors give the estimator at one step.
pub(crate) struct Readings<'a> {
    /// The single-sensor kinds' measurement.
    pub(crate) single: &'a Measurement,
    /// The multi-rate readings arriving now.
    pub(crate) arrivals: &'a [Arrival],
}

/// A latency in whole control steps.
pub(crate) fn latency_steps(latency: f64, ts: f64) -> usize {
    (latency / ts).round() as usize
}

/// What the encoders report at time `t`: the wheels' actual speeds, but a
/// stuck encoder holds the speed it had when its fault began.
pub(crate) fn encoders(
    faults: &[Fault],
    t: f64,
    actual: &WheelSpeeds,
    stuck: &mut [Option<f64>],
) -> WheelSpeeds {
    let mut w = *actual;
    for (f, held) in faults.iter().zip(stuck.iter_mut()) {
        if let Fault::StuckEncoder { wheel, from, to } = *f {
            if from <= t && t < to {
                let slot = match wheel {
                    Wheel::Left => &mut w.left,
                    Wheel::Right => &mut w.right,
                };
                *slot = *held.get_or_insert(*slot);
            } else {
                *held = None;
            }
        }
    }
    w
}

/// The exact quantities the streams read at one step.
pub(crate) struct Exact {
    pub(crate) pose: Pose,
    pub(crate) odometry: Pose,
    pub(crate) rate: [f64; 3],
}

/// One multi-rate stream at run time: its schedule, its noise, its own
/// random stream and its readings in flight.
#[derive(Debug)]
pub(crate) struct StreamState {
    index: usize,
    kind: StreamKind,
    std: [f64; 3],
    /// Seconds between readings; `None`: every step.
    period: Option<f64>,
    next: f64,
    delay: usize,
    rng: ChaCha8Rng,
    in_flight: std::collections::VecDeque<(usize, Arrival)>,
    /// `[from, to)` intervals without readings.
    outages: Vec<(f64, f64)>,
    /// `(fraction, magnitude)` of outliers, with their own stream.
    outliers: Option<(f64, f64)>,
    outlier_rng: ChaCha8Rng,
}

impl StreamState {
    pub(crate) fn new(
        index: usize,
        st: &SensorStream,
        faults: &[Fault],
        ts: f64,
        seed: u64,
    ) -> Self {
        let outages = faults
            .iter()
            .filter_map(|f| match *f {
                Fault::Outage { stream, from, to } if stream == index => Some((from, to)),
                _ => None,
            })
            .collect();
        let outliers = faults.iter().find_map(|f| match *f {
            Fault::Outliers {
                stream,
                fraction,
                magnitude,
            } if stream == index => Some((fraction, magnitude)),
            _ => None,
        });
        let mut std = [0.0; 3];
        for (d, s) in std.iter_mut().zip(&st.std) {
            *d = *s;
        }
        let delay = latency_steps(st.latency, ts);
        let per_step = st.rate.map_or(1.0, |r| r * ts).min(1.0);
        Self {
            index,
            kind: st.kind,
            std,
            period: st.rate.map(|r| 1.0 / r),
            next: 0.0,
            delay,
            rng: ChaCha8Rng::seed_from_u64(stream_seed(seed, index)),
            in_flight: std::collections::VecDeque::with_capacity(
                (delay as f64 * per_step).ceil() as usize + 1,
            ),
            outages,
            outliers,
            outlier_rng: ChaCha8Rng::seed_from_u64(
                stream_seed(seed, index).rotate_left(7) ^ 0x0D71_1E25_u64,
            ),
        }
    }

    /// Take a reading if one is due at step `k` (time `t`), and move every
    /// reading that arrives now into `out`.
    pub(crate) fn tick(&mut self, k: usize, t: f64, now: &Exact, out: &mut Vec<Arrival>) {
        let due = match self.period {
            None => true,
            Some(period) => {
                // Half a microsecond of slack against rounding in k · ts.
                let due = t + 5e-7 >= self.next;
                if due {
                    while self.next <= t + 5e-7 {
                        self.next += period;
                    }
                }
                due
            }
        };
        let dark = self.outages.iter().any(|&(from, to)| from <= t && t < to);
        if due && !dark {
            let mut g = || -> f64 { StandardNormal.sample(&mut self.rng) };
            let s = self.std;
            let pose = |p: &Pose, g: &mut dyn FnMut() -> f64| {
                [
                    p.x + s[0] * g(),
                    p.y + s[1] * g(),
                    wmr_slip::wrap_angle(p.theta + s[2] * g()),
                ]
            };
            let z = match self.kind {
                StreamKind::Odometry => pose(&now.odometry, &mut g),
                StreamKind::CameraPose => pose(&now.pose, &mut g),
                StreamKind::CameraHeading => {
                    [wmr_slip::wrap_angle(now.pose.theta + s[0] * g()), 0.0, 0.0]
                }
                StreamKind::Velocity => [
                    now.rate[0] + s[0] * g(),
                    now.rate[1] + s[1] * g(),
                    now.rate[2] + s[2] * g(),
                ],
            };
            let mut z = z;
            if let Some((fraction, magnitude)) = self.outliers {
                // Two draws per reading whatever happens: the stream does
                // not depend on the outcomes.
                let hit: f64 = rand::distr::StandardUniform.sample(&mut self.outlier_rng);
                let turn: f64 = rand::distr::StandardUniform.sample(&mut self.outlier_rng);
                let angle = turn * core::f64::consts::TAU;
                if hit < fraction {
                    if self.kind == StreamKind::CameraHeading {
                        z[0] = wmr_slip::wrap_angle(z[0] + magnitude);
                    } else {
                        z[0] += magnitude * angle.cos();
                        z[1] += magnitude * angle.sin();
                    }
                }
            }
            self.in_flight.push_back((
                k + self.delay,
                Arrival {
                    stream: self.index,
                    taken: k,
                    z,
                },
            ));
        }
        while let Some((arrive, a)) = self.in_flight.front() {
            if *arrive > k {
                break;
            }
            out.push(*a);
            self.in_flight.pop_front();
        }
    }
}

/// Seed of stream `i`'s noise (independent of the other streams, of the
/// single-sensor stream and of the slip noise).
fn stream_seed(seed: u64, i: usize) -> u64 {
    seed ^ 0x57AE_A115_u64.wrapping_mul(i as u64 + 1).rotate_left(29)
}

/// Obstacle sensing (`[ultrasonic]`): which obstacles the controller knows,
/// where it believes they are.
pub(crate) struct Sonar {
    spec: UltrasonicSpec,
    rng: ChaCha8Rng,
    /// Per true obstacle: the sum of the located positions and their
    /// count, and its index in `known` once found.
    seen: Vec<([f64; 2], usize, Option<usize>)>,
    known: Vec<Obstacle>,
}

impl Sonar {
    pub(crate) fn new(spec: UltrasonicSpec, seed: u64, n: usize) -> Self {
        Self {
            spec,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0B57_AC1E_u64.rotate_left(41)),
            seen: vec![([0.0; 2], 0, None); n],
            known: Vec::with_capacity(n),
        }
    }

    /// One scan: every obstacle within range of the true robot gives a
    /// noisy range along its true bearing, located from the estimated pose
    /// and averaged with the earlier readings.
    pub(crate) fn observe(
        &mut self,
        truth: &Pose,
        est: &Pose,
        specs: &[ObstacleSpec],
        obstacles: &[Obstacle],
    ) -> Result<&[Obstacle], StepFailure> {
        for (i, (o, spec)) in obstacles.iter().zip(specs).enumerate() {
            let (dx, dy) = (spec.x - truth.x, spec.y - truth.y);
            let rho = dx.hypot(dy);
            if rho > self.spec.range.unwrap_or(spec.big_l) {
                continue;
            }
            let g: f64 = StandardNormal.sample(&mut self.rng);
            let measured = (rho + self.spec.range_std * g).max(0.0);
            let bearing = dy.atan2(dx) - truth.theta + est.theta;
            let (sin, cos) = bearing.sin_cos();
            let seen = &mut self.seen[i];
            seen.0[0] += est.x + measured * cos;
            seen.0[1] += est.y + measured * sin;
            seen.1 += 1;
            let n = seen.1 as f64;
            let located = Obstacle::new(
                seen.0[0] / n,
                seen.0[1] / n,
                o.l,
                o.big_l,
                spec.alpha_c,
                spec.beta_c,
            )
            .map_err(StepFailure::Obstacle)?;
            match seen.2 {
                Some(j) => self.known[j] = located,
                None => {
                    seen.2 = Some(self.known.len());
                    self.known.push(located);
                }
            }
        }
        Ok(&self.known)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Scenario;

    fn exp(latency: f64) -> Scenario {
        let mut sc = Scenario::builtin("exp-line").unwrap();
        sc.sensors.stream[0].latency = latency;
        sc.validate().unwrap();
        sc
    }

    #[test]
    fn the_streams_keep_their_rates_and_latencies() {
        let mut sc = exp(0.1);
        sc.sensors.stream[0].rate = Some(20.0);
        let mut st = StreamState::new(0, &sc.sensors.stream[0], &[], sc.ts, 7);
        let now = Exact {
            pose: Pose::default(),
            odometry: Pose::default(),
            rate: [0.0; 3],
        };
        let mut out = Vec::new();
        let mut arrivals = Vec::new();
        for k in 0..100 {
            out.clear();
            st.tick(k, k as f64 * sc.ts, &now, &mut out);
            arrivals.extend(out.iter().map(|a| (k, a.taken)));
        }
        // 2 s at 20 Hz = 40 readings taken; those of the last 0.1 s (5
        // steps) are still in flight.
        assert!(arrivals.iter().all(|(at, taken)| at - taken == 5));
        let taken: Vec<usize> = arrivals.iter().map(|a| a.1).collect();
        assert_eq!(taken.len() + st.in_flight.len(), 40);
        assert_eq!(&taken[..5], &[0, 3, 5, 8, 10]);
    }
}
