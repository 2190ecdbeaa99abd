//! Test support: every `CoreError` variant, built from field values the caller states and
//! raised through the same boundary as real core work (`tests/test_error_mapping.py`).

use crate::errors::run;
use bearing_core::{CoreError, Trajectory};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The `CoreError` variants [`raise_core_error`] builds, by name.
pub const CORE_ERROR_VARIANTS: [&str; 8] = [
    "InvalidInput",
    "AssumptionViolated",
    "Riccati",
    "Diverged",
    "Interrupted",
    "OutOfMemory",
    "Cancelled",
    "Numerical",
];

/// Raises the Python exception the core error `variant` maps to, built from the keyword
/// arguments named as the variant's fields (`partial` is given as `partial_t`, the sample
/// times of a trajectory of 2 agents in the plane: 1 leader, 1 follower with 1 parameter,
/// a leader system of dimension 1). Test support, not API.
#[pyfunction]
#[pyo3(name = "_raise_core_error", signature = (variant, **fields))]
pub fn raise_core_error(
    py: Python<'_>,
    variant: &str,
    fields: Option<&Bound<'_, PyDict>>,
) -> PyResult<()> {
    let empty = PyDict::new(py);
    let fields = Fields(fields.unwrap_or(&empty));
    let err = match variant {
        "InvalidInput" => CoreError::InvalidInput {
            field: fields.get("field")?,
            message: fields.get("message")?,
        },
        "AssumptionViolated" => CoreError::AssumptionViolated {
            assumption: fields.get("assumption")?,
            message: fields.get("message")?,
        },
        "Riccati" => CoreError::Riccati {
            message: fields.get("message")?,
        },
        "Diverged" => CoreError::Diverged {
            time: fields.get("time")?,
            follower: fields.get("follower")?,
            suggested_dt: fields.get("suggested_dt")?,
            partial: Box::new(tiny_trajectory(fields.get("partial_t")?)),
        },
        "Interrupted" => CoreError::Interrupted {
            time: fields.get("time")?,
            partial: Box::new(tiny_trajectory(fields.get("partial_t")?)),
        },
        "OutOfMemory" => CoreError::OutOfMemory {
            field: fields.get("field")?,
            bytes: fields.get("bytes")?,
            available: fields.get("available")?,
        },
        "Cancelled" => CoreError::Cancelled {
            routine: fields.get("routine")?,
        },
        "Numerical" => CoreError::Numerical {
            routine: fields.get("routine")?,
            message: fields.get("message")?,
        },
        other => {
            let expected = CORE_ERROR_VARIANTS.join(", ");
            return Err(PyValueError::new_err(format!(
                "variant: unknown CoreError variant {other:?}; expected one of {expected}"
            )));
        }
    };
    run(py, move || Err(err))
}

/// The keyword arguments of [`raise_core_error`].
struct Fields<'a, 'py>(&'a Bound<'py, PyDict>);

impl<'py> Fields<'_, 'py> {
    /// The argument `name`, which the variant needs.
    fn get<T: pyo3::conversion::FromPyObjectOwned<'py>>(&self, name: &str) -> PyResult<T> {
        match self.0.get_item(name)? {
            Some(value) => value.extract().map_err(Into::into),
            None => Err(PyValueError::new_err(format!(
                "{name}: missing; the variant needs it"
            ))),
        }
    }
}

/// A trajectory with samples at `t` of 2 agents in the plane (1 leader, 1 follower with 1
/// parameter) and a leader system of dimension 1, every recorded value 0.
fn tiny_trajectory(t: Vec<f64>) -> Trajectory {
    let (n, dim, n_followers, w, r) = (2, 2, 1, 1, 1);
    let k = t.len();
    Trajectory {
        n,
        dim,
        n_followers,
        w,
        n_params: vec![r],
        t,
        q: vec![0.0; k * n * dim],
        qdot: vec![0.0; k * n * dim],
        target: vec![0.0; k * n * dim],
        eta: vec![0.0; k * w],
        eta_hat: vec![0.0; k * n_followers * w],
        s: vec![0.0; k * n_followers * dim],
        tau: vec![0.0; k * n_followers * dim],
        theta_hat: vec![0.0; k * r],
        position_error: vec![0.0; k * n_followers],
        min_distance: vec![0.0; k],
        v1: vec![0.0; k],
        v2: vec![0.0; k],
    }
}
