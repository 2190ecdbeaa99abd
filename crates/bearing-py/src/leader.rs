//! `bearingrs._core.LeaderSystem`: the leader exosystem and its Riccati gain.

use crate::convert::{to_py2, try_flat1, try_matrix};
use crate::errors::run;
use bearing_core::LeaderSystem;
use bearing_linalg::riccati::is_detectable;
use nalgebra::DVector;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The leader system `eta_dot = S eta`, `v_c = F eta`.
#[pyclass(frozen, name = "LeaderSystem", module = "bearingrs._core")]
pub struct PyLeaderSystem {
    pub inner: LeaderSystem,
}

#[pymethods]
impl PyLeaderSystem {
    #[new]
    fn new(
        py: Python<'_>,
        s: PyReadonlyArray2<'_, f64>,
        f: PyReadonlyArray2<'_, f64>,
        eta0: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Self> {
        let (s, f, e) = (
            try_matrix("S", &s),
            try_matrix("F", &f),
            try_flat1("eta0", &eta0),
        );
        run(py, move || LeaderSystem::new(s?, f?, DVector::from_vec(e?)))
            .map(|inner| PyLeaderSystem { inner })
    }

    /// Riccati solution as a dict: `P`, `residual`, `closed_loop_abscissa`, `iterations` (sign
    /// steps), `polish_steps` and `polish_bound_hit` (Newton–Kleinman steps, bound reached).
    fn riccati<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ls = &self.inner;
        let sol = run(py, move || ls.riccati())?;
        let out = PyDict::new(py);
        out.set_item("P", to_py2(py, &sol.p))?;
        out.set_item("residual", sol.residual)?;
        out.set_item("closed_loop_abscissa", sol.closed_loop_abscissa)?;
        out.set_item("iterations", sol.iterations)?;
        out.set_item("polish_steps", sol.polish_steps)?;
        out.set_item("polish_bound_hit", sol.polish_bound_hit)?;
        Ok(out)
    }

    /// PBH detectability of `(S, F)`: `(detectable, offending eigenvalue or None)`.
    fn detectability(&self, py: Python<'_>) -> PyResult<(bool, Option<(f64, f64)>)> {
        let ls = &self.inner;
        run(py, move || Ok(is_detectable(ls.s(), ls.f())))
    }

    /// `eta(t)`.
    fn state<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyAny>> {
        let ls = &self.inner;
        let x = run(py, move || ls.state(t))?;
        Ok(Array1::from(x.as_slice().to_vec())
            .into_pyarray(py)
            .into_any())
    }

    /// `v_c(t) = F eta(t)`.
    fn velocity<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyAny>> {
        let ls = &self.inner;
        let x = run(py, move || ls.velocity(t))?;
        Ok(Array1::from(x.as_slice().to_vec())
            .into_pyarray(py)
            .into_any())
    }

    #[getter]
    fn w(&self) -> usize {
        self.inner.w()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
}
