//! Extreme eigenvalues of large sparse symmetric matrices by Lanczos with full
//! reorthogonalisation and explicit restarts: `lambda_max` on the matrix itself,
//! `lambda_min` of an SPD matrix on the shift-inverted operator `A^{-1}` through its sparse
//! Cholesky factor.

use crate::cholesky::{norm, FactorError, SparseCholesky};
use crate::error::{CoreError, Result};
use crate::sparse::CsrMatrix;
use crate::testing::Rng;
use nalgebra::DMatrix;

/// Stopping rule and memory of a Lanczos run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LanczosOptions {
    /// Bound on the products with the operator, over all restarts.
    pub max_iter: usize,
    /// Converged when the Ritz residual `|op y - theta y| <= tol |theta|`; for a symmetric
    /// operator some eigenvalue then lies within `tol |theta|` of `theta` (and within
    /// `tol^2 theta^2 / gap` once the Ritz value is isolated).
    pub tol: f64,
    /// Krylov vectors kept before a restart (memory `basis * n` values): bounded so that a
    /// formation of 10^6 agents does not need gigabytes of basis.
    pub basis: usize,
    /// Seed of the starting vector.
    pub seed: u64,
}

impl Default for LanczosOptions {
    fn default() -> Self {
        LanczosOptions {
            max_iter: 3000,
            tol: 1e-10,
            basis: 48,
            seed: 0x1a2c_3e5f,
        }
    }
}

/// Krylov vectors that fit in `bytes` for vectors of length `n`, between 8 and the default.
pub fn basis_within(bytes: usize, n: usize) -> usize {
    (bytes / (8 * n.max(1))).clamp(8, LanczosOptions::default().basis)
}

/// An extreme eigenpair with the evidence of its accuracy.
#[derive(Debug, Clone, PartialEq)]
pub struct EigenPair {
    /// The eigenvalue of the matrix (not of the operator Lanczos ran on).
    pub value: f64,
    /// Unit eigenvector.
    pub vector: Vec<f64>,
    /// `|A y - value y| / |value|` for the returned pair, computed with one product.
    pub residual: f64,
    /// Operator products used.
    pub iterations: usize,
}

/// The largest eigenpair `(theta, y, relative Ritz residual, products)` of the symmetric
/// operator `apply` on `R^n`.
fn lanczos_largest(
    n: usize,
    apply: &mut dyn FnMut(&[f64], &mut [f64]),
    opts: &LanczosOptions,
    solver: &str,
) -> Result<(f64, Vec<f64>, f64, usize)> {
    let m = opts.basis.clamp(2, n.max(2));
    let mut rng = Rng::new(opts.seed);
    let mut v: Vec<f64> = rng.vec(n, 1.0);
    let nv = norm(&v);
    v.iter_mut().for_each(|x| *x /= nv);
    let mut products = 0usize;
    let mut last_rel = f64::INFINITY;
    let mut w = vec![0.0; n];
    loop {
        let mut basis: Vec<Vec<f64>> = vec![v.clone()];
        let mut alpha: Vec<f64> = Vec::with_capacity(m);
        let mut beta: Vec<f64> = Vec::with_capacity(m);
        let mut ritz = (0.0, Vec::new());
        for j in 0..m {
            apply(&basis[j], &mut w);
            products += 1;
            let a: f64 = dot(&w, &basis[j]);
            alpha.push(a);
            // Full reorthogonalisation, twice ("twice is enough"): without it converged Ritz
            // values reappear as spurious copies and the residual estimate is meaningless.
            for _ in 0..2 {
                for q in &basis {
                    let c = dot(&w, q);
                    w.iter_mut().zip(q).for_each(|(wi, qi)| *wi -= c * qi);
                }
            }
            let b = norm(&w);
            let (theta, s) = largest_of_tridiagonal(&alpha, &beta);
            let rel = b * s[j].abs() / theta.abs().max(f64::MIN_POSITIVE);
            last_rel = rel;
            ritz = (theta, s);
            // An invariant subspace (b = 0) makes the Ritz pair exact.
            let exhausted = b <= 1e-14 * theta.abs() || basis.len() == n;
            if rel <= opts.tol || exhausted {
                let y = combine(&basis, &ritz.1);
                return Ok((theta, y, rel, products));
            }
            if products >= opts.max_iter {
                return Err(CoreError::numerical(
                    solver,
                    format!(
                        "Lanczos did not converge within its bound of {} operator products \
                         (tolerance {:e}); relative Ritz residual {rel:.3e}",
                        opts.max_iter, opts.tol
                    ),
                ));
            }
            if j + 1 < m {
                beta.push(b);
                basis.push(w.iter().map(|x| x / b).collect());
            }
        }
        // Explicit restart from the current Ritz vector: memory stays at `basis` vectors.
        v = combine(&basis, &ritz.1);
        let nv = norm(&v);
        if !(nv.is_finite() && nv > 0.0) {
            return Err(CoreError::numerical(
                solver,
                format!(
                    "Lanczos broke down (Ritz vector of norm {nv}); last residual {last_rel:.3e}"
                ),
            ));
        }
        v.iter_mut().for_each(|x| *x /= nv);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn combine(basis: &[Vec<f64>], coeffs: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; basis[0].len()];
    for (q, &c) in basis.iter().zip(coeffs) {
        y.iter_mut().zip(q).for_each(|(yi, qi)| *yi += c * qi);
    }
    y
}

/// Largest eigenvalue of the tridiagonal matrix with diagonal `alpha` and off-diagonal
/// `beta` (one shorter), with its unit eigenvector.
fn largest_of_tridiagonal(alpha: &[f64], beta: &[f64]) -> (f64, Vec<f64>) {
    let k = alpha.len();
    let t = DMatrix::from_fn(k, k, |r, c| {
        if r == c {
            alpha[r]
        } else if r + 1 == c {
            beta[r]
        } else if c + 1 == r {
            beta[c]
        } else {
            0.0
        }
    });
    let eig = t.symmetric_eigen();
    let (i, &theta) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("non-empty tridiagonal");
    (theta, eig.eigenvectors.column(i).iter().copied().collect())
}

fn true_residual(a: &CsrMatrix, value: f64, y: &[f64]) -> f64 {
    let mut ay = vec![0.0; y.len()];
    a.mul_vec(y, &mut ay);
    let r: f64 = ay
        .iter()
        .zip(y)
        .map(|(p, q)| (p - value * q).powi(2))
        .sum::<f64>()
        .sqrt();
    r / value.abs().max(f64::MIN_POSITIVE)
}

/// `lambda_max` of a symmetric sparse matrix by plain Lanczos.
pub fn lambda_max(a: &CsrMatrix, opts: &LanczosOptions, solver: &str) -> Result<EigenPair> {
    let mut apply = |x: &[f64], y: &mut [f64]| a.mul_vec(x, y);
    let (theta, vector, _, iterations) = lanczos_largest(a.nrows, &mut apply, opts, solver)?;
    Ok(EigenPair {
        value: theta,
        residual: true_residual(a, theta, &vector),
        vector,
        iterations,
    })
}

/// `lambda_min` of an SPD matrix from its Cholesky factor: Lanczos on `A^{-1}`, whose
/// largest eigenvalue `1 / lambda_min` is well separated even when the small eigenvalues of
/// `A` cluster (as they do for large formations).
pub fn lambda_min_factored(
    a: &CsrMatrix,
    chol: &SparseCholesky,
    opts: &LanczosOptions,
    solver: &str,
) -> Result<EigenPair> {
    let mut apply = |x: &[f64], y: &mut [f64]| {
        y.copy_from_slice(x);
        chol.solve_in_place(y);
    };
    let (theta, vector, _, iterations) = lanczos_largest(chol.size(), &mut apply, opts, solver)?;
    let value = 1.0 / theta;
    Ok(EigenPair {
        value,
        residual: true_residual(a, value, &vector),
        vector,
        iterations,
    })
}

/// `lambda_min` of a symmetric positive semidefinite sparse matrix (factorised in blocks of
/// `block` rows, see [`SparseCholesky::new`]): shift-invert Lanczos on
/// `A` itself when it factorises, otherwise on `A + sigma I` with `sigma = 1e-8 |A|_1` (a
/// singular matrix: the result is then `lambda_min(A + sigma I) - sigma`, zero to within
/// `sigma` times the Lanczos tolerance, and its vector spans the kernel's leading direction).
pub fn lambda_min_psd(
    a: &CsrMatrix,
    block: usize,
    opts: &LanczosOptions,
    solver: &str,
) -> Result<EigenPair> {
    match SparseCholesky::new(a, block) {
        Ok(chol) => lambda_min_factored(a, &chol, opts, solver),
        Err(FactorError::NotPositiveDefinite) => {
            let norm1 = (0..a.nrows)
                .map(|r| {
                    (a.indptr[r]..a.indptr[r + 1])
                        .map(|k| a.values[k].abs())
                        .sum::<f64>()
                })
                .fold(0.0, f64::max);
            let sigma = 1e-8 * norm1.max(f64::MIN_POSITIVE);
            let shifted = shift(a, sigma);
            let chol = SparseCholesky::new(&shifted, block).map_err(|e| {
                CoreError::numerical(
                    solver,
                    format!(
                        "the matrix is not positive semidefinite: even A + {sigma:.3e} I does \
                         not factorise ({e:?})"
                    ),
                )
            })?;
            let mut pair = lambda_min_factored(&shifted, &chol, opts, solver)?;
            pair.value -= sigma;
            pair.residual = true_residual(a, pair.value, &pair.vector);
            Ok(pair)
        }
        Err(FactorError::Other(m)) => Err(CoreError::numerical(solver, m)),
    }
}

/// `A + sigma I`.
pub fn shift(a: &CsrMatrix, sigma: f64) -> CsrMatrix {
    let mut t: Vec<(usize, usize, f64)> = Vec::with_capacity(a.nnz() + a.nrows);
    for r in 0..a.nrows {
        for k in a.indptr[r]..a.indptr[r + 1] {
            t.push((r, a.indices[k], a.values[k]));
        }
        t.push((r, r, sigma));
    }
    CsrMatrix::from_triplets(a.nrows, a.ncols, &t)
}

#[cfg(test)]
#[path = "eigen/tests.rs"]
mod tests;
