//! The closed loop's parts, stepped from Python: `Plant` (the scenario's
//! simulated robot of eq 9 and its sensors), `Reference` and `Controller`.
//! With `SlipFilter` they are the loop `wmr run` runs
//! (`wmr_scenario::{Plant, ScenarioReference, Controller}`).

use numpy::IntoPyArray;
use numpy::ndarray::Array1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use unified_control::Reference as RefPoint;
use wmr_logs::robotlog::Channel;
use wmr_scenario::{Scenario, ScenarioError};
use wmr_slip::{Pose, SlipParams, WheelSpeeds};

use crate::common::{err, invalid, scenario};

/// The scenario's simulated robot: the plant of eq 9 under the scenario's
/// slip and terrain, its actuator and drive limit, encoders and sensors,
/// seeded as `run_scenario` seeds them. Each tick is `sense()`, then
/// `apply(omega_l, omega_r)`.
#[pyclass(unsendable, module = "wmr._native")]
pub(crate) struct Plant {
    plant: wmr_scenario::Plant<Scenario>,
    channels: Vec<Channel>,
}

fn triple(v: [f64; 3]) -> Vec<f64> {
    v.to_vec()
}

fn slip_dict<'py>(py: Python<'py>, s: &SlipParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("i_l", s.i_l)?;
    d.set_item("i_r", s.i_r)?;
    d.set_item("delta", s.delta)?;
    Ok(d)
}

#[pymethods]
impl Plant {
    /// `Plant(scenario="paper-line", seed=0, set=None)`.
    #[new]
    #[pyo3(signature = (scenario = "paper-line", seed = 0, set = None))]
    fn new(scenario: &str, seed: u64, set: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let sc = self::scenario(scenario, set)?;
        let channels = sc
            .sensors
            .stream
            .iter()
            .map(|st| Channel::of_stream(st.kind))
            .collect();
        Ok(Self {
            plant: wmr_scenario::Plant::new(sc, seed).map_err(err)?,
            channels,
        })
    }

    /// The scenario's number of steps.
    #[getter]
    fn steps(&self) -> usize {
        self.plant.scenario().steps()
    }

    /// The sampling period `T_s` (s).
    #[getter]
    fn ts(&self) -> f64 {
        self.plant.scenario().ts
    }

    /// The next step to sense.
    #[getter]
    fn k(&self) -> usize {
        self.plant.step_index()
    }

    /// The true pose `[x, y, θ]` now.
    #[getter]
    fn truth(&self) -> Vec<f64> {
        let p = self.plant.truth();
        vec![p.x, p.y, p.theta]
    }

    /// One tick of the sensors: `t`, `k`, the encoders' `omega_l`,
    /// `omega_r` over the last step (None at the first), the single
    /// sensor's `pose` and `velocity` (None when the scenario's sensor has
    /// none), the multi-rate `arrivals` (dicts of `channel`, `taken` (step),
    /// `t_taken` and `z`), and the true `slip` and `nominal` slip.
    fn sense<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.plant.sense().map_err(|cause| {
            let (step, time) = (
                self.plant.step_index(),
                self.plant.step_index() as f64 * self.ts(),
            );
            err(ScenarioError::Simulation { step, time, cause })
        })?;
        let d = PyDict::new(py);
        d.set_item("t", s.t)?;
        d.set_item("k", s.k)?;
        let first = s.k == 0;
        d.set_item("omega_l", (!first).then_some(s.encoders.left))?;
        d.set_item("omega_r", (!first).then_some(s.encoders.right))?;
        d.set_item("pose", s.pose().map(triple))?;
        d.set_item("velocity", s.velocity().map(triple))?;
        let ts = self.ts();
        let mut arrivals = Vec::with_capacity(self.plant.arrivals().len());
        for a in self.plant.arrivals() {
            let ch = self.channels[a.stream];
            let a_d = PyDict::new(py);
            a_d.set_item("channel", ch.name())?;
            a_d.set_item("taken", a.taken)?;
            a_d.set_item("t_taken", a.taken as f64 * ts)?;
            a_d.set_item("z", a.z[..ch.dim()].to_vec())?;
            arrivals.push(a_d);
        }
        d.set_item("arrivals", arrivals)?;
        d.set_item("slip", slip_dict(py, &s.slip)?)?;
        d.set_item("nominal", slip_dict(py, &s.nominal)?)?;
        Ok(d)
    }

    /// Drive the wheels with the command over one step (the actuator, the
    /// drive limit, then eq 9); returns the wheels' actual
    /// `(omega_l, omega_r)`.
    fn apply(&mut self, omega_l: f64, omega_r: f64) -> PyResult<(f64, f64)> {
        let (step, time) = (
            self.plant.step_index(),
            self.plant.step_index() as f64 * self.ts(),
        );
        let cmd = WheelSpeeds {
            left: omega_l,
            right: omega_r,
        };
        let w = self
            .plant
            .apply(&cmd)
            .map_err(|cause| err(ScenarioError::Simulation { step, time, cause }))?;
        Ok((w.left, w.right))
    }
}

/// The pose of a state `[x, y, θ, …]` (3 or 6 values).
fn pose_of(x: &[f64]) -> PyResult<Pose> {
    if x.len() != 3 && x.len() != 6 {
        return Err(invalid(
            "x",
            format!(
                "has {} values: a pose [x, y, θ] or the state [x, y, θ, i_R, i_L, δ]",
                x.len()
            ),
        ));
    }
    Ok(Pose {
        x: x[0],
        y: x[1],
        theta: x[2],
    })
}

/// The obstacles named by index (`None`: all of the scenario's).
fn known(
    all: &[avoidance_potential::Obstacle],
    which: Option<Vec<usize>>,
) -> PyResult<Vec<avoidance_potential::Obstacle>> {
    let Some(which) = which else {
        return Ok(all.to_vec());
    };
    which
        .into_iter()
        .map(|i| {
            all.get(i).copied().ok_or_else(|| {
                invalid(
                    "obstacles",
                    format!("no obstacle {i} (the scenario has {})", all.len()),
                )
            })
        })
        .collect()
}

/// The scenario's reference (eq 25) behind its detection policy
/// (Assumption 4): `at(t, x)` once per control tick.
#[pyclass(unsendable, module = "wmr._native")]
pub(crate) struct Reference {
    reference: wmr_scenario::ScenarioReference,
    obstacles: Vec<avoidance_potential::Obstacle>,
}

#[pymethods]
impl Reference {
    /// `Reference(scenario="paper-line", set=None)`.
    #[new]
    #[pyo3(signature = (scenario = "paper-line", set = None))]
    fn new(scenario: &str, set: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let sc = self::scenario(scenario, set)?;
        Ok(Self {
            reference: wmr_scenario::ScenarioReference::new(&sc),
            obstacles: sc.obstacles().map_err(err)?,
        })
    }

    /// The reference at time `t` for the robot estimated at `x` (a pose or
    /// the filter's state) among the `obstacles` it knows (indices into
    /// the scenario's; default all): `x, y, xdot, ydot, xddot, yddot` and
    /// `frozen`.
    #[pyo3(signature = (t, x, obstacles = None))]
    fn at<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        x: Vec<f64>,
        obstacles: Option<Vec<usize>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !t.is_finite() {
            return Err(invalid("t", format!("{t} is not finite")));
        }
        let pose = pose_of(&x)?;
        let known = known(&self.obstacles, obstacles)?;
        let r = self.reference.at(t, &pose, &known);
        let d = PyDict::new(py);
        for (k, v) in [
            ("x", r.x),
            ("y", r.y),
            ("xdot", r.xdot),
            ("ydot", r.ydot),
            ("xddot", r.xddot),
            ("yddot", r.yddot),
        ] {
            d.set_item(k, v)?;
        }
        d.set_item("frozen", self.reference.is_frozen())?;
        Ok(d)
    }
}

/// The scenario's controller (the law and gains, the obstacles and their
/// potential, the guards, saturation and rate limits): `step(x,
/// reference)` once per control tick.
#[pyclass(unsendable, module = "wmr._native")]
pub(crate) struct Controller {
    ctl: wmr_scenario::Controller,
}

fn reference_of(d: &Bound<'_, PyDict>) -> PyResult<RefPoint> {
    let get = |k: &str| -> PyResult<f64> {
        d.get_item(k)?
            .ok_or_else(|| invalid("reference", format!("has no `{k}`")))?
            .extract()
    };
    Ok(RefPoint {
        x: get("x")?,
        y: get("y")?,
        xdot: get("xdot")?,
        ydot: get("ydot")?,
        xddot: get("xddot")?,
        yddot: get("yddot")?,
    })
}

#[pymethods]
impl Controller {
    /// `Controller(scenario="paper-line", set=None)`.
    #[new]
    #[pyo3(signature = (scenario = "paper-line", set = None))]
    fn new(scenario: &str, set: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let sc = self::scenario(scenario, set)?;
        Ok(Self {
            ctl: wmr_scenario::Controller::new(&sc).map_err(err)?,
        })
    }

    /// The scenario's obstacles as rows `[x, y, l, L]`.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, numpy::PyArray1<f64>>> {
        let o = self.ctl.obstacles().iter();
        o.map(|o| Array1::from(vec![o.x, o.y, o.l, o.big_l]).into_pyarray(py))
            .collect()
    }

    /// The command for the state `x` (`[x, y, θ, i_R, i_L, δ]`, or a pose
    /// with no slip) tracking `reference` (a `Reference.at` dict) among the
    /// known `obstacles` (indices; default all), with the estimate's
    /// variances `var` (`[x, y, θ, i_R, i_L, δ]`; default zeros) for the
    /// safety filter: `omega_l`, `omega_r`, `safety_active`, and
    /// `collision` (the estimate inside an avoidance region: stopped
    /// wheels); otherwise also `v`, `omega`, `theta_r`, `e` (e₁, e₂, e₃),
    /// `saturated`, `rate_limited`, `barrier_scale`, `v_ob`, `lyapunov`.
    #[pyo3(signature = (x, reference, obstacles = None, var = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x: Vec<f64>,
        reference: &Bound<'py, PyDict>,
        obstacles: Option<Vec<usize>>,
        var: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let var: [f64; 6] = match var {
            None => [0.0; 6],
            Some(v) => v
                .try_into()
                .map_err(|v: Vec<f64>| invalid("var", format!("has {} entries, not 6", v.len())))?,
        };
        let pose = pose_of(&x)?;
        let slip = if x.len() == 6 {
            SlipParams {
                i_r: x[3],
                i_l: x[4],
                delta: x[5],
            }
        } else {
            SlipParams::NONE
        };
        let r = reference_of(reference)?;
        let known = known(self.ctl.obstacles(), obstacles)?;
        let c = self
            .ctl
            .command(&pose, &slip, &var, &r, &known)
            .map_err(err)?;
        let d = PyDict::new(py);
        d.set_item("omega_l", c.wheels.left)?;
        d.set_item("omega_r", c.wheels.right)?;
        d.set_item("safety_active", c.safety.is_some_and(|s| s.active))?;
        d.set_item("collision", c.out.is_none())?;
        if let Some(o) = c.out {
            d.set_item("v", o.command.v)?;
            d.set_item("omega", o.command.omega)?;
            d.set_item("theta_r", o.theta_r)?;
            d.set_item("e", o.e.to_vec())?;
            d.set_item("saturated", o.saturated)?;
            d.set_item("rate_limited", o.rate_limited)?;
            d.set_item("barrier_scale", o.barrier_scale)?;
            d.set_item("v_ob", o.v_ob)?;
            d.set_item("lyapunov", o.lyapunov)?;
        }
        Ok(d)
    }
}
