//! The one mapping from core errors (and panics) to the Python exceptions declared in
//! [`crate::exceptions`].

use crate::convert::trajectory_dict;
use crate::exceptions::{
    instance, AssumptionViolated, InternalError, InvalidInput, NumericalError, OutOfMemory,
    RiccatiError, SimulationDiverged, SimulationInterrupted,
};
use bearing_core::CoreError;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

/// Builds the Python exception for a core error, with its structured fields as attributes.
pub fn to_pyerr(py: Python<'_>, err: CoreError) -> PyErr {
    match build(py, err) {
        Ok(e) => e,
        Err(e) => e,
    }
}

/// One arm per variant, each naming every field, so that a new variant or field does not
/// compile until it is mapped.
fn build(py: Python<'_>, err: CoreError) -> PyResult<PyErr> {
    let message = err.to_string();
    let exc = match err {
        CoreError::InvalidInput { field, message: _ } => {
            let exc = instance::<InvalidInput>(py, message)?;
            exc.setattr("field", field)?;
            exc
        }
        CoreError::AssumptionViolated {
            assumption,
            message: _,
        } => {
            let exc = instance::<AssumptionViolated>(py, message)?;
            exc.setattr("assumption", assumption)?;
            exc
        }
        CoreError::Riccati { message: _ } => instance::<RiccatiError>(py, message)?,
        CoreError::Numerical {
            routine,
            message: _,
        } => {
            let exc = instance::<NumericalError>(py, message)?;
            exc.setattr("routine", routine)?;
            exc
        }
        CoreError::Diverged {
            time,
            follower,
            suggested_dt,
            partial,
        } => {
            let exc = instance::<SimulationDiverged>(py, message)?;
            exc.setattr("time", time)?;
            exc.setattr("follower", follower)?;
            exc.setattr("suggested_dt", suggested_dt)?;
            // The samples move into NumPy arrays (the message does not show them).
            exc.setattr("partial", trajectory_dict(py, *partial)?)?;
            exc
        }
        CoreError::Interrupted { time, partial } => {
            let exc = instance::<SimulationInterrupted>(py, message)?;
            exc.setattr("time", time)?;
            exc.setattr("partial", trajectory_dict(py, *partial)?)?;
            exc
        }
        CoreError::OutOfMemory {
            field,
            bytes,
            available,
        } => {
            let exc = instance::<OutOfMemory>(py, message)?;
            exc.setattr("field", field)?;
            exc.setattr("bytes", bytes)?;
            exc.setattr("available", available)?;
            exc
        }
        // Only reached when a caller stopped core work without keeping the Python error
        // that asked it to (see `run_interruptible`).
        CoreError::Cancelled { routine: _ } => return Ok(PyKeyboardInterrupt::new_err(message)),
    };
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
    match instance::<InternalError>(py, format!("internal error in the Rust core: {message}")) {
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
