//! Sparse Cholesky factorisation `A = L L^T` of a symmetric positive definite matrix (faer's
//! supernodal/simplicial LLT with an AMD fill-reducing ordering), with solves that check
//! their residual.

use crate::error::{LinalgError, Result};
use crate::sparse::CsrMatrix;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::perm::PermRef;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Side};
use nalgebra::DMatrix;

/// A solve is accepted when `|b - A x| <= SOLVE_RTOL (|A|_1 |x| + |b|)`; a backward-stable
/// factorisation of a matrix that is not nearly singular lands many orders below this.
pub const SOLVE_RTOL: f64 = 1e-9;

/// Iterative refinement steps tried before a solve is declared inaccurate.
const REFINEMENT_STEPS: usize = 3;

/// The Cholesky factor `P A P^T = L L^T` of a sparse SPD matrix. Indices are `u32` (half the
/// memory of `usize` in the factor's structure) and the matrix itself is not kept: solves
/// that check their residual take it as an argument.
#[derive(Debug)]
pub struct SparseCholesky {
    symbolic: SymbolicCholesky<u32>,
    values: Vec<f64>,
    /// `|A|_1` (= `|A|_inf` for a symmetric matrix), the scale of the residual test.
    norm1: f64,
}

/// Why a factorisation was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum FactorError {
    /// A pivot was not positive: the matrix is not positive definite (or singular to
    /// rounding).
    NotPositiveDefinite,
    /// Anything else (index overflow, out of memory); the message says which.
    Other(String),
}

fn other(e: impl std::fmt::Debug) -> FactorError {
    FactorError::Other(format!("{e:?}"))
}

fn to_u32(v: usize) -> std::result::Result<u32, FactorError> {
    u32::try_from(v).map_err(|_| FactorError::Other(format!("index {v} exceeds u32")))
}

/// The lower triangle of the symmetric CSR matrix `a` as CSC arrays: CSR row `j` of a
/// symmetric matrix is its column `j`, whose entries at rows `>= j` are the lower part.
/// Column pointers, row indices and values of a CSC matrix.
type CscArrays = (Vec<u32>, Vec<u32>, Vec<f64>);

fn lower_csc(a: &CsrMatrix) -> std::result::Result<CscArrays, FactorError> {
    let mut col_ptr = Vec::with_capacity(a.nrows + 1);
    let lower = (0..a.nrows)
        .map(|j| {
            (a.indptr[j]..a.indptr[j + 1])
                .filter(|&k| a.indices[k] >= j)
                .count()
        })
        .sum();
    let mut row_idx = Vec::with_capacity(lower);
    let mut values = Vec::with_capacity(lower);
    col_ptr.push(0);
    for j in 0..a.nrows {
        for k in a.indptr[j]..a.indptr[j + 1] {
            if a.indices[k] >= j {
                row_idx.push(to_u32(a.indices[k])?);
                values.push(a.values[k]);
            }
        }
        col_ptr.push(to_u32(row_idx.len())?);
    }
    Ok((col_ptr, row_idx, values))
}

/// A column index of a CSR pattern (`usize` in [`CsrMatrix`], `u32` in the multigrid's).
pub trait ColumnIndex: Copy + Sync {
    /// The index as `usize`.
    fn index(self) -> usize;
}

impl ColumnIndex for usize {
    #[inline]
    fn index(self) -> usize {
        self
    }
}

impl ColumnIndex for u32 {
    #[inline]
    fn index(self) -> usize {
        self as usize
    }
}

/// The graph of the `block x block` blocks of the square CSR pattern `(indptr, indices)`, as
/// CSC arrays (both triangles and the diagonal; symmetric for a symmetric pattern).
fn block_graph<C: ColumnIndex>(
    nrows: usize,
    indptr: &[usize],
    indices: &[C],
    block: usize,
) -> std::result::Result<(Vec<u32>, Vec<u32>), FactorError> {
    let nb = nrows / block;
    let mut col_ptr = Vec::with_capacity(nb + 1);
    col_ptr.push(0u32);
    let mut row_idx: Vec<u32> = Vec::with_capacity(indices.len() / (block * block) + nb);
    let mut seen = vec![usize::MAX; nb];
    for bj in 0..nb {
        let start = row_idx.len();
        for p in 0..block {
            let r = bj * block + p;
            for &c in &indices[indptr[r]..indptr[r + 1]] {
                let bi = c.index() / block;
                if seen[bi] != bj {
                    seen[bi] = bj;
                    row_idx.push(to_u32(bi)?);
                }
            }
        }
        row_idx[start..].sort_unstable();
        col_ptr.push(to_u32(row_idx.len())?);
    }
    Ok((col_ptr, row_idx))
}

/// AMD on the graph `(col_ptr, row_idx)` of `nb` vertices: `(forward, inverse)`.
fn amd_order(
    nb: usize,
    col_ptr: &[u32],
    row_idx: &[u32],
) -> std::result::Result<(Vec<u32>, Vec<u32>), FactorError> {
    let pattern = SymbolicSparseColMatRef::new_checked(nb, nb, col_ptr, None, row_idx);
    let mut fwd = vec![0u32; nb];
    let mut inv = vec![0u32; nb];
    let mut mem =
        MemBuffer::try_new(amd::order_scratch::<u32>(nb, row_idx.len())).map_err(other)?;
    amd::order(
        &mut fwd,
        &mut inv,
        pattern,
        Default::default(),
        MemStack::new(&mut mem),
    )
    .map_err(other)?;
    Ok((fwd, inv))
}

/// A fill-reducing ordering of the `block x block` block structure: AMD on the graph of the
/// blocks (`n / block` vertices instead of `n`, for formations one block per agent), each
/// block kept contiguous. Returns `(forward, inverse)` with `forward[new] = old`.
fn block_amd(
    a: &CsrMatrix,
    block: usize,
) -> std::result::Result<(Vec<u32>, Vec<u32>), FactorError> {
    let nb = a.nrows / block;
    let (col_ptr, row_idx) = block_graph(a.nrows, &a.indptr, &a.indices, block)?;
    let (fwd, _) = amd_order(nb, &col_ptr, &row_idx)?;
    let b = block as u32;
    let fwd_dof: Vec<u32> = fwd
        .iter()
        .flat_map(|&o| (0..b).map(move |p| o * b + p))
        .collect();
    let mut inv_dof = vec![0u32; a.nrows];
    for (new, &old) in fwd_dof.iter().enumerate() {
        inv_dof[old as usize] = new as u32;
    }
    Ok((fwd_dof, inv_dof))
}

/// faer's symbolic Cholesky of the lower-triangle pattern (`n` columns) in the given
/// ordering (`fwd`, `inv`).
fn symbolic_factor(
    n: usize,
    col_ptr: &[u32],
    row_idx: &[u32],
    (fwd, inv): (&[u32], &[u32]),
) -> std::result::Result<SymbolicCholesky<u32>, FactorError> {
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    let perm = PermRef::new_checked(fwd, inv, n);
    factorize_symbolic_cholesky(
        pattern,
        Side::Lower,
        SymmetricOrdering::Custom(perm),
        Default::default(),
    )
    .map_err(other)
}

/// The number of entries the Cholesky factor of [`SparseCholesky::new`] would store for a
/// symmetric matrix of the CSR pattern `(indptr, indices)` (`nrows` square), without any
/// numeric work: the same block AMD ordering, then faer's symbolic factorisation of the block
/// graph, each block entry counted as `block^2` values. The factor's supernodes hold whole
/// blocks, so this is close to [`SparseCholesky::factor_entries`], and above it: the block
/// graph's supernodes are relaxed more, so the prediction errs high, the safe side for a
/// memory budget. The factor's memory is 8 bytes an entry.
pub fn predicted_factor_entries<C: ColumnIndex>(
    nrows: usize,
    indptr: &[usize],
    indices: &[C],
    block: usize,
) -> std::result::Result<usize, FactorError> {
    let block = if block >= 1 && nrows % block == 0 {
        block
    } else {
        1
    };
    let nb = nrows / block;
    let (col_ptr, row_idx) = block_graph(nrows, indptr, indices, block)?;
    let (fwd, inv) = amd_order(nb, &col_ptr, &row_idx)?;
    Ok(symbolic_factor(nb, &col_ptr, &row_idx, (&fwd, &inv))?.len_val() * block * block)
}

impl SparseCholesky {
    /// Factorises the symmetric matrix `a` (both triangles stored, the lower one read),
    /// ordered by AMD on its `block x block` block graph (`block = d` for `B_ff`, 1 for
    /// `L_ff` or a general matrix).
    pub fn new(a: &CsrMatrix, block: usize) -> std::result::Result<Self, FactorError> {
        assert_eq!(a.nrows, a.ncols, "Cholesky of a non-square matrix");
        let block = if block >= 1 && a.nrows % block == 0 {
            block
        } else {
            1
        };
        let n = a.nrows;
        let norm1 = (0..n)
            .map(|r| {
                (a.indptr[r]..a.indptr[r + 1])
                    .map(|k| a.values[k].abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
        let (fwd, inv) = block_amd(a, block)?;
        let (col_ptr, row_idx, lower) = lower_csc(a)?;
        let symbolic = symbolic_factor(n, &col_ptr, &row_idx, (&fwd, &inv))?;
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let mut values = Vec::new();
        values.try_reserve_exact(symbolic.len_val()).map_err(|_| {
            FactorError::Other(format!(
                "out of memory for {} factor entries",
                symbolic.len_val()
            ))
        })?;
        values.resize(symbolic.len_val(), 0.0);
        let par = faer::get_global_parallelism();
        let mut mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        )
        .map_err(other)?;
        let result = symbolic.factorize_numeric_llt::<f64>(
            &mut values,
            SparseColMatRef::new(pattern, &lower),
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        if result.is_err() {
            // The dense kernel's only failure: a pivot that is not positive.
            return Err(FactorError::NotPositiveDefinite);
        }
        Ok(SparseCholesky {
            symbolic,
            values,
            norm1,
        })
    }

    /// Number of rows.
    pub fn size(&self) -> usize {
        self.symbolic.nrows()
    }

    /// Stored entries of the factor `L` (its memory is 8 bytes each).
    pub fn factor_entries(&self) -> usize {
        self.values.len()
    }

    /// The most entries of one row of `L` (diagonal included): the longest inner product the
    /// factorisation formed, which sets its backward error `|dA| <= gamma_(k+1) |L| |L^T|`
    /// (Higham, Accuracy and Stability, Theorem 10.3, with `n` the inner-product length).
    pub fn max_row_entries(&self) -> usize {
        use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
        let n = self.size();
        let mut count = vec![0usize; n];
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                for &r in s.row_idx() {
                    count[r as usize] += 1;
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                let ptr = s.col_ptr_for_row_idx();
                for k in 0..s.n_supernodes() {
                    let (b, e) = (begin[k] as usize, end[k] as usize);
                    for (r, c) in count[b..e].iter_mut().enumerate() {
                        *c += r + 1;
                    }
                    for &r in &s.row_idx()[ptr[k] as usize..ptr[k + 1] as usize] {
                        count[r as usize] += e - b;
                    }
                }
            }
        }
        count.into_iter().max().unwrap_or(0)
    }

    /// `|A|_1`.
    pub fn norm1(&self) -> f64 {
        self.norm1
    }

    /// `x = A^{-1} x` with the factor only (no residual check): the inner step of
    /// shift-invert iterations, whose own convergence test covers the accuracy.
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let n = x.len();
        let par = faer::get_global_parallelism();
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, n, 1),
            par,
            MemStack::new(&mut mem),
        );
    }

    /// `A^{-1} b` for the matrix `a` this factor came from, refined until
    /// `|b - A x| <= SOLVE_RTOL (|A|_1 |x| + |b|)`; otherwise a Numerical error naming
    /// `routine` with the relative residual reached.
    pub fn solve_checked(&self, a: &CsrMatrix, b: &[f64], routine: &str) -> Result<Vec<f64>> {
        let n = b.len();
        let mut x = b.to_vec();
        self.solve_in_place(&mut x);
        let mut r = vec![0.0; n];
        let bnorm = norm(b);
        let mut rel = f64::INFINITY;
        for _ in 0..=REFINEMENT_STEPS {
            a.mul_vec(&x, &mut r);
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
        Err(LinalgError::numerical(
            routine,
            format!(
                "sparse Cholesky solve: relative residual {rel:.3e} after {REFINEMENT_STEPS} \
                 refinement steps, above {SOLVE_RTOL:e}"
            ),
        ))
    }
}

/// A dense symmetric matrix is positive definite enough when every pivot of its Cholesky
/// factorisation exceeds `SPD_PIVOT_RTOL n eps max_i |K_ii|`: below that a pivot is within
/// the rounding of the elimination that produced it, and the matrix is singular to working
/// precision.
pub const SPD_PIVOT_RTOL: f64 = 10.0;

/// The one test of "symmetric positive definite" for dense inputs (gains): the Cholesky
/// factorisation itself, with every pivot above `SPD_PIVOT_RTOL n eps max_i |K_ii|`. A
/// matrix this accepts has a factor with positive finite pivots, which the caller keeps and
/// uses; nothing downstream factorises it again, so no later step can disagree. Refusals are
/// [`LinalgError::InvalidInput`] naming `field`: shape, a non-finite entry, asymmetry
/// (`max |K - K^T| > 1e-12 max(1, max |K|)`), or the first pivot at or below the threshold
/// (with the least eigenvalue, computed for the message only).
pub fn factor_spd(field: &str, m: &DMatrix<f64>) -> Result<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    let n = m.nrows();
    if n != m.ncols() || n == 0 {
        return Err(LinalgError::invalid(
            field,
            format!(
                "shape ({}, {}); expected a non-empty square matrix",
                m.nrows(),
                m.ncols()
            ),
        ));
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(LinalgError::invalid(field, "entry is not finite"));
    }
    let asym = (m - m.transpose()).amax();
    if asym > 1e-12 * m.amax().max(1.0) {
        return Err(LinalgError::invalid(
            field,
            format!(
                "not symmetric (max |K - K^T| = {asym:.3e}); expected a symmetric positive \
                 definite gain"
            ),
        ));
    }
    let max_diag = m.diagonal().iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let threshold = SPD_PIVOT_RTOL * n as f64 * f64::EPSILON * max_diag;
    // The unchecked factorisation carries a non-positive pivot on as NaN instead of stopping;
    // the diagonal of the factor holds the square roots of the pivots, read below.
    let chol = nalgebra::Cholesky::new_unchecked(m.clone());
    let l = chol.l_dirty();
    if let Some(j) = (0..n).find(|&j| !(l[(j, j)] > 0.0 && l[(j, j)] * l[(j, j)] > threshold)) {
        let pivot = l[(j, j)] * l[(j, j)];
        let lmin =
            crate::spectral::symmetric_eigenvalues(field, m.clone()).map_or(f64::NAN, |e| e.min());
        let pivot = if pivot.is_nan() {
            "not positive".to_string()
        } else {
            format!("{pivot:.3e}")
        };
        return Err(LinalgError::invalid(
            field,
            format!(
                "least eigenvalue {lmin:.6e}; Cholesky pivot {j} is {pivot}, not above \
                 {threshold:.3e} ({SPD_PIVOT_RTOL} n eps max |K_ii|); expected a positive \
                 definite gain"
            ),
        ));
    }
    Ok(chol)
}

/// Euclidean norm.
pub fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use crate::test_problems::{path_laplacian, random_spd};

    #[test]
    fn solve_matches_the_dense_cholesky() {
        let a = random_spd(300, 7);
        let mut rng = Rng::new(3);
        let b = rng.vec(300, 1.0);
        let x = SparseCholesky::new(&a, 1)
            .unwrap()
            .solve_checked(&a, &b, "test")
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
        let a = path_laplacian(n);
        match SparseCholesky::new(&a, 1) {
            Err(FactorError::NotPositiveDefinite) => {}
            Ok(c) => {
                // Rounding may leave a tiny positive last pivot; the solve must then fail.
                let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
                assert!(c.solve_checked(&a, &b, "test").is_err());
            }
            Err(e) => panic!("{e:?}"),
        }
    }

    #[test]
    fn predicted_factor_size_matches_the_factor() {
        // one unknown a block: the same ordering and symbolic analysis, the same count
        let a = random_spd(400, 5);
        let predicted = predicted_factor_entries(a.nrows, &a.indptr, &a.indices, 1).unwrap();
        assert_eq!(
            predicted,
            SparseCholesky::new(&a, 1).unwrap().factor_entries()
        );
    }
}
