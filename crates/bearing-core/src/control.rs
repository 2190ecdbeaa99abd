//! Controller gains: the observer gain `mu` and the adaptive law's `Lambda_s`, `Lambda_theta`.

use crate::error::{CoreError, Result};
use nalgebra::DMatrix;

/// Gains of the distributed control law: `Lambda_s` (`d x d`) and `Lambda_theta`
/// (`r_i x r_i`), symmetric positive definite, each either one shared by every follower (no
/// per-follower copies at 10^6 agents) or one per follower.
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
    let lmin = crate::spectral::symmetric_eigenvalues(field, m.clone())?.min();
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
        if k_s.is_empty() || k_theta.is_empty() {
            return Err(CoreError::invalid(
                "k_s",
                "no gains; expected one shared by every follower or one per follower",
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
    /// `Lambda_s` of follower `i` (a single gain is shared by every follower).
    pub fn k_s_of(&self, i: usize) -> &DMatrix<f64> {
        &self.k_s[if self.k_s.len() == 1 { 0 } else { i }]
    }
    /// `Lambda_theta` of follower `i` (a single gain is shared by every follower).
    pub fn k_theta_of(&self, i: usize) -> &DMatrix<f64> {
        &self.k_theta[if self.k_theta.len() == 1 { 0 } else { i }]
    }
    /// The `Lambda_s` as given: one shared, or one per follower.
    pub fn k_s(&self) -> &[DMatrix<f64>] {
        &self.k_s
    }
    /// The `Lambda_theta` as given: one shared, or one per follower.
    pub fn k_theta(&self) -> &[DMatrix<f64>] {
        &self.k_theta
    }
}
