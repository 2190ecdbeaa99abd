//! The multigrid's own compressed-sparse-row matrix: `u32` column indices (12 bytes an entry
//! instead of the 16 of [`CsrMatrix`]: the fine operator of 10^6 agents is 1.6e7 entries) and
//! products spread over the rayon pool in fixed row chunks, so that results do not depend on
//! the number of threads.

use crate::sparse::CsrMatrix;
use rayon::prelude::*;

/// Rows a parallel task handles in a product.
pub(crate) const ROW_CHUNK: usize = 4096;

/// Fixed number of partial sums of a transposed product (independent of the thread count).
const TRANSPOSE_PARTS: usize = 4;

/// Compressed sparse row matrix with sorted column indices per row.
#[derive(Debug, Clone, PartialEq)]
pub struct Csr {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Row `r` occupies `indptr[r]..indptr[r + 1]`.
    pub indptr: Vec<usize>,
    /// Column of each entry.
    pub indices: Vec<u32>,
    /// Value of each entry.
    pub values: Vec<f64>,
}

impl Csr {
    /// Copies a [`CsrMatrix`] (columns must fit `u32`).
    pub fn from_csr(a: &CsrMatrix) -> Self {
        assert!(a.ncols <= u32::MAX as usize, "too many columns for u32");
        Csr {
            nrows: a.nrows,
            ncols: a.ncols,
            indptr: a.indptr.clone(),
            indices: a.indices.iter().map(|&c| c as u32).collect(),
            values: a.values.clone(),
        }
    }

    /// The [`CsrMatrix`] copy (for the coarsest level's Cholesky factor and for tests).
    pub fn to_csr(&self) -> CsrMatrix {
        CsrMatrix {
            nrows: self.nrows,
            ncols: self.ncols,
            indptr: self.indptr.clone(),
            indices: self.indices.iter().map(|&c| c as usize).collect(),
            values: self.values.clone(),
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Bytes of the arrays.
    pub fn bytes(&self) -> usize {
        self.indptr.len() * 8 + self.indices.len() * 4 + self.values.len() * 8
    }

    /// Entries of row `r` as (columns, values).
    #[inline]
    pub fn row(&self, r: usize) -> (&[u32], &[f64]) {
        let (s, e) = (self.indptr[r], self.indptr[r + 1]);
        (&self.indices[s..e], &self.values[s..e])
    }

    /// The diagonal (zero where not stored).
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.nrows)
            .map(|r| {
                let (c, v) = self.row(r);
                c.iter()
                    .position(|&j| j as usize == r)
                    .map_or(0.0, |k| v[k])
            })
            .collect()
    }

    /// `max_r sum_c |a_rc|`, `|A|_inf` (= `|A|_1` when symmetric).
    pub fn norm_inf(&self) -> f64 {
        (0..self.nrows)
            .map(|r| self.row(r).1.iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    #[inline]
    fn row_dot(&self, r: usize, x: &[f64]) -> f64 {
        let (c, v) = self.row(r);
        let mut acc = 0.0;
        for (&j, &a) in c.iter().zip(v) {
            acc += a * x[j as usize];
        }
        acc
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.ncols);
        debug_assert_eq!(y.len(), self.nrows);
        y.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, ys)| {
            let r0 = c * ROW_CHUNK;
            for (k, yr) in ys.iter_mut().enumerate() {
                *yr = self.row_dot(r0 + k, x);
            }
        });
    }

    /// `y += A x`.
    pub fn mul_vec_add(&self, x: &[f64], y: &mut [f64]) {
        y.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, ys)| {
            let r0 = c * ROW_CHUNK;
            for (k, yr) in ys.iter_mut().enumerate() {
                *yr += self.row_dot(r0 + k, x);
            }
        });
    }

    /// `r = b - A x`.
    pub fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) {
        r.par_chunks_mut(ROW_CHUNK)
            .zip(b.par_chunks(ROW_CHUNK))
            .enumerate()
            .for_each(|(c, (rs, bs))| {
                let r0 = c * ROW_CHUNK;
                for (k, (rr, &br)) in rs.iter_mut().zip(bs).enumerate() {
                    *rr = br - self.row_dot(r0 + k, x);
                }
            });
    }

    /// `y = A^T x` through [`TRANSPOSE_PARTS`] partial sums over fixed row ranges, added in a
    /// fixed order; `parts` is scratch of `TRANSPOSE_PARTS * ncols` values.
    pub fn mul_vec_transposed(&self, x: &[f64], y: &mut [f64], parts: &mut Vec<f64>) {
        debug_assert_eq!(x.len(), self.nrows);
        let nc = self.ncols;
        parts.resize(TRANSPOSE_PARTS * nc, 0.0);
        let span = self.nrows.div_ceil(TRANSPOSE_PARTS).max(1);
        parts
            .par_chunks_mut(nc.max(1))
            .enumerate()
            .for_each(|(p, acc)| {
                acc.iter_mut().for_each(|v| *v = 0.0);
                let lo = (p * span).min(self.nrows);
                let hi = ((p + 1) * span).min(self.nrows);
                for r in lo..hi {
                    let xr = x[r];
                    let (c, v) = self.row(r);
                    for (&j, &a) in c.iter().zip(v) {
                        acc[j as usize] += a * xr;
                    }
                }
            });
        y.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, ys)| {
            let j0 = c * ROW_CHUNK;
            for (k, yj) in ys.iter_mut().enumerate() {
                let j = j0 + k;
                *yj = (0..TRANSPOSE_PARTS).map(|p| parts[p * nc + j]).sum();
            }
        });
    }

    /// Replaces the values by those of `(A + A^T) / 2`, for a matrix whose pattern is
    /// symmetric (each stored `(r, c)` has a stored `(c, r)`).
    pub fn symmetrise(&mut self) {
        let this = &*self;
        let mut sym = vec![0.0; this.nnz()];
        sym.par_chunks_mut(1 << 16)
            .enumerate()
            .for_each(|(chunk, out)| {
                let k0 = chunk << 16;
                // the row of entry k0, then walk forward
                let mut r = this.indptr.partition_point(|&p| p <= k0) - 1;
                for (o, slot) in out.iter_mut().enumerate() {
                    let k = k0 + o;
                    while this.indptr[r + 1] <= k {
                        r += 1;
                    }
                    let c = this.indices[k] as usize;
                    let (cc, cv) = this.row(c);
                    let mirror = cc
                        .binary_search(&(r as u32))
                        .map(|m| cv[m])
                        .expect("symmetric pattern");
                    *slot = 0.5 * (this.values[k] + mirror);
                }
            });
        self.values = sym;
    }
}

/// `x . y`, summed in fixed chunks (independent of the thread count).
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.par_chunks(ROW_CHUNK)
        .zip(y.par_chunks(ROW_CHUNK))
        .map(|(a, b)| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>())
        .collect::<Vec<f64>>()
        .into_iter()
        .sum()
}

/// Euclidean norm.
pub fn norm(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// `y += a x`.
pub fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(ROW_CHUNK)
        .zip(x.par_chunks(ROW_CHUNK))
        .for_each(|(ys, xs)| ys.iter_mut().zip(xs).for_each(|(v, u)| *v += a * u));
}
