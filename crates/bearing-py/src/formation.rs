//! `bearingrs._core.Formation`: the formation and its matrices.

use crate::convert::{edges, indices, shaped2, try_flat2};
use crate::errors::run;
use bearing_core::memory::try_with_capacity;
use bearing_core::paper::laplacian::{
    try_bearing_laplacian_triplets, try_dense_row_major, try_laplacian_triplets, Block,
};
use bearing_core::{paper::target, CoreError, Formation};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::prelude::*;
use std::sync::Arc;

/// A formation: agents, undirected edges with desired bearings, leaders.
#[pyclass(frozen, name = "Formation", module = "bearingrs._core")]
pub struct PyFormation {
    pub inner: Arc<Formation>,
}

fn block(name: &str) -> bearing_core::Result<Block> {
    match name {
        "all" => Ok(Block::All),
        "followers" => Ok(Block::Followers),
        "leaders" => Ok(Block::Leaders),
        other => Err(CoreError::invalid(
            "block",
            format!("{other:?}; expected 'all', 'followers' or 'leaders'"),
        )),
    }
}

type Triplets<'py> = (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>);

/// Rows, columns and values of a triplet list as three arrays, reserved fallibly.
type TripletArrays = (Vec<i64>, Vec<i64>, Vec<f64>);

fn triplet_arrays(t: Vec<(usize, usize, f64)>) -> bearing_core::Result<TripletArrays> {
    let mut rows = try_with_capacity(t.len(), "edges")?;
    let mut cols = try_with_capacity(t.len(), "edges")?;
    let mut vals = try_with_capacity(t.len(), "edges")?;
    for (r, c, v) in t {
        rows.push(r as i64);
        cols.push(c as i64);
        vals.push(v);
    }
    Ok((rows, cols, vals))
}

fn triplets_to_py(py: Python<'_>, (rows, cols, vals): TripletArrays) -> Triplets<'_> {
    (
        Array1::from(rows).into_pyarray(py).into_any(),
        Array1::from(cols).into_pyarray(py).into_any(),
        Array1::from(vals).into_pyarray(py).into_any(),
    )
}

#[pymethods]
impl PyFormation {
    /// Formation from explicit bearings `(m, d)` for edges `(m, 2)` among `n` agents.
    #[new]
    fn new(
        py: Python<'_>,
        n: usize,
        edge_array: PyReadonlyArray2<'_, i64>,
        bearings: PyReadonlyArray2<'_, f64>,
        leaders: Vec<i64>,
    ) -> PyResult<Self> {
        let g = try_flat2("bearings", &bearings);
        let e = edges(&edge_array);
        run(py, move || {
            let (g, m, d) = g?;
            let e = e?;
            if m != e.len() {
                return Err(CoreError::invalid(
                    "bearings",
                    format!(
                        "{m} rows for {} edges; expected one bearing per edge",
                        e.len()
                    ),
                ));
            }
            let l = indices("leaders", &leaders)?;
            Formation::new(n, d, &e, &g, &l)
        })
        .map(|inner| PyFormation {
            inner: Arc::new(inner),
        })
    }

    /// Formation whose bearings are those of the nominal `positions` `(n, d)`.
    #[staticmethod]
    fn from_positions(
        py: Python<'_>,
        positions: PyReadonlyArray2<'_, f64>,
        edge_array: PyReadonlyArray2<'_, i64>,
        leaders: Vec<i64>,
    ) -> PyResult<Self> {
        let p = try_flat2("positions", &positions);
        let e = edges(&edge_array);
        run(py, move || {
            let (p, _, d) = p?;
            let l = indices("leaders", &leaders)?;
            Formation::from_positions(&p, d, &e?, &l)
        })
        .map(|inner| PyFormation {
            inner: Arc::new(inner),
        })
    }

    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    #[getter]
    fn leaders(&self) -> Vec<usize> {
        self.inner.leaders().to_vec()
    }
    #[getter]
    fn followers(&self) -> Vec<usize> {
        self.inner.followers().to_vec()
    }
    #[getter]
    fn edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let e = self.inner.edges();
        numpy::ndarray::Array2::from_shape_fn((e.len(), 2), |(k, c)| {
            if c == 0 {
                e[k].0 as i64
            } else {
                e[k].1 as i64
            }
        })
        .into_pyarray(py)
        .into_any()
    }
    #[getter]
    fn bearings<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let m = self.inner.edges().len();
        shaped2(py, self.inner.bearings().to_vec(), m, self.inner.dim())
    }

    /// Dense block of the bearing Laplacian: rows and cols in 'all', 'followers', 'leaders'.
    fn bearing_laplacian<'py>(
        &self,
        py: Python<'py>,
        rows: &str,
        cols: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let f = &self.inner;
        let (r, c) = (rows.to_string(), cols.to_string());
        let (m, nr, nc) = run(py, move || {
            try_dense_row_major(f, block(&r)?, block(&c)?, true)
        })?;
        Ok(shaped2(py, m, nr, nc))
    }

    /// Triplets `(rows, cols, values)` of a block of the bearing Laplacian.
    fn bearing_laplacian_triplets<'py>(
        &self,
        py: Python<'py>,
        rows: &str,
        cols: &str,
    ) -> PyResult<Triplets<'py>> {
        let f = &self.inner;
        let (r, c) = (rows.to_string(), cols.to_string());
        let t = run(py, move || {
            let t = try_bearing_laplacian_triplets(f, block(&r)?, block(&c)?)?;
            triplet_arrays(t)
        })?;
        Ok(triplets_to_py(py, t))
    }

    /// Dense block of the graph Laplacian.
    fn laplacian<'py>(
        &self,
        py: Python<'py>,
        rows: &str,
        cols: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let f = &self.inner;
        let (r, c) = (rows.to_string(), cols.to_string());
        let (m, nr, nc) = run(py, move || {
            try_dense_row_major(f, block(&r)?, block(&c)?, false)
        })?;
        Ok(shaped2(py, m, nr, nc))
    }

    /// Triplets of a block of the graph Laplacian.
    fn laplacian_triplets<'py>(
        &self,
        py: Python<'py>,
        rows: &str,
        cols: &str,
    ) -> PyResult<Triplets<'py>> {
        let f = &self.inner;
        let (r, c) = (rows.to_string(), cols.to_string());
        let t = run(py, move || {
            let t = try_laplacian_triplets(f, block(&r)?, block(&c)?)?;
            triplet_arrays(t)
        })?;
        Ok(triplets_to_py(py, t))
    }

    /// Target positions `(n, d)` of all agents for the given leader positions `(n_l, d)`.
    fn target<'py>(
        &self,
        py: Python<'py>,
        leader_positions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let lp = try_flat2("leader_positions", &leader_positions);
        let f = &self.inner;
        let t = run(py, move || {
            target::target(f, &lp?.0, &target::SolverOptions::for_target())
        })?;
        Ok(shaped2(py, t, f.n(), f.dim()))
    }

    /// `lambda_min(B_ff)`.
    fn lambda_min_bearing_ff(&self, py: Python<'_>) -> PyResult<f64> {
        let f = &self.inner;
        run(py, move || {
            target::lambda_min_bearing_ff(f, &target::SolverOptions::default())
        })
    }

    /// `lambda_min(L_ff)` alone: no `lambda_max` solve, which on a large lattice costs
    /// thousands of Lanczos products.
    fn lambda_min_laplacian_ff(&self, py: Python<'_>) -> PyResult<f64> {
        let f = &self.inner;
        run(py, move || {
            target::lambda_min_laplacian_ff(f, &target::SolverOptions::default())
                .map(|(value, _)| value)
        })
    }

    /// `lambda_min(L_ff)` proven from below by the leaders' cells (a small eigenproblem per
    /// distinct cell, at any size); `None` when a cell is too large or unreached.
    fn laplacian_ff_cell_bound(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        let f = &self.inner;
        run(py, move || {
            Ok(target::laplacian_ff_cell_bound(f, target::MAX_CELL_FOLLOWERS).map(|b| b.bound))
        })
    }

    /// `(lambda_min(L_ff), lambda_max(L_ff))`.
    fn laplacian_ff_extremes(&self, py: Python<'_>) -> PyResult<(f64, f64)> {
        let f = &self.inner;
        run(py, move || {
            target::laplacian_ff_extremes(f, &target::SolverOptions::default())
        })
    }
}
