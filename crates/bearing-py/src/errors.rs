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
        CoreError::OutOfMemory {
            field,
            bytes,
            available,
        } => {
            attrs.set_item("field", field)?;
            attrs.set_item("bytes", bytes)?;
            attrs.set_item("available", available)?;
            "OutOfMemory"
        }
        // Only reached when a caller stopped core work without keeping the Python error
        // that asked it to (see `run_interruptible`).
        CoreError::Cancelled { .. } => {
            return Ok(pyo3::exceptions::PyKeyboardInterrupt::new_err(
                err.to_string(),
            ));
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

/// [`run`] for core work that polls a "keep going?" callback: the callback given to `f`
/// re-takes the GIL at most every `every` to run Python's signal handlers, and answers
/// `false` once one raised (Ctrl-C's `KeyboardInterrupt`, or whatever a handler raises).
/// The work then stops with [`CoreError::Cancelled`], and that Python exception is raised
/// in its place.
pub fn run_interruptible<T: Send>(
    py: Python<'_>,
    every: std::time::Duration,
    f: impl FnOnce(&mut dyn FnMut() -> bool) -> bearing_core::Result<T> + Send,
) -> PyResult<T> {
    let mut raised: Option<PyErr> = None;
    let outcome = {
        let raised = &mut raised;
        let mut last = std::time::Instant::now();
        let mut keep_going = move || {
            if raised.is_some() {
                return false;
            }
            if last.elapsed() < every {
                return true;
            }
            last = std::time::Instant::now();
            *raised = Python::attach(|py| py.check_signals().err());
            raised.is_none()
        };
        py.detach(|| guard(|| f(&mut keep_going)))
    };
    match (outcome, raised) {
        (Ok(Err(CoreError::Cancelled { .. })), Some(err)) => Err(err),
        (Ok(Ok(v)), _) => Ok(v),
        (Ok(Err(e)), _) => Err(to_pyerr(py, e)),
        (Err(msg), _) => Err(internal_error(py, msg)),
    }
}
