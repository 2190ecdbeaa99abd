//! The block diagonal `D` of a level (one block per node: the `d x d` block of an agent in
//! `B_ff`, the coarse unknowns of an aggregate below), inverted once. Point Jacobi would not
//! do for bearing Laplacians: an agent whose bearings are nearly parallel to some `g` has a
//! diagonal block `sum_j P(g_ij)` nearly singular along `g`, a local near-null mode that
//! neither the scalar diagonal nor the coarse space sees, and that the block inverse handles
//! exactly.

use super::aggregate::Nodes;
use super::csr::Csr;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Rows of a parallel task, rounded to whole nodes.
const CHUNK_ROWS: usize = 4096;

/// `D^{-1}` (a pseudo-inverse for a singular block: positive semidefinite matrices have them
/// where an agent's row vanishes).
#[derive(Debug, Clone)]
pub struct BlockDiag {
    ptr: Vec<usize>,
    off: Vec<usize>,
    inv: Vec<f64>,
    /// Node indices at the boundaries of the parallel chunks.
    chunks: Vec<usize>,
}

/// Inverse of the symmetric `s x s` block `m` (row-major): Cholesky, or the eigenvalue
/// pseudo-inverse (eigenvalues below `1e-12` of the largest dropped) when a pivot is not
/// clearly positive.
fn invert(m: &[f64], s: usize) -> Vec<f64> {
    let scale = (0..s).map(|i| m[i * s + i].abs()).fold(0.0, f64::max);
    let mut l = vec![0.0; s * s];
    let mut ok = scale > 0.0;
    'chol: for j in 0..s {
        if !ok {
            break;
        }
        let mut dj = m[j * s + j];
        for k in 0..j {
            dj -= l[j * s + k] * l[j * s + k];
        }
        if dj <= 1e-10 * scale {
            ok = false;
            break 'chol;
        }
        let dj = dj.sqrt();
        l[j * s + j] = dj;
        for i in j + 1..s {
            let mut v = m[i * s + j];
            for k in 0..j {
                v -= l[i * s + k] * l[j * s + k];
            }
            l[i * s + j] = v / dj;
        }
    }
    if ok {
        // L^{-1} column by column, then L^{-T} L^{-1}
        let mut li = vec![0.0; s * s];
        for c in 0..s {
            for i in c..s {
                let mut v = if i == c { 1.0 } else { 0.0 };
                for k in c..i {
                    v -= l[i * s + k] * li[k * s + c];
                }
                li[i * s + c] = v / l[i * s + i];
            }
        }
        let mut out = vec![0.0; s * s];
        for i in 0..s {
            for j in 0..s {
                out[i * s + j] = (i.max(j)..s).map(|k| li[k * s + i] * li[k * s + j]).sum();
            }
        }
        return out;
    }
    let eig = DMatrix::from_row_slice(s, s, m).symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let mut out = vec![0.0; s * s];
    for (k, &lam) in eig.eigenvalues.iter().enumerate() {
        if lam > 1e-12 * top {
            let v = eig.eigenvectors.column(k);
            for i in 0..s {
                for j in 0..s {
                    out[i * s + j] += v[i] * v[j] / lam;
                }
            }
        }
    }
    out
}

impl BlockDiag {
    /// Inverts the node blocks of `a`.
    pub fn new(a: &Csr, nodes: &Nodes) -> Self {
        let nn = nodes.len();
        let mut off = Vec::with_capacity(nn + 1);
        off.push(0);
        for i in 0..nn {
            let s = nodes.ptr[i + 1] - nodes.ptr[i];
            off.push(off[i] + s * s);
        }
        let inv: Vec<f64> = (0..nn)
            .into_par_iter()
            .flat_map_iter(|i| {
                let (r0, r1) = (nodes.ptr[i], nodes.ptr[i + 1]);
                let s = r1 - r0;
                let mut m = vec![0.0; s * s];
                for r in r0..r1 {
                    let (c, v) = a.row(r);
                    for (&j, &x) in c.iter().zip(v) {
                        let j = j as usize;
                        if (r0..r1).contains(&j) {
                            m[(r - r0) * s + (j - r0)] = x;
                        }
                    }
                }
                invert(&m, s)
            })
            .collect();
        let mut chunks = vec![0];
        for i in 0..nn {
            if nodes.ptr[i + 1] - nodes.ptr[*chunks.last().unwrap()] >= CHUNK_ROWS {
                chunks.push(i + 1);
            }
        }
        if *chunks.last().unwrap() != nn {
            chunks.push(nn);
        }
        BlockDiag {
            ptr: nodes.ptr.clone(),
            off,
            inv,
            chunks,
        }
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Bytes of the inverse blocks.
    pub fn bytes(&self) -> usize {
        8 * (self.inv.len() + self.ptr.len() + self.off.len())
    }

    /// The inverse block of node `i` (row-major) and the node's first row and size.
    #[inline]
    pub fn block(&self, i: usize) -> (&[f64], usize, usize) {
        let (r0, s) = (self.ptr[i], self.ptr[i + 1] - self.ptr[i]);
        (&self.inv[self.off[i]..self.off[i + 1]], r0, s)
    }

    /// The node of every row is not stored; this maps a node range to its rows.
    fn rows(&self, nodes: std::ops::Range<usize>) -> std::ops::Range<usize> {
        self.ptr[nodes.start]..self.ptr[nodes.end]
    }

    /// `out = c1 d + c2 D^{-1} r` (`d` is not read when `c1 == 0`).
    pub fn axpby(&self, c1: f64, d: &[f64], c2: f64, r: &[f64], out: &mut [f64]) {
        let mut parts: Vec<(usize, &mut [f64])> = Vec::with_capacity(self.chunks.len());
        let mut rest = out;
        for c in 0..self.chunks.len() - 1 {
            let rows = self.rows(self.chunks[c]..self.chunks[c + 1]);
            let (head, tail) = rest.split_at_mut(rows.len());
            parts.push((c, head));
            rest = tail;
        }
        parts.into_par_iter().for_each(|(c, o)| {
            let base = self.ptr[self.chunks[c]];
            for i in self.chunks[c]..self.chunks[c + 1] {
                let (blk, r0, s) = self.block(i);
                for p in 0..s {
                    let mut v = 0.0;
                    for q in 0..s {
                        v += blk[p * s + q] * r[r0 + q];
                    }
                    let k = r0 + p;
                    o[k - base] = if c1 == 0.0 {
                        c2 * v
                    } else {
                        c1 * d[k] + c2 * v
                    };
                }
            }
        });
    }
}
