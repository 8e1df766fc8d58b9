//! A scenario's validation: one validator per section, each naming the
//! field and the rule it breaks ([`Problem`]).

use avoidance_potential::{Obstacles, Region};

use crate::config::{
    Fault, MAX_ITEMS, MAX_LATENCY_STEPS, MAX_STEPS, MAX_VERTICES, MAX_WINDOW, Scenario, SensorKind,
    SensorStream,
};
use crate::error::{Problem, Quantity, ScenarioError};

type Checked = Result<(), ScenarioError>;

/// A reference that needs this fraction of `omega_max` or more gets a
/// warning ([`Scenario::warnings`]).
pub const NEAR_LIMIT: f64 = 0.9;

/// A reference that touches the wheels' limit ([`Scenario::warnings`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearLimit {
    /// The field that needs most of it.
    pub field: &'static str,
    /// The wheel speed the reference needs without slip (rad/s).
    pub needed: f64,
    /// `controller.omega_max` (rad/s).
    pub limit: f64,
}

impl core::fmt::Display for NearLimit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "`{}`: the reference needs {:.2} rad/s of a wheel without slip, {:.0} % of \
             controller.omega_max = {} rad/s: little is left to correct errors and slip",
            self.field,
            self.needed,
            100.0 * self.needed / self.limit,
            self.limit
        )
    }
}

fn fail(field: impl Into<String>, problem: Problem) -> Checked {
    Err(ScenarioError::invalid(field, problem))
}

/// `v` is finite and > 0.
fn positive(field: &str, v: f64) -> Checked {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        fail(field, Problem::NotPositive(v))
    }
}

/// `v` is finite and >= 0.
fn non_negative(field: &str, v: f64) -> Checked {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        fail(field, Problem::Negative(v))
    }
}

/// `v` is in (0, 1).
fn open_unit(field: &str, v: f64) -> Checked {
    if v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        fail(field, Problem::NotInOpenUnit(v))
    }
}

fn finite(fields: &[(&str, f64)]) -> Checked {
    match fields.iter().find(|(_, v)| !v.is_finite()) {
        Some((f, _)) => fail(*f, Problem::NotFinite),
        None => Ok(()),
    }
}

fn too_large(what: Quantity, requested: usize, limit: usize) -> Checked {
    if requested > limit {
        return Err(ScenarioError::TooLarge {
            what,
            requested: requested as u128,
            limit: limit as u128,
        });
    }
    Ok(())
}

impl Scenario {
    /// Check every field; errors name the field.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming the field and the [`Problem`];
    /// [`ScenarioError::TooLarge`] for a size above its limit.
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_scenario::{Problem, Scenario, ScenarioError};
    /// let mut sc = Scenario::builtin("paper-line")?;
    /// sc.estimator.adaptive.fading = 1.5;
    /// assert_eq!(
    ///     sc.validate(),
    ///     Err(ScenarioError::invalid("estimator.adaptive.fading", Problem::NotInOpenUnit(1.5)))
    /// );
    /// # Ok::<(), ScenarioError>(())
    /// ```
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_sizes()?;
        self.validate_plant()?;
        self.validate_start()?;
        self.check_start()?;
        self.validate_slip()?;
        self.validate_sensors()?;
        self.validate_faults()?;
        self.validate_gate_and_sonar()?;
        self.validate_drive()?;
        self.validate_sensor_noise()?;
        self.controller_config()
            .validate()
            .map_err(|e| ScenarioError::invalid("controller", Problem::Control(e)))?;
        self.validate_feasible()?;
        self.validate_estimator()?;
        self.validate_adaptive()?;
        self.validate_metrics()
    }

    /// The sampling period, the duration, and every size before anything
    /// is allocated.
    fn validate_sizes(&self) -> Checked {
        positive("ts", self.ts)?;
        positive("duration", self.duration)?;
        let steps = (self.duration / self.ts).round();
        if steps < 1.0 {
            return fail("duration", Problem::ShorterThanStep);
        }
        if steps > MAX_STEPS as f64 {
            return Err(ScenarioError::TooLarge {
                what: Quantity::Steps,
                requested: steps.min(u128::MAX as f64) as u128,
                limit: MAX_STEPS as u128,
            });
        }
        for (what, n) in [
            ("obstacles", self.obstacles.len()),
            ("terrain", self.terrain.len()),
            ("sensors.stream", self.sensors.stream.len()),
            ("faults", self.faults.len()),
        ] {
            too_large(Quantity::Items(what), n, MAX_ITEMS)?;
        }
        for (i, p) in self.terrain.iter().enumerate() {
            if let wmr_slip::Shape::Polygon { points } = &p.shape {
                too_large(Quantity::Vertices(i), points.len(), MAX_VERTICES)?;
            }
        }
        Ok(())
    }

    /// The robot, its actuator and the controller's feedback bound.
    fn validate_plant(&self) -> Checked {
        self.robot
            .validate()
            .map_err(|e| ScenarioError::invalid("robot", Problem::Slip(e)))?;
        self.actuator
            .validate()
            .map_err(|e| ScenarioError::invalid("actuator", Problem::Slip(e)))?;
        if self.controller.feedback_limit.is_nan() {
            return fail("controller.feedback_limit", Problem::FeedbackLimit);
        }
        Ok(())
    }

    /// The initial pose and the reference are finite.
    fn validate_start(&self) -> Checked {
        let (i, r) = (&self.initial, &self.reference);
        finite(&[
            ("initial.x", i.x),
            ("initial.y", i.y),
            ("initial.theta", i.theta),
        ])?;
        finite(&[
            ("reference.x0", r.x0),
            ("reference.y0", r.y0),
            ("reference.theta0", r.theta0),
            ("reference.v", r.v),
            ("reference.omega", r.omega),
        ])?;
        if let crate::config::RateSpec::Fixed(rate) = self.reference_timing.rate
            && !(rate > 0.0 && rate <= 1.0)
        {
            return fail("reference_timing.rate", Problem::NotInUnit(rate));
        }
        if let Some(stop) = self.reference_timing.stop {
            finite(&[("reference_timing.stop.at", stop.at)])?;
            positive("reference_timing.stop.over", stop.over)?;
        }
        Ok(())
    }

    /// The start's sanity: neither the robot nor the reference may start
    /// inside an avoidance region, and the avoidance regions may not
    /// enclose the robot's start.
    fn check_start(&self) -> Checked {
        let obstacles = self.obstacles()?;
        let r0 = unified_control::Trajectory::sample(&self.reference, 0.0);
        for (name, x, y) in [
            ("initial", self.initial.x, self.initial.y),
            ("reference", r0.x, r0.y),
        ] {
            let inside = obstacles
                .iter()
                .position(|o| o.region(x, y) == Region::Avoidance);
            if let Some(obstacle) = inside {
                let o = &obstacles[obstacle];
                let (distance, l) = (o.distance(x, y), o.l);
                let at = [x, y];
                return fail(
                    name,
                    Problem::StartsInAvoidance {
                        at,
                        obstacle,
                        distance,
                        l,
                    },
                );
            }
        }
        if obstacles.len() < 2 {
            return Ok(()); // one disc cannot enclose a point outside it
        }
        match enclosure_grid(&obstacles, self.initial.x, self.initial.y) {
            Some(h) => fail("obstacles", Problem::StartEnclosed(h)),
            None => Ok(()),
        }
    }

    /// The slip profiles and terrain patches, and Assumptions 1–2 on the
    /// nominal slip along the whole run, outside and inside every patch.
    fn validate_slip(&self) -> Checked {
        let slip = |f: String, e| ScenarioError::invalid(f, Problem::Slip(e));
        self.slip.validate().map_err(|e| slip("slip".into(), e))?;
        for (i, p) in self.terrain.iter().enumerate() {
            p.shape
                .validate()
                .map_err(|e| slip(format!("terrain[{i}].shape"), e))?;
            p.slip
                .validate()
                .map_err(|e| slip(format!("terrain[{i}].slip"), e))?;
        }
        let profiles = core::iter::once(("slip".to_string(), &self.slip)).chain(
            self.terrain
                .iter()
                .enumerate()
                .map(|(i, p)| (format!("terrain[{i}].slip"), &p.slip)),
        );
        for (field, profile) in profiles {
            for k in 0..=self.steps() {
                let t = k as f64 * self.ts;
                if let Err(e) = profile.nominal(t).validate(0.05, 0.05) {
                    return fail(field, Problem::SlipAt(t, e));
                }
            }
        }
        Ok(())
    }

    /// The sensor streams.
    fn validate_sensors(&self) -> Checked {
        let s = &self.sensors;
        if s.kind != SensorKind::MultiRate {
            if !s.stream.is_empty() {
                return fail("sensors.stream", Problem::StreamsNeedMultiRate);
            }
            return Ok(());
        }
        if s.stream.is_empty() {
            return fail("sensors.stream", Problem::NoStream);
        }
        if !s.stream.iter().any(|st| st.kind.dim() == 3) {
            return fail("sensors.stream", Problem::NoThreeQuantityStream);
        }
        for (i, st) in s.stream.iter().enumerate() {
            self.validate_stream(i, st)?;
        }
        Ok(())
    }

    /// One stream: its noise, rate and latency.
    fn validate_stream(&self, i: usize, st: &SensorStream) -> Checked {
        let f = |name: &str| format!("sensors.stream[{i}].{name}");
        if st.std.len() != st.kind.dim() {
            let (expected, got) = (st.kind.dim(), st.std.len());
            return fail(f("std"), Problem::StdCount { expected, got });
        }
        for v in &st.std {
            positive(&f("std"), *v)?;
        }
        if let Some(rate) = st.rate {
            positive(&f("rate"), rate)?;
            let max_rate = 1.0 / self.ts;
            if rate > max_rate * (1.0 + 1e-9) {
                return fail(f("rate"), Problem::RateAboveControl(max_rate));
            }
        }
        non_negative(&f("latency"), st.latency)?;
        if (st.latency / self.ts).round() as usize > MAX_LATENCY_STEPS {
            let seconds = MAX_LATENCY_STEPS as f64 * self.ts;
            let steps = MAX_LATENCY_STEPS;
            return fail(f("latency"), Problem::LatencyAboveBuffer { steps, seconds });
        }
        Ok(())
    }

    /// The faults.
    fn validate_faults(&self) -> Checked {
        let streams = self.sensors.stream.len();
        for (i, f) in self.faults.iter().enumerate() {
            let field = |name: &str| format!("faults[{i}].{name}");
            let (stream, window) = match *f {
                Fault::Outage { stream, from, to } => (Some(stream), Some((from, to))),
                Fault::Outliers {
                    stream,
                    fraction,
                    magnitude,
                } => {
                    let twice = self.faults[..i]
                        .iter()
                        .any(|g| matches!(g, Fault::Outliers { stream: s, .. } if *s == stream));
                    if twice {
                        return fail(field("stream"), Problem::TwoOutlierFaults);
                    }
                    if !(0.0..=1.0).contains(&fraction) {
                        return fail(field("fraction"), Problem::NotInUnit(fraction));
                    }
                    non_negative(&field("magnitude"), magnitude)?;
                    (Some(stream), None)
                }
                Fault::StuckEncoder { from, to, .. } => (None, Some((from, to))),
            };
            if stream.is_some_and(|s| s >= streams) {
                return fail(field("stream"), Problem::NoSuchStream(streams));
            }
            if let Some((from, to)) = window
                && !(from.is_finite() && to.is_finite() && from < to)
            {
                return fail(field("to"), Problem::EmptyWindow);
            }
        }
        Ok(())
    }

    /// The innovation gate and the ultrasonic sensing.
    fn validate_gate_and_sonar(&self) -> Checked {
        if let Some(p) = self.estimator.gate {
            open_unit("estimator.gate", p)?;
        }
        if let Some(u) = &self.ultrasonic {
            if let Some(range) = u.range {
                positive("ultrasonic.range", range)?;
            }
            non_negative("ultrasonic.range_std", u.range_std)?;
        }
        Ok(())
    }

    /// The drive's limit, which `omega_max` may not exceed.
    fn validate_drive(&self) -> Checked {
        let Some(d) = &self.drive else {
            return Ok(());
        };
        let limit = d
            .wheel_speed_limit()
            .map_err(|e| ScenarioError::invalid("drive", Problem::Slip(e)))?;
        if self.controller.omega_max > limit {
            return fail("controller.omega_max", Problem::AboveDriveLimit(limit));
        }
        Ok(())
    }

    /// The wheel speed the reference needs without slip,
    /// `(|v_r| + |ω_r| b/2)/r` (rad/s), and the field that needs most of
    /// it.
    pub fn reference_wheel_speed(&self) -> (f64, &'static str) {
        let (r, b) = (self.robot.r, self.robot.b);
        let (v, w) = (self.reference.v.abs(), self.reference.omega.abs() * b * 0.5);
        let field = if v >= w {
            "reference.v"
        } else {
            "reference.omega"
        };
        ((v + w) / r, field)
    }

    /// The reference within the wheels: rejected when it needs more than
    /// `controller.omega_max` even without slip.
    fn validate_feasible(&self) -> Checked {
        let (needed, field) = self.reference_wheel_speed();
        let limit = self.controller.omega_max;
        if needed > limit {
            return fail(field, Problem::BeyondWheels { needed, limit });
        }
        Ok(())
    }

    /// What a valid scenario may still get wrong: a reference whose wheels
    /// come within 10 % of `controller.omega_max` (no room left to correct
    /// an error or the slip).
    ///
    /// # Example
    ///
    /// ```
    /// let mut sc = wmr_scenario::Scenario::builtin("paper-line")?;
    /// assert!(sc.warnings().is_empty());
    /// sc.reference.v = 4.9; // 39.2 rad/s of the 40
    /// assert_eq!(sc.warnings()[0].field, "reference.v");
    /// # Ok::<(), wmr_scenario::ScenarioError>(())
    /// ```
    pub fn warnings(&self) -> Vec<NearLimit> {
        let (needed, field) = self.reference_wheel_speed();
        let limit = self.controller.omega_max;
        let near = needed >= NEAR_LIMIT * limit && needed <= limit;
        near.then_some(NearLimit {
            field,
            needed,
            limit,
        })
        .into_iter()
        .collect()
    }

    /// The single-sensor kinds' standard deviations.
    fn validate_sensor_noise(&self) -> Checked {
        for v in &self.sensors.pose_std {
            positive("sensors.pose_std", *v)?;
        }
        for v in &self.sensors.velocity_std {
            positive("sensors.velocity_std", *v)?;
        }
        Ok(())
    }

    /// The filter's P0, Q, R scale, initial slip, Cholesky policy and
    /// sigma points.
    fn validate_estimator(&self) -> Checked {
        let e = &self.estimator;
        for (f, arr) in [("estimator.p0", &e.p0), ("estimator.q", &e.q)] {
            if arr.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return fail(f, Problem::BadVariances);
            }
        }
        if e.p0.iter().any(|v| *v <= 0.0) {
            return fail("estimator.p0", Problem::NotPositiveDefinite);
        }
        positive("estimator.r_scale", e.r_scale)?;
        let ukf = |f: &str, err| ScenarioError::invalid(f, Problem::Ukf(err));
        e.initial_slip
            .validate(0.05, 0.05)
            .map_err(|err| ScenarioError::invalid("estimator.initial_slip", Problem::Slip(err)))?;
        e.filter_options()
            .cholesky
            .validate()
            .map_err(|err| ukf("estimator.cholesky", err))?;
        e.sigma
            .weights::<13>(6)
            .map_err(|err| ukf("estimator.sigma", err))?;
        if let Some(l) = e.slip.dynamics.length() {
            positive("estimator.slip.dynamics.length", l)?;
        }
        let b = &e.slip.bounds;
        open_unit("estimator.slip.bounds.ratio_max", b.ratio_max)?;
        positive("estimator.slip.bounds.delta_max", b.delta_max)?;
        non_negative("estimator.slip.standstill", e.slip.standstill)?;
        if !b.contains_slip(&e.initial_slip) {
            return fail("estimator.initial_slip", Problem::OutsideSlipBounds);
        }
        Ok(())
    }

    /// The adaptive schemes' settings.
    fn validate_adaptive(&self) -> Checked {
        let a = &self.estimator.adaptive;
        if a.window == 0 || a.window > MAX_WINDOW {
            let (got, max) = (a.window, MAX_WINDOW);
            return fail(
                "estimator.adaptive.window",
                Problem::OutOfCount { got, max },
            );
        }
        open_unit("estimator.adaptive.forgetting", a.forgetting)?;
        if a.ratio_max.is_nan() || a.ratio_max <= 1.0 {
            return fail(
                "estimator.adaptive.ratio_max",
                Problem::NotAboveOne(a.ratio_max),
            );
        }
        open_unit("estimator.adaptive.fading", a.fading)?;
        non_negative("estimator.adaptive.q_floor", a.q_floor)?;
        positive("estimator.adaptive.r_floor", a.r_floor)?;
        for (f, floor, ceiling) in [
            ("estimator.adaptive.q_ceiling", a.q_floor, a.q_ceiling),
            ("estimator.adaptive.r_ceiling", a.r_floor, a.r_ceiling),
        ] {
            if !(ceiling.is_finite() && ceiling > floor) {
                return fail(f, Problem::CeilingBelowFloor);
            }
        }
        Ok(())
    }

    /// The settling bands.
    fn validate_metrics(&self) -> Checked {
        let m = &self.metrics;
        let bands = m.settle_fraction > 0.0 && m.settle_abs > 0.0 && m.settle_abs_fine > 0.0;
        if !(bands && m.settle_dwell >= 0.0 && m.settle_dwell.is_finite()) {
            return fail("metrics", Problem::SettlingBands);
        }
        Ok(())
    }
}

/// Whether the avoidance regions enclose `(x0, y0)`: a flood fill of the
/// free space from the start on a grid that covers every avoidance region
/// with a margin; enclosed (the grid spacing returned) if the fill never
/// reaches the grid's edge.
fn enclosure_grid(obstacles: &[avoidance_potential::Obstacle], x0: f64, y0: f64) -> Option<f64> {
    const CELLS: usize = 401;
    let field = Obstacles(obstacles);
    let reach = obstacles
        .iter()
        .map(|o| (o.x - x0).abs().max((o.y - y0).abs()) + o.l * o.alpha_c.max(o.beta_c))
        .fold(0.0, f64::max)
        + 1.0;
    let l_min = obstacles.iter().map(|o| o.l).fold(f64::INFINITY, f64::min);
    let h = (2.0 * reach / (CELLS - 1) as f64).max(l_min / 8.0);
    let n = ((2.0 * reach / h).ceil() as usize + 1).min(CELLS);
    let c = n / 2;
    let at = |i: usize, j: usize| {
        (
            x0 + (i as f64 - c as f64) * h,
            y0 + (j as f64 - c as f64) * h,
        )
    };
    let mut seen = vec![false; n * n];
    let mut stack = vec![(c, c)];
    seen[c * n + c] = true;
    while let Some((i, j)) = stack.pop() {
        if i == 0 || j == 0 || i + 1 == n || j + 1 == n {
            return None; // out
        }
        for (a, b) in [(i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)] {
            let k = a * n + b;
            if !seen[k] {
                seen[k] = true;
                let (x, y) = at(a, b);
                if field.region(x, y) != Region::Avoidance {
                    stack.push((a, b));
                }
            }
        }
    }
    Some(h)
}
