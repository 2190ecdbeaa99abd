//! `bearingrs._core.check` and `bearingrs._core.certificate`: assumption reports and
//! Proposition 1, built on the same scenario assembly as `simulate`.

use crate::errors::{guard, internal_error, run, to_pyerr};
use crate::formation::PyFormation;
use crate::leader::PyLeaderSystem;
use crate::models::PyModel;
use crate::simulate::build;
use bearing_core::{certificate as cert, check as chk};
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// Every assumption of the paper on one scenario: a list of dicts with `name`,
/// `condition`, `value`, `relation`, `threshold`, `passed`, `detail`.
#[pyfunction]
#[pyo3(signature = (formation, leader, models, observer_gain, k_s, k_theta, leader_positions,
    follower_positions, follower_velocities, s, eta_hat, eta_tilde, theta_hat, theta_tilde,
    samples=1000))]
#[allow(clippy::too_many_arguments)]
pub fn check<'py>(
    py: Python<'py>,
    formation: PyRef<'py, PyFormation>,
    leader: PyRef<'py, PyLeaderSystem>,
    models: Vec<PyRef<'py, PyModel>>,
    observer_gain: f64,
    k_s: Vec<PyReadonlyArray2<'py, f64>>,
    k_theta: Vec<PyReadonlyArray2<'py, f64>>,
    leader_positions: PyReadonlyArray2<'py, f64>,
    follower_positions: PyReadonlyArray2<'py, f64>,
    follower_velocities: Option<PyReadonlyArray2<'py, f64>>,
    s: Option<PyReadonlyArray2<'py, f64>>,
    eta_hat: Option<PyReadonlyArray2<'py, f64>>,
    eta_tilde: Option<PyReadonlyArray2<'py, f64>>,
    theta_hat: Option<Vec<PyReadonlyArray1<'py, f64>>>,
    theta_tilde: Option<Vec<PyReadonlyArray1<'py, f64>>>,
    samples: usize,
) -> PyResult<Bound<'py, PyList>> {
    let sc = guard(|| {
        build(
            &formation,
            &leader,
            &models,
            observer_gain,
            &k_s,
            &k_theta,
            &leader_positions,
            &follower_positions,
            follower_velocities.as_ref(),
            s.as_ref(),
            eta_hat.as_ref(),
            eta_tilde.as_ref(),
            theta_hat.as_ref(),
            theta_tilde.as_ref(),
        )
    })
    .map_err(|m| internal_error(py, m))?
    .map_err(|e| to_pyerr(py, e))?;
    let items = run(py, move || chk::check(&sc, samples))?;
    let out = PyList::empty(py);
    for it in items {
        let d = PyDict::new(py);
        d.set_item("name", it.name)?;
        d.set_item("condition", it.condition)?;
        d.set_item("value", it.value)?;
        d.set_item("relation", it.relation)?;
        d.set_item("threshold", it.threshold)?;
        d.set_item("passed", it.passed)?;
        d.set_item("detail", it.detail)?;
        out.append(d)?;
    }
    Ok(out)
}

/// Proposition 1 with every term, as a dict.
#[pyfunction]
#[pyo3(signature = (formation, leader, models, observer_gain, k_s, k_theta, leader_positions,
    follower_positions, follower_velocities, s, eta_hat, eta_tilde, theta_hat, theta_tilde,
    safety_distance))]
#[allow(clippy::too_many_arguments)]
pub fn certificate<'py>(
    py: Python<'py>,
    formation: PyRef<'py, PyFormation>,
    leader: PyRef<'py, PyLeaderSystem>,
    models: Vec<PyRef<'py, PyModel>>,
    observer_gain: f64,
    k_s: Vec<PyReadonlyArray2<'py, f64>>,
    k_theta: Vec<PyReadonlyArray2<'py, f64>>,
    leader_positions: PyReadonlyArray2<'py, f64>,
    follower_positions: PyReadonlyArray2<'py, f64>,
    follower_velocities: Option<PyReadonlyArray2<'py, f64>>,
    s: Option<PyReadonlyArray2<'py, f64>>,
    eta_hat: Option<PyReadonlyArray2<'py, f64>>,
    eta_tilde: Option<PyReadonlyArray2<'py, f64>>,
    theta_hat: Option<Vec<PyReadonlyArray1<'py, f64>>>,
    theta_tilde: Option<Vec<PyReadonlyArray1<'py, f64>>>,
    safety_distance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = guard(|| {
        build(
            &formation,
            &leader,
            &models,
            observer_gain,
            &k_s,
            &k_theta,
            &leader_positions,
            &follower_positions,
            follower_velocities.as_ref(),
            s.as_ref(),
            eta_hat.as_ref(),
            eta_tilde.as_ref(),
            theta_hat.as_ref(),
            theta_tilde.as_ref(),
        )
    })
    .map_err(|m| internal_error(py, m))?
    .map_err(|e| to_pyerr(py, e))?;
    let c = run(py, move || cert::certificate(&sc, safety_distance))?;
    let d = PyDict::new(py);
    d.set_item("safety_distance", c.safety_distance)?;
    d.set_item("n", c.n)?;
    d.set_item("lambda_min_bff", c.lambda_min_bff)?;
    d.set_item("lambda_min_lff", c.lambda_min_lff)?;
    d.set_item("lambda_min_pf", c.lambda_min_pf)?;
    d.set_item("V1_0", c.v1_0)?;
    d.set_item("V2_0", c.v2_0)?;
    d.set_item("inertia_lower_bounds", c.inertia_lower_bounds.clone())?;
    d.set_item("min_inertia_lower_bound", c.min_inertia_lower_bound)?;
    d.set_item("F_norm", c.f_norm)?;
    d.set_item("D_s", c.d_s)?;
    d.set_item("D_v", c.d_v)?;
    d.set_item("D_bar", c.d_bar)?;
    d.set_item("q_tilde0", c.q_tilde0)?;
    d.set_item("target_min_distance", c.target_min_distance)?;
    d.set_item("paper_rhs", c.paper_rhs)?;
    d.set_item("sharp_rhs", c.sharp_rhs)?;
    d.set_item("valid", c.valid())?;
    d.set_item("paper_holds", c.paper_holds())?;
    d.set_item("sharp_holds", c.sharp_holds())?;
    d.set_item("envelope", c.envelope())?;
    let premises = PyList::empty(py);
    for p in &c.premises {
        premises.append((p.name.clone(), p.holds, p.detail.clone()))?;
    }
    d.set_item("premises", premises)?;
    Ok(d)
}

/// Builds and checks the core scenario without running anything (shapes, finiteness,
/// gains symmetric positive definite, models matching the formation).
#[pyfunction]
#[pyo3(signature = (formation, leader, models, observer_gain, k_s, k_theta, leader_positions,
    follower_positions, follower_velocities, s, eta_hat, eta_tilde, theta_hat, theta_tilde))]
#[allow(clippy::too_many_arguments)]
pub fn validate<'py>(
    py: Python<'py>,
    formation: PyRef<'py, PyFormation>,
    leader: PyRef<'py, PyLeaderSystem>,
    models: Vec<PyRef<'py, PyModel>>,
    observer_gain: f64,
    k_s: Vec<PyReadonlyArray2<'py, f64>>,
    k_theta: Vec<PyReadonlyArray2<'py, f64>>,
    leader_positions: PyReadonlyArray2<'py, f64>,
    follower_positions: PyReadonlyArray2<'py, f64>,
    follower_velocities: Option<PyReadonlyArray2<'py, f64>>,
    s: Option<PyReadonlyArray2<'py, f64>>,
    eta_hat: Option<PyReadonlyArray2<'py, f64>>,
    eta_tilde: Option<PyReadonlyArray2<'py, f64>>,
    theta_hat: Option<Vec<PyReadonlyArray1<'py, f64>>>,
    theta_tilde: Option<Vec<PyReadonlyArray1<'py, f64>>>,
) -> PyResult<()> {
    guard(|| {
        build(
            &formation,
            &leader,
            &models,
            observer_gain,
            &k_s,
            &k_theta,
            &leader_positions,
            &follower_positions,
            follower_velocities.as_ref(),
            s.as_ref(),
            eta_hat.as_ref(),
            eta_tilde.as_ref(),
            theta_hat.as_ref(),
            theta_tilde.as_ref(),
        )
    })
    .map_err(|m| internal_error(py, m))?
    .map_err(|e| to_pyerr(py, e))?;
    Ok(())
}
