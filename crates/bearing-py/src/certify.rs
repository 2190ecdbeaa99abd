//! Conversions of the assumption report and of the Proposition 1 certificate to Python.

use bearing_core::analysis::certificate::Certificate;
use bearing_core::analysis::check::CheckItem;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The envelope of Proposition 1's proof at each time of `t` (the core's formula).
#[pyfunction]
pub fn envelope_at<'py>(
    py: Python<'py>,
    lambda_min_bff: f64,
    q_tilde0: f64,
    d_bar: f64,
    t: PyReadonlyArray1<'py, f64>,
) -> Bound<'py, PyArray1<f64>> {
    let t = t.as_array();
    t.iter()
        .map(|&t| {
            bearing_core::analysis::certificate::envelope_at(lambda_min_bff, q_tilde0, d_bar, t)
        })
        .collect::<Vec<f64>>()
        .into_pyarray(py)
}

/// The check items as a list of dicts.
pub fn items_to_py(py: Python<'_>, items: Vec<CheckItem>) -> PyResult<Bound<'_, PyList>> {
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

/// Every term of the certificate, with the verdicts, as a dict.
pub fn certificate_to_py<'py>(py: Python<'py>, c: &Certificate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("safety_distance", c.safety_distance)?;
    d.set_item("n", c.n)?;
    d.set_item("lambda_min_bff", c.lambda_min_bff)?;
    d.set_item("lambda_min_bff_estimate", c.lambda_min_bff_estimate)?;
    d.set_item("lambda_min_bff_bound", c.lambda_min_bff_bound)?;
    d.set_item("lambda_min_lff", c.lambda_min_lff)?;
    d.set_item("lambda_min_lff_estimate", c.lambda_min_lff_estimate)?;
    d.set_item("lambda_min_lff_bound", c.lambda_min_lff_bound)?;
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
    d.set_item("observer_terms_bounded", c.observer_terms_bounded)?;
    let premises = PyList::empty(py);
    for p in &c.premises {
        premises.append((p.name.clone(), p.holds, p.detail.clone()))?;
    }
    d.set_item("premises", premises)?;
    Ok(d)
}
