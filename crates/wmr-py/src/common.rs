//! What every binding shares: the error type, the scenario from a name,
//! a file or TOML text (with `set`), and the filter kind by name.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use wmr_batch::sweep;
use wmr_scenario::{Estimator, Scenario};

create_exception!(
    _native,
    WmrError,
    PyValueError,
    "An error of the Rust library (bad scenario, bad log, a failed filter step), with its message."
);

pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    WmrError::new_err(e.to_string())
}

/// A bad argument from Python, worded as the library words a scenario
/// field's problem.
pub(crate) fn invalid(field: &str, problem: impl std::fmt::Display) -> PyErr {
    WmrError::new_err(format!("scenario field `{field}`: {problem}"))
}

/// A Python value as a TOML value (for `set={"dotted.path": value}`).
fn toml_value(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(v.extract()?))
    } else if v.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(v.extract()?))
    } else if v.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(v.extract()?))
    } else if v.is_instance_of::<PyString>() {
        Ok(toml::Value::String(v.extract()?))
    } else if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            t.insert(k.extract::<String>()?, toml_value(&x)?);
        }
        Ok(toml::Value::Table(t))
    } else if let Ok(list) = v.cast::<PyList>() {
        list.iter()
            .map(|x| toml_value(&x))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array)
    } else {
        Err(invalid(
            "set",
            format!("a value of type {} has no TOML form", v.get_type().name()?),
        ))
    }
}

/// A scenario: a built-in name, a file, or TOML text; then `set`'s dotted
/// paths applied (as `wmr sweep` does).
pub(crate) fn scenario(spec: &str, set: Option<&Bound<'_, PyDict>>) -> PyResult<Scenario> {
    let sc = if spec.contains('\n') || spec.trim_start().starts_with('[') {
        Scenario::from_toml(spec)
    } else {
        Scenario::load(spec)
    }
    .map_err(err)?;
    let Some(set) = set else { return Ok(sc) };
    let mut point = Vec::with_capacity(set.len());
    for (k, v) in set.iter() {
        point.push((k.extract::<String>()?, toml_value(&v)?));
    }
    sweep::apply(&sc, &point).map_err(err)
}

pub(crate) fn kind(name: &str) -> PyResult<Estimator> {
    Estimator::parse(name).map_err(|_| {
        let names = Estimator::NAMES;
        invalid(
            "filter",
            format!("unknown filter `{name}`; one of: {names}"),
        )
    })
}
