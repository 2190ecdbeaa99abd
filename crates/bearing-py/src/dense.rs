//! The method, output times and events of `_core.Scenario.simulate`, and what a run with
//! them gives back besides its samples.

use bearing_core::engine::dense_run::{DenseOptions, DenseRun, Method};
use bearing_core::engine::dopri5::Tolerances;
use bearing_core::engine::events::{Event, EventKind};
use bearing_core::CoreError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// One event as Python hands it over: kind, threshold, the pair (for `distance_below`) and
/// whether it ends the run.
pub(crate) type EventArgs = (String, f64, Option<(usize, usize)>, bool);

/// The core's options from the Python-side values (checked for type there; ranges here).
pub(crate) fn dense_options(
    method: &str,
    rtol: f64,
    atol: f64,
    t_eval: Option<Vec<f64>>,
    events: Vec<EventArgs>,
) -> bearing_core::Result<DenseOptions> {
    let method = match method {
        "rk4" => Method::Rk4,
        "dopri5" => Method::Dopri5(Tolerances { rtol, atol }),
        other => {
            return Err(CoreError::invalid(
                "method",
                format!("{other:?}; expected \"rk4\" or \"dopri5\""),
            ))
        }
    };
    let events = events
        .into_iter()
        .enumerate()
        .map(|(k, (kind, threshold, agents, terminal))| {
            let kind = match (kind.as_str(), agents) {
                ("min_distance_below", None) => EventKind::MinDistanceBelow {
                    distance: threshold,
                },
                ("position_error_below", None) => {
                    EventKind::PositionErrorBelow { error: threshold }
                }
                ("distance_below", Some(agents)) => EventKind::DistanceBelow {
                    agents,
                    distance: threshold,
                },
                (other, _) => {
                    return Err(CoreError::invalid(
                        format!("events[{k}]"),
                        format!(
                            "{other:?} with agents {agents:?}; expected min_distance_below, \
                             position_error_below, or distance_below with two agents"
                        ),
                    ))
                }
            };
            Ok(Event { kind, terminal })
        })
        .collect::<bearing_core::Result<Vec<_>>>()?;
    Ok(DenseOptions {
        method,
        t_eval,
        events,
    })
}

/// Adds `events` (a list of dicts: `event`, `time`, `agents`), `stats` (accepted and
/// rejected steps, evaluations of the right-hand side) and `terminated_by` to `out`.
pub(crate) fn add_outcome(py: Python<'_>, out: &Bound<'_, PyDict>, run: &DenseRun) -> PyResult<()> {
    let events = PyList::empty(py);
    for hit in &run.events {
        let e = PyDict::new(py);
        e.set_item("event", hit.event)?;
        e.set_item("time", hit.time)?;
        e.set_item("agents", hit.agents.clone())?;
        events.append(e)?;
    }
    out.set_item("events", events)?;
    let stats = PyDict::new(py);
    stats.set_item("accepted", run.counts.accepted)?;
    stats.set_item("rejected", run.counts.rejected)?;
    stats.set_item("rhs_evaluations", run.counts.rhs_evaluations)?;
    out.set_item("stats", stats)?;
    out.set_item("terminated_by", run.terminated_by)?;
    Ok(())
}
