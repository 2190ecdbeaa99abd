//! Long core work watched from the Python thread: progress callbacks, Ctrl-C and exceptions
//! raised by either, for a single run and an ensemble alike.

use crate::errors::run;
use bearing_core::Progress;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

/// `err` with a note (PEP 678, where Python has `add_note`) saying where the work stopped.
fn with_note(py: Python<'_>, err: PyErr, p: Progress) -> PyErr {
    let value = err.value(py);
    if value.hasattr("add_note").unwrap_or(false) {
        let note = format!(
            "bearingrs: raised while simulating, at step {} of {}; the run stopped there",
            p.step, p.total
        );
        // a note that cannot be added leaves the exception as it is
        let _ = value.call_method1("add_note", (note,));
    }
    err
}

/// Runs `job` with the GIL released, giving it a watcher to call on this (the Python)
/// thread from time to time: the watcher runs Python's signal handlers and `progress(step,
/// total)`, and answers `false` to stop. Ctrl-C stops the job, which then ends with its own
/// documented error (`SimulationInterrupted`); an exception raised by `progress` or by a
/// signal handler other than Ctrl-C's stops it too and propagates as itself
/// (`SystemExit` and `KeyboardInterrupt` included), with a note saying where.
pub fn watched<T: Send>(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    job: impl FnOnce(&mut dyn FnMut(Progress) -> bool) -> bearing_core::Result<T> + Send,
) -> PyResult<T> {
    // The first exception raised on the watching thread, with the progress it was raised at.
    let mut raised: Option<(PyErr, Progress)> = None;
    let outcome = run(py, || {
        let mut watch = |p: Progress| {
            if raised.is_some() {
                return false;
            }
            Python::attach(|py| {
                let err = match py.check_signals() {
                    // Ctrl-C: the documented SimulationInterrupted
                    Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => return false,
                    Err(e) => Some(e),
                    Ok(()) => match &progress {
                        Some(cb) => cb.call1(py, (p.step, p.total)).err(),
                        None => None,
                    },
                };
                match err {
                    Some(e) => {
                        raised = Some((e, p));
                        false
                    }
                    None => true,
                }
            })
        };
        job(&mut watch)
    });
    if let Some((err, p)) = raised {
        return Err(with_note(py, err, p));
    }
    outcome
}
