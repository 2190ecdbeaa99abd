//! Sparse Cholesky factorisation `A = L L^T` of a symmetric positive definite matrix (faer's
//! supernodal/simplicial LLT with an AMD fill-reducing ordering), with solves that check
//! their residual.

use crate::error::{CoreError, Result};
use crate::sparse::CsrMatrix;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::LltError;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

/// A solve is accepted when `|b - A x| <= SOLVE_RTOL (|A|_1 |x| + |b|)`; a backward-stable
/// factorisation of a matrix that is not nearly singular lands many orders below this.
pub const SOLVE_RTOL: f64 = 1e-9;

/// Iterative refinement steps tried before a solve is declared inaccurate.
const REFINEMENT_STEPS: usize = 3;

/// The Cholesky factor of a sparse SPD matrix, kept with a copy of the matrix for residuals.
#[derive(Debug, Clone)]
pub struct SparseCholesky {
    matrix: CsrMatrix,
    factor: faer::sparse::linalg::solvers::Llt<usize, f64>,
    /// `|A|_1` (= `|A|_inf` for a symmetric matrix), the scale of the residual test.
    norm1: f64,
}

/// Why a factorisation was refused: not positive definite (with the pivot's column in the
/// permuted order), or a failure of the library.
#[derive(Debug, Clone, PartialEq)]
pub enum FactorError {
    /// A pivot was not positive: the matrix is not positive definite (or singular to
    /// rounding).
    NotPositiveDefinite,
    /// Anything else (index overflow, out of memory); the message says which.
    Other(String),
}

impl SparseCholesky {
    /// Factorises the symmetric matrix `a` (both triangles stored, only the lower read).
    pub fn new(a: &CsrMatrix) -> std::result::Result<Self, FactorError> {
        assert_eq!(a.nrows, a.ncols, "Cholesky of a non-square matrix");
        // A symmetric CSR matrix is its own CSC transpose: the arrays are used as they are.
        let symbolic =
            SymbolicSparseColMatRef::new_checked(a.nrows, a.ncols, &a.indptr, None, &a.indices);
        let mat = SparseColMatRef::new(symbolic, &a.values);
        let factor = match mat.sp_cholesky(Side::Lower) {
            Ok(f) => f,
            Err(LltError::Numeric(_)) => return Err(FactorError::NotPositiveDefinite),
            Err(LltError::Generic(e)) => return Err(FactorError::Other(format!("{e:?}"))),
        };
        let norm1 = (0..a.nrows)
            .map(|r| {
                (a.indptr[r]..a.indptr[r + 1])
                    .map(|k| a.values[k].abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
        Ok(SparseCholesky {
            matrix: a.clone(),
            factor,
            norm1,
        })
    }

    /// Number of rows.
    pub fn size(&self) -> usize {
        self.matrix.nrows
    }

    /// The factorised matrix.
    pub fn matrix(&self) -> &CsrMatrix {
        &self.matrix
    }

    /// `|A|_1`.
    pub fn norm1(&self) -> f64 {
        self.norm1
    }

    /// `x = A^{-1} x` with the factor only (no residual check): the inner step of
    /// shift-invert iterations, whose own convergence test covers the accuracy.
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let n = x.len();
        self.factor
            .solve_in_place(MatMut::from_column_major_slice_mut(x, n, 1));
    }

    /// `A^{-1} b`, refined until `|b - A x| <= SOLVE_RTOL (|A|_1 |x| + |b|)`; the relative
    /// residual otherwise, as a Numerical error naming `routine`.
    pub fn solve_checked(&self, b: &[f64], routine: &str) -> Result<Vec<f64>> {
        let n = b.len();
        let mut x = b.to_vec();
        self.solve_in_place(&mut x);
        let mut r = vec![0.0; n];
        let bnorm = norm(b);
        let mut rel = f64::INFINITY;
        for _ in 0..=REFINEMENT_STEPS {
            self.matrix.mul_vec(&x, &mut r);
            r.iter_mut().zip(b).for_each(|(ri, bi)| *ri = bi - *ri);
            let scale = self.norm1 * norm(&x) + bnorm;
            rel = if scale > 0.0 { norm(&r) / scale } else { 0.0 };
            if !rel.is_finite() {
                break;
            }
            if rel <= SOLVE_RTOL {
                return Ok(x);
            }
            self.solve_in_place(&mut r);
            x.iter_mut().zip(&r).for_each(|(xi, ci)| *xi += ci);
        }
        Err(CoreError::numerical(
            routine,
            format!(
                "sparse Cholesky solve: relative residual {rel:.3e} after {REFINEMENT_STEPS} \
                 refinement steps, above {SOLVE_RTOL:e}"
            ),
        ))
    }
}

/// Euclidean norm.
pub(crate) fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{random_spd, Rng};

    #[test]
    fn solve_matches_the_dense_cholesky() {
        let a = random_spd(300, 7);
        let mut rng = Rng::new(3);
        let b = rng.vec(300, 1.0);
        let x = SparseCholesky::new(&a)
            .unwrap()
            .solve_checked(&b, "test")
            .unwrap();
        let dense = a
            .to_dense()
            .cholesky()
            .unwrap()
            .solve(&nalgebra::DVector::from_vec(b.clone()));
        for (u, v) in x.iter().zip(dense.iter()) {
            assert!((u - v).abs() <= 1e-10 * (1.0 + v.abs()), "{u} {v}");
        }
    }

    #[test]
    fn refuses_a_singular_laplacian() {
        // A path graph's Laplacian has the constant vector in its kernel.
        let n = 50;
        let mut t = Vec::new();
        for i in 0..n - 1 {
            t.extend([
                (i, i, 1.0),
                (i + 1, i + 1, 1.0),
                (i, i + 1, -1.0),
                (i + 1, i, -1.0),
            ]);
        }
        let a = CsrMatrix::from_triplets(n, n, &t);
        match SparseCholesky::new(&a) {
            Err(FactorError::NotPositiveDefinite) => {}
            Ok(c) => {
                // Rounding may leave a tiny positive last pivot; the solve must then fail.
                let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
                assert!(c.solve_checked(&b, "test").is_err());
            }
            Err(e) => panic!("{e:?}"),
        }
    }
}
