//! The communication options of `_core.Scenario.simulate`, as Python hands them over
//! (checked for type and range there; against the scenario and the step in the core).

use crate::convert::trajectory_dict;
use crate::watching::watched;
use bearing_core::engine::communication::{Communication, Delay, Noise, Offsets, Switch};
use bearing_core::engine::events::Event;
use bearing_core::engine::prepared::Prepared;
use bearing_core::engine::watch::simulate_communicating_watched;
use bearing_core::{CoreError, Scenario, SimOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::time::Duration;

/// The offsets: `"random"` or one value per agent (`None`: synchronous).
#[derive(FromPyObject)]
pub(crate) enum OffsetsArg {
    Named(String),
    Given(Vec<f64>),
}

/// One delay for every link, or `(i, j, tau)` per directed link.
#[derive(FromPyObject)]
pub(crate) enum DelayArg {
    Uniform(f64),
    PerLink(Vec<(usize, usize, f64)>),
}

/// `(period, offsets, delay, loss, position_noise, velocity_noise, noise, schedule, seed)`,
/// a schedule entry `(time, remove, add)`.
pub(crate) type CommunicationArgs = (
    Option<f64>,
    Option<OffsetsArg>,
    DelayArg,
    f64,
    f64,
    f64,
    String,
    Vec<(f64, Vec<(usize, usize)>, Vec<(usize, usize)>)>,
    u64,
);

/// The core's options from the Python-side values.
pub(crate) fn communication(args: CommunicationArgs) -> bearing_core::Result<Communication> {
    let (period, offsets, delay, loss, position_noise, velocity_noise, noise, schedule, seed) =
        args;
    let offsets = match offsets {
        None => Offsets::Zero,
        Some(OffsetsArg::Named(s)) if s == "random" => Offsets::Random,
        Some(OffsetsArg::Named(s)) => {
            return Err(CoreError::invalid(
                "communication.offsets",
                format!("{s:?}; expected \"random\", None or one offset per agent"),
            ))
        }
        Some(OffsetsArg::Given(v)) => Offsets::Given(v),
    };
    let noise = match noise.as_str() {
        "gaussian" => Noise::Gaussian,
        "uniform" => Noise::Uniform,
        other => {
            return Err(CoreError::invalid(
                "communication.noise",
                format!("{other:?}; expected \"gaussian\" or \"uniform\""),
            ))
        }
    };
    Ok(Communication {
        period,
        offsets,
        delay: match delay {
            DelayArg::Uniform(t) => Delay::Uniform(t),
            DelayArg::PerLink(v) => Delay::PerLink(v),
        },
        loss,
        position_noise,
        velocity_noise,
        noise,
        schedule: schedule
            .into_iter()
            .map(|(time, remove, add)| Switch { time, remove, add })
            .collect(),
        seed,
    })
}

/// The run of `sc` with communication `comm`, watching `events`, as `_core.Scenario.simulate`
/// returns an RK4 run (its samples, the events' occurrences, the step counts).
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    comm: &Communication,
    events: &[Event],
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut run = watched(py, progress, |watch| {
        let every = Duration::from_millis(100);
        simulate_communicating_watched(sc, prepared, opts, comm, events, every, watch)
    })?;
    let trajectory = std::mem::take(&mut run.trajectory);
    let out = trajectory_dict(py, trajectory)?;
    crate::dense::add_outcome(py, &out, &run)?;
    Ok(out)
}
