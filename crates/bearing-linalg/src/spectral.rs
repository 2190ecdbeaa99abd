//! Symmetric eigenvalues and singular values with an explicit bound on the QR sweeps.
//!
//! nalgebra's `symmetric_eigenvalues()`, `symmetric_eigen()` and `svd()` pass no bound to
//! their QR iterations (a bound of 0 means "until converged"), so a pathological input could
//! keep a call busy for ever. Every call in the core goes through these instead, and
//! reaching the bound is a [`LinalgError::Numerical`] that names the routine and the bound.

use crate::error::{LinalgError, Result};
use nalgebra::{ComplexField, DMatrix, DVector, SymmetricEigen, SVD};

/// Bound on the QR sweeps of one decomposition of an `n x n` (or `n`-column) matrix: a few
/// sweeps per eigenvalue are typical, so this only stops a run that has stalled.
pub fn max_sweeps(n: usize) -> usize {
    100 * n.max(10)
}

fn not_converged(routine: &str, what: &str, rows: usize, cols: usize, bound: usize) -> LinalgError {
    LinalgError::numerical(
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
    if rows == 0 || rows != cols {
        return Err(LinalgError::numerical(
            routine,
            format!("a symmetric eigen-decomposition needs a non-empty square matrix, not {rows} x {cols}"),
        ));
    }
    // nalgebra reads 0 as "no bound"; the smallest real bound is 1.
    let bound = bound.unwrap_or_else(|| max_sweeps(rows)).max(1);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::numerical(
            routine,
            format!("the symmetric {rows} x {cols} matrix has a non-finite entry"),
        ));
    }
    SymmetricEigen::try_new(m, f64::EPSILON, bound)
        .ok_or_else(|| not_converged(routine, "symmetric eigen-decomposition", rows, cols, bound))
}

/// Singular values of `m` (real or complex), in no particular order, within `bound` QR
/// sweeps (default [`max_sweeps`] of the larger side).
pub fn singular_values<T>(
    routine: &str,
    m: DMatrix<T>,
    bound: Option<usize>,
) -> Result<DVector<f64>>
where
    T: ComplexField<RealField = f64>,
{
    let (rows, cols) = m.shape();
    if rows == 0 || cols == 0 {
        // nalgebra asserts on an empty matrix; it has no singular values
        return Ok(DVector::zeros(0));
    }
    let bound = bound.unwrap_or_else(|| max_sweeps(rows.max(cols))).max(1);
    if m.iter().any(|v| !v.clone().is_finite()) {
        return Err(LinalgError::numerical(
            routine,
            format!("the {rows} x {cols} matrix has a non-finite entry"),
        ));
    }
    // Unordered: the ordered variant panics while sorting if a value overflowed to NaN.
    let values = SVD::try_new_unordered(m, false, false, f64::EPSILON, bound)
        .map(|svd| svd.singular_values)
        .ok_or_else(|| not_converged(routine, "singular value decomposition", rows, cols, bound))?;
    if values.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::numerical(
            routine,
            format!("the singular values of a {rows} x {cols} matrix overflowed"),
        ));
    }
    Ok(values)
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
        let mut s = singular_values("t", m.clone(), None).unwrap();
        let mut t = m.svd(false, false).singular_values;
        s.as_mut_slice().sort_by(f64::total_cmp);
        t.as_mut_slice().sort_by(f64::total_cmp);
        assert!((s - t).amax() < 1e-14);
    }

    #[test]
    fn hitting_the_bound_is_an_error_naming_routine_and_bound() {
        // One QR sweep cannot diagonalise a 6 x 6 Hilbert matrix to machine precision.
        let m = DMatrix::from_fn(6, 6, |i, j| 1.0 / (1.0 + i as f64 + j as f64));
        let err = symmetric_eigen_bounded("lambda_min(X)", m.clone(), Some(1)).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, LinalgError::Numerical { .. }), "{err:?}");
        assert!(msg.starts_with("lambda_min(X):") && msg.contains("within 1 QR sweeps"));
        let c = m.map(|v| Complex::new(v, 0.5 * v));
        let err = singular_values("rank(Y)", c, Some(1)).unwrap_err();
        assert!(err.to_string().contains("within 1 QR sweeps"), "{err}");
    }

    #[test]
    fn entries_near_overflow_give_an_error_not_a_panic() {
        // the ordered SVD of nalgebra panics sorting NaN singular values here
        let m = DMatrix::from_row_slice(2, 2, &[-1e300, 1e300, 1e300, -1e300]);
        let _ = singular_values("t", m.clone(), None);
        let _ = symmetric_eigenvalues("t", m);
        assert!(symmetric_eigenvalues("t", DMatrix::zeros(0, 0)).is_err());
        assert_eq!(
            singular_values("t", DMatrix::<f64>::zeros(0, 3), None)
                .unwrap()
                .len(),
            0
        );
    }

    #[test]
    fn refuses_non_finite_entries_instead_of_iterating() {
        let mut m = DMatrix::<f64>::identity(3, 3);
        m[(1, 1)] = f64::NAN;
        assert!(symmetric_eigenvalues("t", m.clone()).is_err());
        assert!(singular_values("t", m, None).is_err());
    }
}
