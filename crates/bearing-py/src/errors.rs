//! The one mapping from core errors (and panics) to the Python exceptions declared in
//! `bearingrs/errors.py`.

use crate::convert::trajectory_dict;
use bearing_core::CoreError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Builds the Python exception for a core error, with its structured fields as attributes.
pub fn to_pyerr(py: Python<'_>, err: CoreError) -> PyErr {
    match build(py, err) {
        Ok(e) => e,
        Err(e) => e,
    }
}

fn build(py: Python<'_>, mut err: CoreError) -> PyResult<PyErr> {
    let module = py.import("bearingrs.errors")?;
    let attrs = PyDict::new(py);
    // The partial trajectory moves into NumPy arrays (the message does not show it).
    let partial = match &mut err {
        CoreError::Diverged { partial, .. } | CoreError::Interrupted { partial, .. } => {
            std::mem::take(&mut **partial)
        }
        _ => Default::default(),
    };
    let name = match &err {
        CoreError::InvalidInput { field, .. } => {
            attrs.set_item("field", field)?;
            "InvalidInput"
        }
        CoreError::AssumptionViolated { assumption, .. } => {
            attrs.set_item("assumption", assumption)?;
            "AssumptionViolated"
        }
        CoreError::Riccati { .. } => "RiccatiError",
        CoreError::Numerical { routine, .. } => {
            attrs.set_item("routine", routine)?;
            "NumericalError"
        }
        CoreError::Diverged {
            time,
            follower,
            suggested_dt,
            ..
        } => {
            attrs.set_item("time", time)?;
            attrs.set_item("follower", follower)?;
            attrs.set_item("suggested_dt", suggested_dt)?;
            attrs.set_item("partial", trajectory_dict(py, partial)?)?;
            "SimulationDiverged"
        }
        CoreError::Interrupted { time, .. } => {
            attrs.set_item("time", time)?;
            attrs.set_item("partial", trajectory_dict(py, partial)?)?;
            "SimulationInterrupted"
        }
    };
    let exc = module.getattr(name)?.call1((err.to_string(),))?;
    for (k, v) in attrs.iter() {
        exc.setattr(k.extract::<String>()?.as_str(), v)?;
    }
    Ok(PyErr::from_value(exc))
}

/// Runs `f`, turning a panic into `bearingrs.errors.InternalError` so that no Rust panic
/// reaches Python as a `PanicException`.
pub fn guard<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string())
    })
}

/// The Python exception for a caught panic.
pub fn internal_error(py: Python<'_>, message: String) -> PyErr {
    match py
        .import("bearingrs.errors")
        .and_then(|m| m.getattr("InternalError"))
        .and_then(|c| c.call1((format!("internal error in the Rust core: {message}"),)))
    {
        Ok(exc) => PyErr::from_value(exc),
        Err(e) => e,
    }
}

/// Runs core work with the GIL released, mapping errors and panics once.
pub fn run<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> bearing_core::Result<T> + Send,
) -> PyResult<T> {
    match py.detach(|| guard(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_pyerr(py, e)),
        Err(msg) => Err(internal_error(py, msg)),
    }
}
