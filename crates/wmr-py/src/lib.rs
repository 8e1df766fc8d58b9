//! Python bindings of the workspace (`pip install ./crates/wmr-py`; the
//! package `wmr`, whose `wmr._native` is this module).
//!
//! Everything here is a thin conversion layer: numbers go in and out as
//! numpy arrays, and every computation, default and check is the Rust
//! crates' own (`wmr_scenario`'s scenarios, `estimate::Online`, `estimate`,
//! `tune`, `simulate` and `monte_carlo`). Errors are raised as
//! `wmr.WmrError` (a `ValueError`) carrying the Rust error's message.
//!
//! # References
//!
//! - Cui et al., "An AUKF-based controller for simultaneous obstacle
//!   avoidance and tracking of WMRs with unknown slipping parameters".

#![deny(missing_docs)]

mod common;
mod parts;

use std::collections::BTreeMap;

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use common::{WmrError, err, invalid, kind, scenario};
use wmr_logs::estimate::{Estimation, Online, OnlineStep, TuneOptions};
use wmr_logs::evaluate::{EvaluateOptions, PoseTruth};
use wmr_logs::robotlog::{Channel, Input, RobotLog, Sample};
use wmr_scenario::{Quantity, ScenarioError};

/// One column being gathered from serialised rows.
enum Column {
    Float(Vec<f64>),
    Int(Vec<i64>),
    Bool(Vec<bool>),
    Text(Vec<String>),
}

impl Column {
    fn push(&mut self, v: &serde_json::Value) {
        use serde_json::Value as V;
        match (self, v) {
            (Column::Int(c), V::Number(n)) if n.as_i64().is_some() => {
                c.push(n.as_i64().unwrap_or_default());
            }
            (this @ Column::Int(_), _) => {
                // A float (or null: serde_json writes NaN as null) in an
                // integer column: the column becomes a float column.
                let Column::Int(c) = this else { return };
                let mut f: Vec<f64> = c.iter().map(|&i| i as f64).collect();
                f.push(v.as_f64().unwrap_or(f64::NAN));
                *this = Column::Float(f);
            }
            (Column::Float(c), _) => c.push(v.as_f64().unwrap_or(f64::NAN)),
            (Column::Bool(c), _) => c.push(v.as_bool().unwrap_or(false)),
            (Column::Text(c), _) => c.push(v.as_str().map(str::to_string).unwrap_or_default()),
        }
    }

    fn of(v: &serde_json::Value) -> Self {
        use serde_json::Value as V;
        match v {
            V::Bool(_) => Column::Bool(Vec::new()),
            V::Number(n) if n.as_i64().is_some() => Column::Int(Vec::new()),
            V::String(_) => Column::Text(Vec::new()),
            _ => Column::Float(Vec::new()),
        }
    }

    fn into_py<'py>(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            Column::Float(v) => v.into_pyarray(py).into_any(),
            Column::Int(v) => v.into_pyarray(py).into_any(),
            Column::Bool(v) => v.into_pyarray(py).into_any(),
            Column::Text(v) => PyList::new(py, v)?.into_any(),
        })
    }
}

/// Flatten a serialised row: nested objects become `outer.inner`, arrays
/// `name_0`, `name_1`, …
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
    let name = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(&name(k), x, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}_{i}"), x, out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

/// Rows that serialise to objects, as a dict of numpy columns (in the
/// first row's field order).
fn columns<'py, T: serde::Serialize>(py: Python<'py>, rows: &[T]) -> PyResult<Bound<'py, PyDict>> {
    let mut order: Vec<String> = Vec::new();
    let mut cols: BTreeMap<String, Column> = BTreeMap::new();
    let mut flat = Vec::new();
    for row in rows {
        let v = serde_json::to_value(row)
            .map_err(|e| invalid("output", format!("a row does not serialise: {e}")))?;
        flat.clear();
        flatten("", &v, &mut flat);
        for (k, x) in &flat {
            let col = cols.entry(k.clone()).or_insert_with(|| {
                order.push(k.clone());
                Column::of(x)
            });
            col.push(x);
        }
    }
    let d = PyDict::new(py);
    for k in order {
        if let Some(c) = cols.remove(&k) {
            d.set_item(k, c.into_py(py)?)?;
        }
    }
    Ok(d)
}

/// The names of the built-in scenarios.
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    wmr_scenario::BUILTINS.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of a built-in scenario (to edit and pass back as text).
#[pyfunction]
fn scenario_toml(name: &str) -> PyResult<&'static str> {
    wmr_scenario::BUILTINS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            invalid(
                "scenario",
                format!(
                    "no built-in scenario `{name}` (built in: {})",
                    scenarios().join(", ")
                ),
            )
        })
}

/// The scenario with every default filled in, as JSON (what `wmr.physics`
/// reads the robot, the obstacles, the terrain and the sensors from).
#[pyfunction]
#[pyo3(signature = (scenario = "paper-line", set = None))]
fn scenario_json(scenario: &str, set: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
    let sc = self::scenario(scenario, set)?;
    serde_json::to_string(&sc).map_err(err)
}

/// The library's slip model for a physical robot (R27): the
/// `[estimator.slip]` dynamics and the AUKF guard of
/// `wmr_scenario`'s defaults, as the JSON of `set` fields (the paper's
/// scenarios name the paper's random walk and an unguarded AUKF instead).
#[pyfunction]
fn library_slip_fields() -> PyResult<String> {
    let a = wmr_scenario::AdaptiveSpec::default();
    let fields = serde_json::json!({
        "estimator.slip.dynamics": wmr_scenario::SlipModelSpec::default().dynamics,
        "estimator.adaptive.ratio_max": a.ratio_max,
        "estimator.adaptive.consistency_window": a.consistency_window,
    });
    Ok(fields.to_string())
}

/// One closed-loop run: the per-step log as a dict of numpy columns (the
/// columns of `wmr run`'s `log.csv`).
#[pyfunction]
#[pyo3(signature = (scenario = "paper-line", filter = "aukf", seed = 0, set = None))]
fn run_scenario<'py>(
    py: Python<'py>,
    scenario: &str,
    filter: &str,
    seed: u64,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario, set)?;
    let kind = kind(filter)?;
    let log = py
        .detach(|| wmr_scenario::simulate(&sc, kind, seed))
        .map_err(err)?;
    columns(py, &log.rows)
}

/// A Monte Carlo over seeds `first_seed..first_seed + runs`: one row of
/// metrics per run (nested metrics as `outer.inner`), with its `seed`.
#[pyfunction]
#[pyo3(signature = (scenario = "paper-line", filter = "aukf", runs = 100, first_seed = 0, threads = 0, set = None))]
fn monte_carlo<'py>(
    py: Python<'py>,
    scenario: &str,
    filter: &str,
    runs: usize,
    first_seed: u64,
    threads: usize,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario, set)?;
    let kind = kind(filter)?;
    let mc = py
        .detach(|| wmr_scenario::monte_carlo(&sc, kind, first_seed, runs, threads, &|| {}))
        .map_err(err)?;
    let d = columns(py, &mc.runs)?;
    d.set_item("seed", mc.seeds.into_pyarray(py))?;
    Ok(d)
}

/// Row `i` as a [`Sample`], with the NaN rules of a log's empty cells:
/// both wheel speeds NaN is "keep the last", one alone is an error; a
/// channel whose values are all NaN is not measured, partly NaN is an
/// error.
fn sample(
    i: usize,
    t: f64,
    [l, r]: [f64; 2],
    readings: impl Iterator<Item = (Channel, [f64; 3])>,
) -> PyResult<Sample> {
    let wheels = match (l.is_nan(), r.is_nan()) {
        (true, true) => None,
        (false, false) => Some([l, r]),
        _ => {
            return Err(invalid(
                "log",
                format!("row {i}: only one wheel speed is given"),
            ));
        }
    };
    let mut s = Sample {
        t,
        wheels,
        readings: [None; 4],
    };
    for (c, z) in readings {
        let nan = z[..c.dim()].iter().filter(|v| v.is_nan()).count();
        if nan == c.dim() {
            continue;
        }
        if nan > 0 {
            return Err(invalid(
                "log",
                format!("row {i}: channel {} is partly NaN", c.name()),
            ));
        }
        s.set_reading(c, z);
    }
    Ok(s)
}

/// A robot log from numpy columns: `t`, `omega_l`, `omega_r` (or the body
/// velocity `v`, `omega`) and any channel's columns; NaN marks "not measured" (a whole group), as an empty
/// cell does in the CSV.
fn log_from_columns(cols: &Bound<'_, PyDict>) -> PyResult<RobotLog> {
    let get = |name: &str| -> PyResult<Option<Vec<f64>>> {
        match cols.get_item(name)? {
            Some(v) => Ok(Some(
                v.extract::<PyReadonlyArray1<'_, f64>>()?
                    .as_array()
                    .to_vec(),
            )),
            None => Ok(None),
        }
    };
    let t = get("t")?.ok_or_else(|| invalid("log", "no `t` column"))?;
    let n = t.len();
    if n > wmr_logs::robotlog::MAX_LOG_ROWS {
        return Err(err(ScenarioError::TooLarge {
            what: Quantity::LogRows,
            requested: n as u128,
            limit: wmr_logs::robotlog::MAX_LOG_ROWS as u128,
        }));
    }
    let column = |name: &str| -> PyResult<Option<Vec<f64>>> {
        match get(name)? {
            Some(c) if c.len() != n => Err(invalid(
                name,
                format!("has {} rows, but `t` has {n}", c.len()),
            )),
            other => Ok(other),
        }
    };
    let (wl, wr) = (column("omega_l")?, column("omega_r")?);
    let (v, om) = (column("v")?, column("omega")?);
    let (input, wl, wr) = match (wl, wr, v, om) {
        (Some(wl), Some(wr), None, None) => (Input::Wheels, wl, wr),
        (None, None, Some(v), Some(om)) => (Input::Body, v, om),
        _ => {
            return Err(invalid(
                "log",
                "needs the columns `omega_l` and `omega_r`, or `v` and `omega` (not both)",
            ));
        }
    };
    let mut groups: Vec<(Channel, Vec<Vec<f64>>)> = Vec::new();
    for c in Channel::ALL {
        let got: Vec<Option<Vec<f64>>> = c
            .columns()
            .iter()
            .map(|k| column(k))
            .collect::<PyResult<_>>()?;
        if got.iter().all(Option::is_none) {
            continue;
        }
        if got.iter().any(Option::is_none) {
            return Err(invalid(
                "log",
                format!(
                    "channel {} needs all of {}",
                    c.name(),
                    c.columns().join(", ")
                ),
            ));
        }
        groups.push((c, got.into_iter().flatten().collect()));
    }
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let readings = groups.iter().map(|(c, vals)| {
            let mut z = [f64::NAN; 3];
            for (k, v) in vals.iter().enumerate() {
                z[k] = v[i];
            }
            (*c, z)
        });
        samples.push(sample(i, t[i], [wl[i], wr[i]], readings)?);
    }
    Ok(RobotLog {
        input,
        channels: groups.iter().map(|(c, _)| *c).collect(),
        samples,
    })
}

/// A log given as a path to a CSV file or as a dict of columns.
fn robot_log(log: &Bound<'_, PyAny>) -> PyResult<RobotLog> {
    if let Ok(d) = log.cast::<PyDict>() {
        log_from_columns(d)
    } else {
        let path: std::path::PathBuf = log.extract()?;
        RobotLog::read(&path).map_err(err)
    }
}

fn estimation_columns<'py>(py: Python<'py>, e: &Estimation) -> PyResult<Bound<'py, PyDict>> {
    let header = Estimation::header();
    let mut data: Vec<Vec<f64>> = vec![Vec::with_capacity(e.rows.len()); header.len()];
    for r in &e.rows {
        for (col, v) in data.iter_mut().zip(r.values()) {
            col.push(v);
        }
    }
    let d = PyDict::new(py);
    for (name, col) in header.into_iter().zip(data) {
        d.set_item(name, col.into_pyarray(py))?;
    }
    Ok(d)
}

/// The scenario's filter and the RTS smoother over a robot log (`wmr
/// estimate`): a dict of numpy columns (those of `estimate.csv`), plus
/// `log_likelihood` and `channels`.
#[pyfunction]
#[pyo3(signature = (log, scenario = "paper-line", filter = "ukf", set = None))]
fn estimate<'py>(
    py: Python<'py>,
    log: &Bound<'py, PyAny>,
    scenario: &str,
    filter: &str,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario, set)?;
    let kind = kind(filter)?;
    let log = robot_log(log)?;
    let e = py
        .detach(|| wmr_logs::estimate::estimate(&sc, kind, &log, &mut |_| {}))
        .map_err(err)?;
    let d = estimation_columns(py, &e)?;
    d.set_item("log_likelihood", e.log_likelihood)?;
    d.set_item(
        "channels",
        e.channels.iter().map(|c| c.name()).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// Fit the diagonal of Q and of each channel's R by maximum likelihood
/// (`wmr tune`): `q`, `r_std` (per channel), `before`, `after`,
/// `evaluations` and `toml` (the fragment `wmr tune --out` writes).
#[pyfunction]
#[pyo3(signature = (log, scenario = "paper-line", max_iterations = None, set = None))]
fn tune<'py>(
    py: Python<'py>,
    log: &Bound<'py, PyAny>,
    scenario: &str,
    max_iterations: Option<u64>,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario, set)?;
    let log = robot_log(log)?;
    let mut options = TuneOptions::default();
    if let Some(m) = max_iterations {
        options.max_iterations = m;
    }
    let t = py
        .detach(|| wmr_logs::estimate::tune(&sc, &log, options, &mut |_| {}))
        .map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("q", t.q.to_vec().into_pyarray(py))?;
    let r = PyDict::new(py);
    for (c, s) in &t.r_std {
        r.set_item(c.name(), s.clone().into_pyarray(py))?;
    }
    d.set_item("r_std", r)?;
    d.set_item("before", t.before)?;
    d.set_item("after", t.after)?;
    d.set_item("evaluations", t.evaluations)?;
    d.set_item("toml", t.toml_fragment(&sc))?;
    Ok(d)
}

/// A truth given as a path to a CSV file (`t, x, y, theta` columns) or as
/// a dict of those columns.
fn pose_truth(truth: &Bound<'_, PyAny>) -> PyResult<PoseTruth> {
    let Ok(d) = truth.cast::<PyDict>() else {
        let path: std::path::PathBuf = truth.extract()?;
        return PoseTruth::read(&path).map_err(err);
    };
    let mut cols: Vec<Vec<f64>> = Vec::with_capacity(4);
    for name in ["t", "x", "y", "theta"] {
        let v = d
            .get_item(name)?
            .ok_or_else(|| invalid("truth", format!("no `{name}` column")))?;
        cols.push(
            v.extract::<PyReadonlyArray1<'_, f64>>()?
                .as_array()
                .to_vec(),
        );
    }
    let n = cols[0].len();
    if cols.iter().any(|c| c.len() != n) {
        return Err(invalid(
            "truth",
            "the columns t, x, y, theta differ in length",
        ));
    }
    if n > wmr_logs::robotlog::MAX_LOG_ROWS {
        return Err(err(ScenarioError::TooLarge {
            what: Quantity::LogRows,
            requested: n as u128,
            limit: wmr_logs::robotlog::MAX_LOG_ROWS as u128,
        }));
    }
    let t = &cols[0];
    if t.iter().any(|v| !v.is_finite()) || t.windows(2).any(|w| w[1] <= w[0]) {
        return Err(invalid(
            "truth",
            "`t` must be finite and strictly increasing",
        ));
    }
    Ok(PoseTruth {
        t: t.clone(),
        pose: (0..n)
            .map(|i| [cols[1][i], cols[2][i], cols[3][i]])
            .collect(),
    })
}

/// Does estimating slip pay on this robot (`wmr evaluate`)? The log's pose
/// readings held out in windows, every filter and the slip-blind one
/// scored against the truth: a dict of columns, one row per filter, noise
/// and hold-out length.
#[pyfunction]
#[pyo3(signature = (log, truth, scenario = "paper-line", holdouts = vec![1.0, 3.0, 10.0], every = None, offset = None, tune = true, set = None))]
#[allow(clippy::too_many_arguments)]
fn evaluate<'py>(
    py: Python<'py>,
    log: &Bound<'py, PyAny>,
    truth: &Bound<'py, PyAny>,
    scenario: &str,
    holdouts: Vec<f64>,
    every: Option<f64>,
    offset: Option<f64>,
    tune: bool,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = self::scenario(scenario, set)?;
    let log = robot_log(log)?;
    let truth = pose_truth(truth)?;
    let mut o = EvaluateOptions::default();
    if holdouts.is_empty() || holdouts.iter().any(|h| !(h.is_finite() && *h > 0.0)) {
        return Err(invalid("holdouts", "each hold-out length must be > 0"));
    }
    o.holdouts = holdouts;
    if let Some(p) = every.filter(|p| !(p.is_finite() && *p > 0.0)) {
        return Err(invalid("every", format!("must be > 0, got {p}")));
    }
    if let Some(t) = offset.filter(|t| !(t.is_finite() && *t >= 0.0)) {
        return Err(invalid("offset", format!("must be >= 0, got {t}")));
    }
    o.windows.every = every.unwrap_or(o.windows.every);
    o.windows.offset = offset.unwrap_or(o.windows.offset);
    if !tune {
        o.tune = None;
    }
    let e = py
        .detach(|| wmr_logs::evaluate::evaluate(&sc, &log, &truth, &o, &mut |_| {}))
        .map_err(err)?;
    columns(py, &e.scores)
}

/// The scenario's UKF or AUKF (any form and adaptive scheme it names, with
/// its gate), fed one row of readings at a time or a batch of rows.
///
/// A row predicts over its own time step with its wheel speeds (none into
/// the first row), then fuses its readings: the scenario's own sensor first.
#[pyclass(unsendable, module = "wmr._native")]
struct SlipFilter {
    online: Online,
    last: Option<OnlineStep>,
}

fn reading(v: Option<Vec<f64>>, c: Channel) -> PyResult<Option<[f64; 3]>> {
    let Some(v) = v else { return Ok(None) };
    if v.len() != c.dim() {
        return Err(invalid(
            c.name(),
            format!("a reading has {} values, not {}", c.dim(), v.len()),
        ));
    }
    let mut z = [0.0; 3];
    z[..v.len()].copy_from_slice(&v);
    Ok(Some(z))
}

fn step_dict<'py>(py: Python<'py>, s: &OnlineStep) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("x", s.rts.mean.as_slice().to_vec().into_pyarray(py))?;
    let p = Array2::from_shape_fn((6, 6), |(i, j)| s.rts.cov[(i, j)]);
    d.set_item("P", p.into_pyarray(py))?;
    d.set_item("fused", s.fused)?;
    d.set_item("gated", s.gated)?;
    d.set_item("log_likelihood", s.log_likelihood)?;
    d.set_item("nis", s.nis)?;
    d.set_item("nis_dim", s.nis_dim)?;
    Ok(d)
}

#[pymethods]
impl SlipFilter {
    /// `SlipFilter(scenario="paper-line", filter="ukf", channels=("pose",),
    /// set=None, input="wheels")`. With `input="body"` the two input
    /// arguments of `step` and `batch` (`omega_l`, `omega_r`) carry the
    /// odometry's `v` and `omega` instead, converted through the scenario's
    /// robot as a log's `v, omega` columns are.
    #[new]
    #[pyo3(signature = (scenario = "paper-line", filter = "ukf", channels = None, set = None, input = "wheels"))]
    fn new(
        scenario: &str,
        filter: &str,
        channels: Option<Vec<String>>,
        set: Option<&Bound<'_, PyDict>>,
        input: &str,
    ) -> PyResult<Self> {
        let input = match input {
            "wheels" => Input::Wheels,
            "body" => Input::Body,
            other => {
                return Err(invalid(
                    "input",
                    format!("`{other}`: \"wheels\" (omega_l, omega_r) or \"body\" (v, omega)"),
                ));
            }
        };
        let sc = self::scenario(scenario, set)?;
        let names = channels.unwrap_or_else(|| vec!["pose".to_string()]);
        let channels = names
            .iter()
            .map(|n| {
                Channel::parse(n).ok_or_else(|| {
                    let known = Channel::ALL.map(Channel::name).join(", ");
                    invalid(
                        "channels",
                        format!("unknown channel `{n}` (known: {known})"),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let online = Online::new(&sc, kind(filter)?, &channels)
            .map_err(err)?
            .with_input(input);
        Ok(Self { online, last: None })
    }

    /// The channels, in fusion order.
    #[getter]
    fn channels(&self) -> Vec<&'static str> {
        self.online.channels().iter().map(|c| c.name()).collect()
    }

    /// The state `[x, y, θ, i_R, i_L, δ]` after the last row (None before).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.last
            .map(|s| s.rts.mean.as_slice().to_vec().into_pyarray(py))
    }

    /// The covariance after the last row (None before).
    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray2<f64>>> {
        self.last
            .map(|s| Array2::from_shape_fn((6, 6), |(i, j)| s.rts.cov[(i, j)]).into_pyarray(py))
    }

    /// Fuse one row: returns `x`, `P`, `fused`, `gated`, `log_likelihood`,
    /// and `nis` (summed over the fused readings, `nis_dim` values).
    #[pyo3(signature = (t, omega_l = None, omega_r = None, pose = None, odometry = None, heading = None, velocity = None))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        omega_l: Option<f64>,
        omega_r: Option<f64>,
        pose: Option<Vec<f64>>,
        odometry: Option<Vec<f64>>,
        heading: Option<f64>,
        velocity: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let wheels = match (omega_l, omega_r) {
            (Some(l), Some(r)) => Some([l, r]),
            (None, None) => None,
            _ => return Err(invalid("omega", "give both wheel speeds or neither")),
        };
        let mut s = Sample {
            t,
            wheels,
            readings: [None; 4],
        };
        for (c, v) in [
            (Channel::Pose, pose),
            (Channel::Odometry, odometry),
            (Channel::Heading, heading.map(|h| vec![h])),
            (Channel::Velocity, velocity),
        ] {
            if let Some(z) = reading(v, c)? {
                s.set_reading(c, z);
            }
        }
        let out = self.online.step(&s).map_err(err)?;
        self.last = Some(out);
        step_dict(py, &out)
    }

    /// Fuse many rows: `t`, `omega_l`, `omega_r` of length T and any of
    /// `pose` (T×3), `odometry` (T×3), `heading` (T), `velocity` (T×3), with
    /// NaN rows for "not measured". Returns `x` (T×6), `P` (T×6×6),
    /// `fused`, `gated` and `log_likelihood` (T each).
    #[pyo3(signature = (t, omega_l, omega_r, pose = None, odometry = None, heading = None, velocity = None))]
    #[allow(clippy::too_many_arguments)]
    fn batch<'py>(
        &mut self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
        omega_l: PyReadonlyArray1<'py, f64>,
        omega_r: PyReadonlyArray1<'py, f64>,
        pose: Option<PyReadonlyArray2<'py, f64>>,
        odometry: Option<PyReadonlyArray2<'py, f64>>,
        heading: Option<PyReadonlyArray1<'py, f64>>,
        velocity: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = t.as_array();
        let n = t.len();
        if n > wmr_logs::robotlog::MAX_LOG_ROWS {
            return Err(err(ScenarioError::TooLarge {
                what: Quantity::LogRows,
                requested: n as u128,
                limit: wmr_logs::robotlog::MAX_LOG_ROWS as u128,
            }));
        }
        let (wl, wr) = (omega_l.as_array(), omega_r.as_array());
        let mut groups: Vec<(Channel, Array2<f64>)> = Vec::new();
        for (c, a) in [
            (Channel::Pose, pose.map(|a| a.as_array().to_owned())),
            (Channel::Odometry, odometry.map(|a| a.as_array().to_owned())),
            (
                Channel::Heading,
                heading.map(|a| a.as_array().to_owned().insert_axis(numpy::ndarray::Axis(1))),
            ),
            (Channel::Velocity, velocity.map(|a| a.as_array().to_owned())),
        ] {
            if let Some(a) = a {
                if a.dim() != (n, c.dim()) {
                    return Err(invalid(
                        c.name(),
                        format!("has shape {:?}, not ({n}, {})", a.dim(), c.dim()),
                    ));
                }
                groups.push((c, a));
            }
        }
        if wl.len() != n || wr.len() != n {
            return Err(invalid(
                "omega",
                format!("the wheel speeds need {n} rows, as `t` has"),
            ));
        }
        let mut x = Array2::<f64>::zeros((n, 6));
        let mut p = Array3::<f64>::zeros((n, 6, 6));
        let (mut fused, mut gated, mut ll) = (vec![0usize; n], vec![0usize; n], vec![0.0; n]);
        for i in 0..n {
            let readings = groups.iter().map(|(c, a)| {
                let mut z = [f64::NAN; 3];
                for (k, v) in a.row(i).iter().enumerate() {
                    z[k] = *v;
                }
                (*c, z)
            });
            let s = sample(i, t[i], [wl[i], wr[i]], readings)?;
            let out = self.online.step(&s).map_err(err)?;
            for j in 0..6 {
                x[(i, j)] = out.rts.mean[j];
                for k in 0..6 {
                    p[(i, j, k)] = out.rts.cov[(j, k)];
                }
            }
            (fused[i], gated[i], ll[i]) = (out.fused, out.gated, out.log_likelihood);
            self.last = Some(out);
        }
        let d = PyDict::new(py);
        d.set_item("x", x.into_pyarray(py))?;
        d.set_item("P", p.into_pyarray(py))?;
        d.set_item("fused", fused.into_pyarray(py))?;
        d.set_item("gated", gated.into_pyarray(py))?;
        d.set_item("log_likelihood", ll.into_pyarray(py))?;
        Ok(d)
    }
}

/// The native module `wmr._native`.
#[pymodule]
#[pyo3(name = "_native")]
fn wmr_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("WmrError", m.py().get_type::<WmrError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // Whether the filter's products are fused multiply-adds in this build
    // (ukf-core's `fma` feature on a target with FMA): the test suite's
    // fused run (`cargo xtask python --fma`) checks it is.
    m.add("FUSED", ukf_core::math::FUSED)?;
    m.add_function(wrap_pyfunction!(scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_toml, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(library_slip_fields, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_class::<SlipFilter>()?;
    m.add_class::<parts::Plant>()?;
    m.add_class::<parts::Reference>()?;
    m.add_class::<parts::Controller>()?;
    Ok(())
}
