//! `Scenario.simulate_ensemble`: the members cross from Python, run in the core with the
//! scenario's set-up, and come back stacked along a leading member axis.

use crate::convert::trajectory_dict;
use crate::models::PyModel;
use crate::simulate::{follower_models, initial_from};
use bearing_core::engine::ensemble::{Keep, Member, MemberRun};
use bearing_core::engine::run_metrics::RunMetrics;
use bearing_core::{CoreError, ElModel, Scenario, Trajectory};
use numpy::ndarray::{Array1, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// One member as Python hands it over: the parts of an `Initial` (as for the scenario
/// itself) and optionally the followers' models.
pub type MemberArgs<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    Option<(String, PyReadonlyArray2<'py, f64>)>,
    Option<(String, PyReadonlyArray2<'py, f64>)>,
    Option<(String, Vec<PyReadonlyArray1<'py, f64>>)>,
    Option<Vec<PyRef<'py, PyModel>>>,
);

/// The members as the core takes them; a member refused here names itself.
pub fn members(sc: &Scenario, args: &[MemberArgs<'_>]) -> bearing_core::Result<Vec<Member>> {
    let fm = &sc.formation;
    let (nf, d, w) = (fm.n_followers(), fm.dim(), sc.leader.w());
    args.iter()
        .enumerate()
        .map(
            |(k, (leaders, followers, velocity, observer, parameters, models))| {
                let models = models.as_ref().map(|m| follower_models(m, nf));
                let n_params = |i: usize| match &models {
                    Some(m) => m[i.min(m.len().saturating_sub(1))].n_params(),
                    None => sc.models[i].n_params(),
                };
                if let Some(m) = &models {
                    if m.len() != nf {
                        return Err(CoreError::invalid(
                            format!("members[{k}].models"),
                            format!("{} models for {nf} followers", m.len()),
                        ));
                    }
                }
                let initial = initial_from(
                    nf,
                    d,
                    w,
                    &n_params,
                    leaders,
                    followers,
                    velocity.as_ref(),
                    observer.as_ref(),
                    parameters.as_ref(),
                )
                .map_err(|e| e.for_member(k))?;
                Ok(Member { initial, models })
            },
        )
        .collect()
}

/// What a member's run came to, for Python: `status` (`"ok"`, `"diverged"` or
/// `"error"`), the error as `"ExceptionName: message"` (the exception a run of the member
/// alone raises), and for a divergence its time, follower and suggested step. The error is
/// taken out of `run`.
fn outcome<'py>(py: Python<'py>, run: &mut MemberRun) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let nan = f64::NAN;
    let (status, time, follower, suggested) = match &run.error {
        None => ("ok", nan, None, nan),
        Some(CoreError::Diverged {
            time,
            follower,
            suggested_dt,
            ..
        }) => ("diverged", *time, Some(*follower), *suggested_dt),
        Some(_) => ("error", nan, None, nan),
    };
    out.set_item("status", status)?;
    let error = match run.error.take() {
        Some(e) => {
            let exc = crate::errors::to_pyerr(py, e);
            let value = exc.value(py);
            format!("{}: {}", value.get_type().name()?, value.str()?)
        }
        None => String::new(),
    };
    out.set_item("error", error)?;
    out.set_item("time", time)?;
    out.set_item("follower", follower)?;
    out.set_item("suggested_dt", suggested)?;
    out.set_item("samples", run.samples.len())?;
    Ok(out)
}

/// Every sampled array of every member, stacked along a leading member axis; a member that
/// stopped early is padded with NaN after its last sample.
fn stacked<'py>(
    py: Python<'py>,
    runs: Vec<MemberRun>,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let m = runs.len();
    // the shape of one sample of each field, from the first member's dict of arrays
    type Field = (&'static str, fn(&mut Trajectory) -> &mut Vec<f64>);
    const FIELDS: [Field; 13] = [
        ("t", |t| &mut t.t),
        ("q", |t| &mut t.q),
        ("qdot", |t| &mut t.qdot),
        ("target", |t| &mut t.target),
        ("eta", |t| &mut t.eta),
        ("eta_hat", |t| &mut t.eta_hat),
        ("s", |t| &mut t.s),
        ("tau", |t| &mut t.tau),
        ("theta_hat_stacked", |t| &mut t.theta_hat),
        ("position_error", |t| &mut t.position_error),
        ("min_distance", |t| &mut t.min_distance),
        ("V1", |t| &mut t.v1),
        ("V2", |t| &mut t.v2),
    ];
    let Some(first) = runs.iter().find(|r| !r.samples.is_empty()) else {
        out.set_item("members", m)?;
        return Ok(out);
    };
    let shapes = {
        let one = trajectory_dict(py, first.samples.clone())?;
        out.set_item("n_params", one.get_item("n_params")?)?;
        FIELDS
            .iter()
            .map(|(name, _)| -> PyResult<Vec<usize>> {
                let shape: Vec<usize> = one
                    .get_item(name)?
                    .expect("every field is in the dict")
                    .getattr("shape")?
                    .extract()?;
                Ok(shape[1..].to_vec())
            })
            .collect::<PyResult<Vec<_>>>()?
    };
    let mut runs = runs;
    for ((name, field), shape) in FIELDS.iter().zip(shapes) {
        let per: usize = shape.iter().product();
        let mut all = Vec::new();
        all.try_reserve_exact(m * samples * per).map_err(|_| {
            crate::errors::to_pyerr(
                py,
                CoreError::OutOfMemory {
                    field: "members".into(),
                    bytes: m * samples * per * 8,
                    available: None,
                },
            )
        })?;
        for run in &mut runs {
            let values = std::mem::take(field(&mut run.samples));
            all.extend_from_slice(&values);
            all.resize(all.len() + samples * per - values.len(), f64::NAN);
        }
        let mut dims = vec![m, samples];
        dims.extend(shape);
        let array = ArrayD::from_shape_vec(IxDyn(&dims), all).expect("buffer matches its shape");
        out.set_item(*name, array.into_pyarray(py))?;
    }
    Ok(out)
}

/// The metrics of every member as arrays of length `M`.
fn metrics<'py>(py: Python<'py>, runs: &[MemberRun]) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let column = |f: fn(&RunMetrics) -> f64| -> Vec<f64> {
        runs.iter()
            .map(|r| r.metrics.as_ref().map_or(f64::NAN, f))
            .collect()
    };
    type Column = (&'static str, fn(&RunMetrics) -> f64);
    let columns: [Column; 7] = [
        ("min_distance", |m| m.min_distance),
        ("final_position_error", |m| m.final_position_error),
        ("max_position_error", |m| m.max_position_error),
        ("max_formation_error", |m| m.max_formation_error),
        ("v1_max_rise", |m| m.v1_max_rise),
        ("convergence_time", |m| m.convergence_time),
        ("t_last", |m| m.t_last),
    ];
    for (name, f) in columns {
        out.set_item(name, Array1::from(column(f)).into_pyarray(py))?;
    }
    Ok(out)
}

/// The Python answer of an ensemble: `{"members": [outcome, ...], "samples" or "metrics":
/// {...}}`.
pub fn to_py<'py>(
    py: Python<'py>,
    runs: Vec<MemberRun>,
    keep: Keep,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let mut runs = runs;
    let outcomes = PyList::empty(py);
    for r in &mut runs {
        outcomes.append(outcome(py, r)?)?;
    }
    out.set_item("members", outcomes)?;
    match keep {
        Keep::Metrics { .. } => out.set_item("metrics", metrics(py, &runs)?)?,
        Keep::Samples => out.set_item("samples", stacked(py, runs, samples)?)?,
    }
    Ok(out)
}
