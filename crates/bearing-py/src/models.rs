//! `bearingrs._core.Model`: one follower's Euler-Lagrange model, evaluated by the core.

use crate::convert::{shaped2, try_flat1};
use crate::errors::run;
use bearing_core::{CoreError, ElModel, Model, RegressorArgs};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

/// An Euler-Lagrange model of any registered kind (`bearing_core::paper::models::KINDS`).
#[pyclass(frozen, name = "Model", module = "bearingrs._core")]
pub struct PyModel {
    pub inner: Model,
}

fn vector(field: &str, v: &PyReadonlyArray1<'_, f64>, d: usize) -> bearing_core::Result<Vec<f64>> {
    // the length first: a wrong one is refused before anything is copied
    let len = v.as_array().len();
    if len != d {
        return Err(CoreError::invalid(
            field,
            format!("length {len}; expected {d} (the model's dimension)"),
        ));
    }
    try_flat1(field, v)
}

impl PyModel {
    fn eval<'py>(
        &self,
        py: Python<'py>,
        args: &[(&str, &PyReadonlyArray1<'_, f64>)],
        cols: usize,
        f: impl Fn(&Model, &[Vec<f64>], &mut [f64]) + Send + Sync,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        let vals: Vec<bearing_core::Result<Vec<f64>>> =
            args.iter().map(|(name, a)| vector(name, a, d)).collect();
        let m = &self.inner;
        let out = run(py, move || {
            let vals = vals.into_iter().collect::<bearing_core::Result<Vec<_>>>()?;
            let mut out = bearing_core::memory::try_filled(d * cols, 0.0, "dim")?;
            f(m, &vals, &mut out);
            Ok(out)
        })?;
        Ok(shaped2(py, out, d, cols))
    }
}

#[pymethods]
impl PyModel {
    #[new]
    fn new(py: Python<'_>, kind: String, dim: usize, theta: Vec<f64>) -> PyResult<Self> {
        run(py, move || Model::from_kind(&kind, dim, &theta)).map(|inner| PyModel { inner })
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    #[getter]
    fn theta(&self) -> Vec<f64> {
        self.inner.theta().to_vec()
    }
    #[getter]
    fn n_params(&self) -> usize {
        self.inner.n_params()
    }
    /// `inf_q lambda_min(M(q))`.
    #[getter]
    fn inertia_lower_bound(&self) -> f64 {
        self.inner.inertia_lower_bound()
    }

    /// `M(q)`.
    fn inertia<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        self.eval(py, &[("q", &q)], d, |m, v, out| m.inertia(&v[0], out))
    }
    /// `dM/dt` along `qdot`.
    fn inertia_rate<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        qdot: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        self.eval(py, &[("q", &q), ("qdot", &qdot)], d, |m, v, out| {
            m.inertia_rate(&v[0], &v[1], out)
        })
    }
    /// `C(q, qdot)`.
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        qdot: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        self.eval(py, &[("q", &q), ("qdot", &qdot)], d, |m, v, out| {
            m.coriolis(&v[0], &v[1], out)
        })
    }
    /// `D(q, qdot)`.
    fn damping<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        qdot: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = self.inner.dim();
        self.eval(py, &[("q", &q), ("qdot", &qdot)], d, |m, v, out| {
            m.damping(&v[0], &v[1], out)
        })
    }
    /// The restoring force `g(q)`, as a `(d, 1)` array.
    fn restoring<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.eval(py, &[("q", &q)], 1, |m, v, out| m.restoring(&v[0], out))
    }
    /// `Y(q, qdot, zeta, zeta_dot)`, `(d, r)`.
    fn regressor<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        qdot: PyReadonlyArray1<'_, f64>,
        zeta: PyReadonlyArray1<'_, f64>,
        zeta_dot: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let r = self.inner.n_params();
        self.eval(
            py,
            &[
                ("q", &q),
                ("qdot", &qdot),
                ("zeta", &zeta),
                ("zeta_dot", &zeta_dot),
            ],
            r,
            |m, v, out| m.regressor(RegressorArgs::new(m, &v[0], &v[1], &v[2], &v[3]), out),
        )
    }
    /// `qddot = M^{-1} (tau - C qdot - D qdot - g)`, as a `(d, 1)` array.
    fn acceleration<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
        qdot: PyReadonlyArray1<'_, f64>,
        tau: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.eval(
            py,
            &[("q", &q), ("qdot", &qdot), ("tau", &tau)],
            1,
            |m, v, out| m.acceleration(&v[0], &v[1], &v[2], out),
        )
    }
}
