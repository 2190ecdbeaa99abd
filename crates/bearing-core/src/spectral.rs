//! Symmetric eigenvalues and singular values with an explicit bound on the QR sweeps.
//!
//! nalgebra's `symmetric_eigenvalues()`, `symmetric_eigen()` and `svd()` pass no bound to
//! their QR iterations (a bound of 0 means "until converged"), so a pathological input could
//! keep a call busy for ever. Every call in the core goes through these instead, and
//! reaching the bound is a [`CoreError::Numerical`] that names the routine and the bound.

use crate::error::{CoreError, Result};
use nalgebra::{ComplexField, DMatrix, DVector, SymmetricEigen, SVD};

/// Bound on the QR sweeps of one decomposition of an `n x n` (or `n`-column) matrix: a few
/// sweeps per eigenvalue are typical, so this only stops a run that has stalled.
pub fn max_sweeps(n: usize) -> usize {
    100 * n.max(10)
}

fn not_converged(routine: &str, what: &str, rows: usize, cols: usize, bound: usize) -> CoreError {
    CoreError::numerical(
        routine,
        format!(
            "the {what} of a {rows} x {cols} matrix did not converge within {bound} QR sweeps \
             (the iteration bound); the matrix is badly scaled or not finite"
        ),
    )
}

/// Eigenvalues of the symmetric matrix `m` (its lower triangle is read), in no particular
/// order, computed within [`max_sweeps`] sweeps.
pub fn symmetric_eigenvalues(routine: &str, m: DMatrix<f64>) -> Result<DVector<f64>> {
    Ok(symmetric_eigen_bounded(routine, m, None)?.eigenvalues)
}

/// Eigenvalues and eigenvectors of the symmetric matrix `m` within `bound` QR sweeps
/// (default [`max_sweeps`]).
pub fn symmetric_eigen_bounded(
    routine: &str,
    m: DMatrix<f64>,
    bound: Option<usize>,
) -> Result<SymmetricEigen<f64, nalgebra::Dyn>> {
    let (rows, cols) = m.shape();
    // nalgebra reads 0 as "no bound"; the smallest real bound is 1.
    let bound = bound.unwrap_or_else(|| max_sweeps(rows)).max(1);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::numerical(
            routine,
            format!("the symmetric {rows} x {cols} matrix has a non-finite entry"),
        ));
    }
    SymmetricEigen::try_new(m, f64::EPSILON, bound)
        .ok_or_else(|| not_converged(routine, "symmetric eigen-decomposition", rows, cols, bound))
}

/// Singular values of `m` (real or complex) within `bound` QR sweeps (default
/// [`max_sweeps`] of the larger side).
pub fn singular_values<T>(
    routine: &str,
    m: DMatrix<T>,
    bound: Option<usize>,
) -> Result<DVector<f64>>
where
    T: ComplexField<RealField = f64>,
{
    let (rows, cols) = m.shape();
    let bound = bound.unwrap_or_else(|| max_sweeps(rows.max(cols))).max(1);
    if m.iter().any(|v| !v.clone().is_finite()) {
        return Err(CoreError::numerical(
            routine,
            format!("the {rows} x {cols} matrix has a non-finite entry"),
        ));
    }
    SVD::try_new(m, false, false, f64::EPSILON, bound)
        .map(|svd| svd.singular_values)
        .ok_or_else(|| not_converged(routine, "singular value decomposition", rows, cols, bound))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    #[test]
    fn agrees_with_the_unbounded_decompositions() {
        let m = DMatrix::from_fn(6, 6, |i, j| 1.0 / (1.0 + i as f64 + j as f64));
        let mut a = symmetric_eigenvalues("t", m.clone()).unwrap();
        let mut b = m.clone().symmetric_eigenvalues();
        a.as_mut_slice().sort_by(f64::total_cmp);
        b.as_mut_slice().sort_by(f64::total_cmp);
        assert!((a - b).amax() < 1e-14);
        let s = singular_values("t", m.clone(), None).unwrap();
        assert!((s - m.svd(false, false).singular_values).amax() < 1e-14);
    }

    #[test]
    fn hitting_the_bound_is_an_error_naming_routine_and_bound() {
        // One QR sweep cannot diagonalise a 6 x 6 Hilbert matrix to machine precision.
        let m = DMatrix::from_fn(6, 6, |i, j| 1.0 / (1.0 + i as f64 + j as f64));
        let err = symmetric_eigen_bounded("lambda_min(X)", m.clone(), Some(1)).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, CoreError::Numerical { .. }), "{err:?}");
        assert!(msg.starts_with("lambda_min(X):") && msg.contains("within 1 QR sweeps"));
        let c = m.map(|v| Complex::new(v, 0.5 * v));
        let err = singular_values("rank(Y)", c, Some(1)).unwrap_err();
        assert!(err.to_string().contains("within 1 QR sweeps"), "{err}");
    }

    #[test]
    fn refuses_non_finite_entries_instead_of_iterating() {
        let mut m = DMatrix::<f64>::identity(3, 3);
        m[(1, 1)] = f64::NAN;
        assert!(symmetric_eigenvalues("t", m.clone()).is_err());
        assert!(singular_values("t", m, None).is_err());
    }
}
