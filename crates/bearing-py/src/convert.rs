//! Conversions between numpy arrays and the core's flat row-major buffers.

use bearing_core::memory::try_with_capacity;
use bearing_core::{CoreError, Trajectory};
use nalgebra::DMatrix;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Row-major copy of a 2-D array view (any strides or memory order).
pub fn flat2(a: &PyReadonlyArray2<'_, f64>) -> (Vec<f64>, usize, usize) {
    let v = a.as_array();
    let (r, c) = v.dim();
    (v.iter().copied().collect(), r, c)
}

/// Copy of a 1-D array view.
pub fn flat1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// A 2-D array as a dense matrix.
pub fn matrix(a: &PyReadonlyArray2<'_, f64>) -> DMatrix<f64> {
    let (v, r, c) = flat2(a);
    DMatrix::from_row_slice(r, c, &v)
}

/// [`flat2`] with the copy reserved fallibly: `OutOfMemory` naming `field` instead of an
/// abort when the process cannot hold a second copy of the array.
pub fn try_flat2(
    field: &str,
    a: &PyReadonlyArray2<'_, f64>,
) -> bearing_core::Result<(Vec<f64>, usize, usize)> {
    let v = a.as_array();
    let (r, c) = v.dim();
    let mut out = try_with_capacity(r.saturating_mul(c), field)?;
    out.extend(v.iter().copied());
    Ok((out, r, c))
}

/// [`flat1`] with the copy reserved fallibly.
pub fn try_flat1(field: &str, a: &PyReadonlyArray1<'_, f64>) -> bearing_core::Result<Vec<f64>> {
    let v = a.as_array();
    let mut out = try_with_capacity(v.len(), field)?;
    out.extend(v.iter().copied());
    Ok(out)
}

/// [`matrix`] with the copy reserved fallibly (one copy, filled by columns).
pub fn try_matrix(
    field: &str,
    a: &PyReadonlyArray2<'_, f64>,
) -> bearing_core::Result<DMatrix<f64>> {
    let v = a.as_array();
    let (r, c) = v.dim();
    let mut out = try_with_capacity(r.saturating_mul(c), field)?;
    out.extend(v.t().iter().copied());
    Ok(DMatrix::from_vec(r, c, out))
}

/// An `(m, 2)` integer array of edges, refusing negative indices; the list is reserved
/// fallibly.
pub fn edges(a: &PyReadonlyArray2<'_, i64>) -> bearing_core::Result<Vec<(usize, usize)>> {
    let v = a.as_array();
    if v.ncols() != 2 {
        return Err(CoreError::invalid(
            "edges",
            format!("shape ({}, {}); expected (m, 2)", v.nrows(), v.ncols()),
        ));
    }
    let mut out = try_with_capacity(v.nrows(), "edges")?;
    for (k, row) in v.rows().into_iter().enumerate() {
        let (i, j) = (row[0], row[1]);
        if i < 0 || j < 0 {
            return Err(CoreError::invalid(
                format!("edges[{k}]"),
                format!("edge ({i}, {j}) has a negative agent index"),
            ));
        }
        out.push((i as usize, j as usize));
    }
    Ok(out)
}

/// Agent indices, refusing negative ones.
pub fn indices(field: &str, v: &[i64]) -> bearing_core::Result<Vec<usize>> {
    v.iter()
        .enumerate()
        .map(|(k, &a)| {
            usize::try_from(a).map_err(|_| {
                CoreError::invalid(
                    format!("{field}[{k}]"),
                    format!("agent index {a} is negative"),
                )
            })
        })
        .collect()
}

/// Dense matrix to a numpy array.
pub fn to_py2<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)])
        .into_pyarray(py)
        .into_any()
}

/// A flat buffer reshaped to `(rows, cols)`.
pub fn shaped2<'py>(py: Python<'py>, v: Vec<f64>, rows: usize, cols: usize) -> Bound<'py, PyAny> {
    Array2::from_shape_vec((rows, cols), v)
        .expect("buffer matches its shape")
        .into_pyarray(py)
        .into_any()
}

fn shaped3<'py>(py: Python<'py>, v: Vec<f64>, a: usize, b: usize, c: usize) -> Bound<'py, PyAny> {
    Array3::from_shape_vec((a, b, c), v)
        .expect("buffer matches its shape")
        .into_pyarray(py)
        .into_any()
}

/// Every array of a trajectory, shaped as the Python `Result` expects; the buffers move
/// into the arrays without a copy.
pub fn trajectory_dict(py: Python<'_>, tr: Trajectory) -> PyResult<Bound<'_, PyDict>> {
    let k = tr.len();
    let (n, d, nf, w) = (tr.n, tr.dim, tr.n_followers, tr.w);
    let out = PyDict::new(py);
    let r_total: usize = tr.n_params.iter().sum();
    let n_params: Vec<i64> = tr.n_params.iter().map(|&r| r as i64).collect();
    out.set_item("t", Array1::from(tr.t).into_pyarray(py))?;
    out.set_item("q", shaped3(py, tr.q, k, n, d))?;
    out.set_item("qdot", shaped3(py, tr.qdot, k, n, d))?;
    out.set_item("target", shaped3(py, tr.target, k, n, d))?;
    out.set_item("eta", shaped2(py, tr.eta, k, w))?;
    out.set_item("eta_hat", shaped3(py, tr.eta_hat, k, nf, w))?;
    out.set_item("s", shaped3(py, tr.s, k, nf, d))?;
    out.set_item("tau", shaped3(py, tr.tau, k, nf, d))?;
    // One (K, sum r_i) array and the counts; Python views it per follower.
    out.set_item("theta_hat_stacked", shaped2(py, tr.theta_hat, k, r_total))?;
    out.set_item("n_params", Array1::from(n_params).into_pyarray(py))?;
    out.set_item("position_error", shaped2(py, tr.position_error, k, nf))?;
    out.set_item(
        "min_distance",
        Array1::from(tr.min_distance).into_pyarray(py),
    )?;
    out.set_item("V1", Array1::from(tr.v1).into_pyarray(py))?;
    out.set_item("V2", Array1::from(tr.v2).into_pyarray(py))?;
    Ok(out)
}
