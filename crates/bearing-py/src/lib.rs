//! Python bindings of bearing-core: conversion, validation of shapes and error mapping only.

mod certify;
mod communication;
mod convert;
mod dense;
mod ensemble;
mod error_samples;
mod errors;
mod exceptions;
mod formation;
mod generators;
mod leader;
mod models;
mod simulate;
mod watching;

use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// The compiled core of bearingrs.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "BEARING_UNIT_TOLERANCE",
        bearing_core::paper::formation::BEARING_UNIT_TOLERANCE,
    )?;
    // the models' default parameters have their home in the core; Python reads them here
    m.add(
        "SEED_THETA",
        PyTuple::new(m.py(), bearing_core::paper::models::SEED_THETA)?,
    )?;
    m.add(
        "CONSISTENT_THETA",
        PyTuple::new(m.py(), bearing_core::paper::models::CONSISTENT_THETA)?,
    )?;
    // formations this large step each run over the threads: a campaign sends their runs
    // one per task
    m.add(
        "PARALLEL_FOLLOWERS",
        bearing_core::engine::closed_loop::PARALLEL_FOLLOWERS,
    )?;
    exceptions::register(m)?;
    m.add(
        "_CORE_ERROR_VARIANTS",
        PyTuple::new(m.py(), error_samples::CORE_ERROR_VARIANTS)?,
    )?;
    m.add_function(wrap_pyfunction!(error_samples::raise_core_error, m)?)?;
    m.add_class::<formation::PyFormation>()?;
    m.add_class::<leader::PyLeaderSystem>()?;
    m.add_class::<models::PyModel>()?;
    m.add_class::<simulate::PyScenario>()?;
    m.add_function(wrap_pyfunction!(simulate::seed_example_data, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::step_count, m)?)?;
    m.add_function(wrap_pyfunction!(certify::envelope_at, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::canonical_problem, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::canonical_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(generators::generate_lattice_2d, m)?)?;
    m.add_function(wrap_pyfunction!(generators::generate_lattice_3d, m)?)?;
    m.add_function(wrap_pyfunction!(generators::generate_ring, m)?)?;
    m.add_function(wrap_pyfunction!(generators::generate_random_geometric, m)?)?;
    Ok(())
}
