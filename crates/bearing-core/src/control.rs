//! Controller gains: the observer gain `mu` and the adaptive law's `Lambda_s`, `Lambda_theta`.

use crate::error::{CoreError, Result};
use nalgebra::DMatrix;

/// Gains of the distributed control law, one `Lambda_s` (`d x d`) and one `Lambda_theta`
/// (`r_i x r_i`) per follower, both symmetric positive definite.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    observer_gain: f64,
    k_s: Vec<DMatrix<f64>>,
    k_theta: Vec<DMatrix<f64>>,
}

/// Symmetric positive definite check with a message naming the field.
pub(crate) fn check_spd(field: &str, m: &DMatrix<f64>) -> Result<()> {
    if m.nrows() != m.ncols() || m.nrows() == 0 {
        return Err(CoreError::invalid(
            field,
            format!(
                "shape ({}, {}); expected a non-empty square matrix",
                m.nrows(),
                m.ncols()
            ),
        ));
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(CoreError::invalid(field, "entry is not finite"));
    }
    let asym = (m - m.transpose()).amax();
    if asym > 1e-12 * m.amax().max(1.0) {
        return Err(CoreError::invalid(
            field,
            format!("not symmetric (max |K - K^T| = {asym:.3e}); expected a symmetric positive definite gain"),
        ));
    }
    let lmin = m.clone().symmetric_eigenvalues().min();
    if lmin <= 0.0 {
        return Err(CoreError::invalid(
            field,
            format!("least eigenvalue {lmin:.6e}; expected a positive definite gain"),
        ));
    }
    Ok(())
}

impl Controller {
    /// Builds and checks the gains. `k_s[i]` and `k_theta[i]` belong to the `i`-th follower.
    pub fn new(
        observer_gain: f64,
        k_s: Vec<DMatrix<f64>>,
        k_theta: Vec<DMatrix<f64>>,
    ) -> Result<Self> {
        if !(observer_gain.is_finite() && observer_gain > 0.0) {
            return Err(CoreError::invalid(
                "observer_gain",
                format!("{observer_gain}; expected a finite positive number"),
            ));
        }
        if k_s.len() != k_theta.len() {
            return Err(CoreError::invalid(
                "k_theta",
                format!("{} gains for {} followers", k_theta.len(), k_s.len()),
            ));
        }
        for (i, k) in k_s.iter().enumerate() {
            check_spd(&format!("k_s[{i}]"), k)?;
        }
        for (i, k) in k_theta.iter().enumerate() {
            check_spd(&format!("k_theta[{i}]"), k)?;
        }
        Ok(Controller {
            observer_gain,
            k_s,
            k_theta,
        })
    }

    /// The observer gain `mu` (the paper's gamma of the observer).
    pub fn observer_gain(&self) -> f64 {
        self.observer_gain
    }
    /// `Lambda_s` of every follower.
    pub fn k_s(&self) -> &[DMatrix<f64>] {
        &self.k_s
    }
    /// `Lambda_theta` of every follower.
    pub fn k_theta(&self) -> &[DMatrix<f64>] {
        &self.k_theta
    }
}
