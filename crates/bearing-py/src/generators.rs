//! `bearingrs._core.generate_*`: the formation generators of bearing-core, each returning the
//! formation and its nominal positions.

use crate::convert::shaped2;
use crate::errors::run;
use crate::formation::PyFormation;
use bearing_core::generators::{self, Generated, LatticeLeaders};
use bearing_core::Formation;
use pyo3::prelude::*;
use std::sync::Arc;

type Output<'py> = (PyFormation, Bound<'py, PyAny>);

/// Generates and builds the formation with the GIL released, then hands both to Python.
fn output<'py>(
    py: Python<'py>,
    generate: impl FnOnce() -> bearing_core::Result<Generated> + Send,
) -> PyResult<Output<'py>> {
    let (g, inner): (Generated, Formation) = run(py, move || {
        let g = generate()?;
        let f = g.formation()?;
        Ok((g, f))
    })?;
    let n = g.n();
    Ok((
        PyFormation {
            inner: Arc::new(inner),
        },
        shaped2(py, g.positions, n, g.dim),
    ))
}

/// `None`: two opposite corners; `k`: one leader per block of `k` agents along each axis.
fn placement(leader_spacing: Option<usize>) -> LatticeLeaders {
    leader_spacing.map_or(LatticeLeaders::Corners, LatticeLeaders::Spaced)
}

/// `nx x ny` lattice with one diagonal per cell; leaders at two opposite corners, or one per
/// `leader_spacing x leader_spacing` block.
#[pyfunction]
#[pyo3(signature = (nx, ny, spacing, leader_spacing=None))]
pub fn generate_lattice_2d(
    py: Python<'_>,
    nx: usize,
    ny: usize,
    spacing: f64,
    leader_spacing: Option<usize>,
) -> PyResult<Output<'_>> {
    let leaders = placement(leader_spacing);
    output(py, move || {
        generators::lattice_2d_with(nx, ny, spacing, leaders)
    })
}

/// `nx x ny x nz` lattice with one diagonal per face; leaders at two opposite corners, or one
/// per `leader_spacing`-sided block.
#[pyfunction]
#[pyo3(signature = (nx, ny, nz, spacing, leader_spacing=None))]
pub fn generate_lattice_3d(
    py: Python<'_>,
    nx: usize,
    ny: usize,
    nz: usize,
    spacing: f64,
    leader_spacing: Option<usize>,
) -> PyResult<Output<'_>> {
    let leaders = placement(leader_spacing);
    output(py, move || {
        generators::lattice_3d_with(nx, ny, nz, spacing, leaders)
    })
}

/// Regular `n`-gon with edges to the next `chords` agents.
#[pyfunction]
pub fn generate_ring(py: Python<'_>, n: usize, radius: f64, chords: usize) -> PyResult<Output<'_>> {
    output(py, move || generators::ring(n, radius, chords))
}

/// Random geometric formation in the unit cube; `radius=None` takes the core's default.
#[pyfunction]
#[pyo3(signature = (n, dim, radius, seed))]
pub fn generate_random_geometric(
    py: Python<'_>,
    n: usize,
    dim: usize,
    radius: Option<f64>,
    seed: u64,
) -> PyResult<Output<'_>> {
    let radius = radius.unwrap_or_else(|| generators::default_radius(n, dim));
    output(py, move || {
        generators::random_geometric(n, dim, radius, seed)
    })
}
