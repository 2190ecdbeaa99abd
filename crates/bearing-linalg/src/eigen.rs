//! Extreme eigenvalues of large sparse symmetric matrices by Lanczos with full
//! reorthogonalisation and explicit restarts: `lambda_max` on the matrix itself,
//! `lambda_min` of an SPD matrix on the shift-inverted operator `A^{-1}` through its sparse
//! Cholesky factor.

use crate::cholesky::{norm, FactorError, SparseCholesky};
use crate::error::{LinalgError, Result};
use crate::rng::Rng;
use crate::sparse::CsrMatrix;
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
///
/// Thick restart (Wu and Simon): when the basis is full, the upper half of its Ritz vectors
/// is kept, with the residual direction, instead of the leading Ritz vector alone. A
/// restart from one vector cannot separate two eigenvalues closer than its residual
/// tolerance (a braced lattice's `L_ff` has its two largest eigenvalues 3e-7 apart,
/// relative, at 30 x 30 agents), so the residual stalled there; keeping the cluster in the
/// basis resolves it. After a restart the projected matrix is an arrowhead: the kept Ritz
/// values on the diagonal, coupled to the first new vector by `beta s_m`, then tridiagonal.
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
    let mut w = vec![0.0; n];
    let mut basis: Vec<Vec<f64>> = vec![v];
    // the kept Ritz values and their coupling to the first vector after them
    let mut kept: Vec<f64> = Vec::new();
    let mut arrow: Vec<f64> = Vec::new();
    loop {
        let mut alpha: Vec<f64> = Vec::with_capacity(m);
        let mut beta: Vec<f64> = Vec::with_capacity(m);
        let (mut theta, mut s);
        loop {
            let j = basis.len() - 1;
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
            (theta, s) = largest_of_projected(&kept, &arrow, &alpha, &beta);
            let rel = b * s[j].abs() / theta.abs().max(f64::MIN_POSITIVE);
            // An invariant subspace (b = 0) makes the Ritz pair exact.
            let exhausted = b <= 1e-14 * theta.abs() || basis.len() == n;
            if rel <= opts.tol || exhausted {
                let y = combine(&basis, &s);
                return Ok((theta, y, rel, products));
            }
            if products >= opts.max_iter {
                return Err(LinalgError::numerical(
                    solver,
                    format!(
                        "Lanczos did not converge within its bound of {} operator products \
                         (tolerance {:e}); relative Ritz residual {rel:.3e}",
                        opts.max_iter, opts.tol
                    ),
                ));
            }
            if basis.len() == m {
                // restart: keep the upper half of the Ritz vectors and the residual direction
                let keep = (m / 2).max(1);
                let (values, vectors) = ritz_pairs(&kept, &arrow, &alpha, &beta);
                let mut order: Vec<usize> = (0..values.len()).collect();
                order.sort_by(|&x, &y| values[y].total_cmp(&values[x]));
                let order = &order[..keep];
                let coeffs = DMatrix::from_fn(m, keep, |r, c| vectors[(r, order[c])]);
                rotate_in_place(&mut basis, &coeffs);
                kept = order.iter().map(|&c| values[c]).collect();
                arrow = order.iter().map(|&c| b * vectors[(m - 1, c)]).collect();
                basis.push(w.iter().map(|x| x / b).collect());
                if basis.iter().any(|q| q.iter().any(|x| !x.is_finite())) {
                    return Err(LinalgError::numerical(
                        solver,
                        format!("Lanczos broke down at its restart; last residual {rel:.3e}"),
                    ));
                }
                break;
            }
            beta.push(b);
            basis.push(w.iter().map(|x| x / b).collect());
        }
    }
}

/// The projected matrix after a thick restart: `diag(kept)` bordered by `arrow`, then the
/// tridiagonal `alpha`, `beta` (plain tridiagonal when nothing was kept).
fn projected(kept: &[f64], arrow: &[f64], alpha: &[f64], beta: &[f64]) -> DMatrix<f64> {
    let k = kept.len();
    let size = k + alpha.len();
    let mut t = DMatrix::zeros(size, size);
    for (i, &v) in kept.iter().enumerate() {
        t[(i, i)] = v;
        if size > k {
            t[(i, k)] = arrow[i];
            t[(k, i)] = arrow[i];
        }
    }
    for (r, &a) in alpha.iter().enumerate() {
        t[(k + r, k + r)] = a;
    }
    for (r, &b) in beta.iter().enumerate() {
        t[(k + r, k + r + 1)] = b;
        t[(k + r + 1, k + r)] = b;
    }
    t
}

fn ritz_pairs(
    kept: &[f64],
    arrow: &[f64],
    alpha: &[f64],
    beta: &[f64],
) -> (Vec<f64>, DMatrix<f64>) {
    let eig = projected(kept, arrow, alpha, beta).symmetric_eigen();
    (eig.eigenvalues.iter().copied().collect(), eig.eigenvectors)
}

/// Largest eigenvalue of the projected matrix, with its unit eigenvector.
fn largest_of_projected(
    kept: &[f64],
    arrow: &[f64],
    alpha: &[f64],
    beta: &[f64],
) -> (f64, Vec<f64>) {
    let (values, vectors) = ritz_pairs(kept, arrow, alpha, beta);
    let (i, &theta) = values
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("non-empty projected matrix");
    (theta, vectors.column(i).iter().copied().collect())
}

/// `basis := basis * coeffs` (an `m x k` matrix), row by row so that no second basis is held.
fn rotate_in_place(basis: &mut Vec<Vec<f64>>, coeffs: &DMatrix<f64>) {
    let (m, k) = coeffs.shape();
    let n = basis[0].len();
    let mut row = vec![0.0; m];
    for r in 0..n {
        for (j, q) in basis.iter().enumerate() {
            row[j] = q[r];
        }
        for c in 0..k {
            basis[c][r] = (0..m).map(|j| row[j] * coeffs[(j, c)]).sum();
        }
    }
    basis.truncate(k);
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
                LinalgError::numerical(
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
        Err(FactorError::Other(m)) => Err(LinalgError::numerical(solver, m)),
    }
}

/// Relative distances below an estimate of `lambda_min` tried, in order, as shifts
/// `sigma = estimate (1 - delta)` for the Cholesky proof of [`proven_lower_bound`].
const PROOF_MARGINS: [f64; 6] = [1e-9, 1e-7, 1e-5, 1e-3, 1e-1, 0.5];

/// A lower bound on `lambda_min(A)` proven by a Cholesky factorisation of `A - sigma I`,
/// beside the estimate it started from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowerBound {
    /// The eigen-solver's estimate: a Rayleigh quotient, so it approaches `lambda_min` from
    /// above.
    pub estimate: f64,
    /// `lambda_min(A) >= bound`: the shift whose factorisation completed less the rounding
    /// allowance; 0 (what `A` being positive semidefinite gives) when no shift could be
    /// proven or none was tried.
    pub bound: f64,
    /// The shift `sigma` whose factorisation completed (NaN when none).
    pub shift: f64,
    /// The rounding allowance subtracted from `sigma`.
    pub rounding: f64,
    /// Factorisations tried.
    pub attempts: usize,
}

impl LowerBound {
    /// No proof: the bound is the 0 that positive semidefiniteness gives.
    pub fn unproven(estimate: f64) -> Self {
        LowerBound {
            estimate,
            bound: 0.0,
            shift: f64::NAN,
            rounding: f64::NAN,
            attempts: 0,
        }
    }

    /// Whether a factorisation proved the bound (rather than the bound being 0).
    pub fn proven(&self) -> bool {
        self.shift.is_finite()
    }
}

/// The rounding allowance of a Cholesky factorisation of `A - sigma I` that completed in
/// floating point, so that `lambda_min(A) >= sigma - allowance` holds for the matrix `A`
/// as stored and for the exactly assembled one.
///
/// - The factorisation (inner products of at most `k` terms, `k` the most entries of a row
///   of the factor) gives `L L^T = H + dH` with `|dH| <= g |L| |L|^T`, `g = gamma_(k+1)`
///   (Higham, Theorem 10.3); then `x^T H x >= -g | |L|^T x |^2 >= -g |L|_F^2` and
///   `|L|_F^2 = tr(H + dH) <= tr(H) / (1 - g)`: `lambda_min(H) >= -g tr(H) / (1 - g)`.
/// - Forming `h_ii = a_ii - sigma` rounds each diagonal entry by at most `u max_i a_ii`.
/// - Assembling `A` from the bearings (`I - g g^T` summed over at most `row` entries) is
///   accurate to `(row + 4) u |A|_1`.
fn rounding_allowance(k: usize, trace: f64, max_diag: f64, row: usize, norm1: f64) -> f64 {
    let u = f64::EPSILON / 2.0;
    let m = (k + 1) as f64 * u;
    let gamma = m / (1.0 - m);
    gamma / (1.0 - gamma) * trace + u * max_diag + (row + 4) as f64 * u * norm1
}

/// Turns `estimate` of `lambda_min(A)` (symmetric positive semidefinite `a`, blocks of
/// `block` rows for the ordering) into a proven lower bound: the first shift
/// `sigma = estimate (1 - delta)` of [`PROOF_MARGINS`] for which the sparse Cholesky
/// factorisation of `A - sigma I` completes proves `A - sigma I` positive definite, up to the
/// factorisation's rounding, which [`rounding_allowance`] bounds and the bound subtracts.
/// A failed factorisation only moves to the next margin; with none left the bound is 0.
pub fn proven_lower_bound(a: &CsrMatrix, block: usize, estimate: f64) -> Result<LowerBound> {
    let mut out = LowerBound::unproven(estimate);
    if !(estimate.is_finite() && estimate > 0.0) {
        return Ok(out);
    }
    let (trace, max_diag, row, norm1) = diagonal_summary(a);
    for delta in PROOF_MARGINS {
        let sigma = estimate * (1.0 - delta);
        out.attempts += 1;
        match SparseCholesky::new(&shift(a, -sigma), block) {
            Ok(chol) => {
                let k = chol.max_row_entries();
                drop(chol);
                let rounding = rounding_allowance(k, trace, max_diag, row, norm1);
                out.shift = sigma;
                out.rounding = rounding;
                out.bound = (sigma - rounding).max(0.0);
                return Ok(out);
            }
            Err(FactorError::NotPositiveDefinite) => continue,
            Err(FactorError::Other(m)) => {
                return Err(LinalgError::numerical("proof of lambda_min (Cholesky)", m))
            }
        }
    }
    Ok(out)
}

/// [`proven_lower_bound`] for a dense symmetric matrix (the lower triangle is read): dense
/// Cholesky, whose inner products have at most `n` terms.
pub fn proven_lower_bound_dense(a: &DMatrix<f64>, estimate: f64) -> LowerBound {
    let mut out = LowerBound::unproven(estimate);
    let n = a.nrows();
    if !(estimate.is_finite() && estimate > 0.0) || n == 0 {
        return out;
    }
    let trace: f64 = a.diagonal().iter().map(|v| v.max(0.0)).sum();
    let max_diag = a.diagonal().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let row = (0..n)
        .map(|r| a.row(r).iter().filter(|v| **v != 0.0).count())
        .max()
        .unwrap_or(0);
    let norm1 = (0..n)
        .map(|r| a.row(r).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    for delta in PROOF_MARGINS {
        let sigma = estimate * (1.0 - delta);
        out.attempts += 1;
        let h = a - DMatrix::identity(n, n) * sigma;
        if nalgebra::Cholesky::new(h).is_some() {
            let rounding = rounding_allowance(n, trace, max_diag, row, norm1);
            out.shift = sigma;
            out.rounding = rounding;
            out.bound = (sigma - rounding).max(0.0);
            return out;
        }
    }
    out
}

/// `(trace of the nonnegative diagonal, largest |a_ii|, most entries of a row, |A|_1)`.
fn diagonal_summary(a: &CsrMatrix) -> (f64, f64, usize, f64) {
    let (mut trace, mut max_diag, mut row, mut norm1) = (0.0f64, 0.0f64, 0usize, 0.0f64);
    for r in 0..a.nrows {
        let range = a.indptr[r]..a.indptr[r + 1];
        row = row.max(range.len());
        let mut sum = 0.0;
        for k in range {
            sum += a.values[k].abs();
            if a.indices[k] == r {
                trace += a.values[k].max(0.0);
                max_diag = max_diag.max(a.values[k].abs());
            }
        }
        norm1 = norm1.max(sum);
    }
    (trace, max_diag, row, norm1)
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
