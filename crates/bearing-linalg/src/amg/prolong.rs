//! The prolongator of smoothed aggregation and the Galerkin coarse operator: the tentative
//! prolongator from the near-null-space candidates by a QR factorisation per aggregate, its
//! damped-Jacobi smoothing `P = (I - omega D^{-1} A) P_tent` with
//! `omega = 4 / (3 rho(D^{-1} A))`, and `A_c = P^T A P`.

use super::aggregate::Nodes;
use super::csr::{dot, Csr};
use super::jacobi::BlockDiag;
use crate::rng::Rng;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// A candidate column whose part orthogonal to the earlier ones is below this fraction of its
/// norm on an aggregate is dropped there (it adds nothing the others do not span).
const RANK_TOL: f64 = 1e-10;

/// Aggregates a parallel task handles in the Galerkin product.
const AGG_CHUNK: usize = 512;

/// One aggregate's QR: its rows, `Q` row-major, the columns kept, `R` row-major.
type AggregateQr = (Vec<usize>, Vec<f64>, usize, Vec<f64>);

/// The tentative prolongator and what the next level needs of it.
#[derive(Debug)]
pub struct Tentative {
    /// `n x n_c`, orthonormal columns, each row within one aggregate's column block.
    pub p: Csr,
    /// The coarse nodes: one per aggregate, as many unknowns as candidates kept there.
    pub coarse: Nodes,
    /// Coarse candidates, row-major `n_c x k`: `P_tent B_c = B` on every aggregate.
    pub candidates: Vec<f64>,
}

/// The tentative prolongator of the aggregates `(agg_ptr, agg_nodes)` for the row-major
/// `n x k` candidates `cand`: modified Gram-Schmidt (twice) on each aggregate's rows.
pub fn tentative(
    nodes: &Nodes,
    agg_ptr: &[usize],
    agg_nodes: &[u32],
    cand: &[f64],
    k: usize,
) -> Tentative {
    let n = nodes.of.len();
    let na = agg_ptr.len() - 1;
    // Q rows of each aggregate, stored per aggregate then scattered to the unknowns.
    let per_agg: Vec<AggregateQr> = (0..na)
        .into_par_iter()
        .map(|a| {
            let rows: Vec<usize> = agg_nodes[agg_ptr[a]..agg_ptr[a + 1]]
                .iter()
                .flat_map(|&i| nodes.ptr[i as usize]..nodes.ptr[i as usize + 1])
                .collect();
            let m = rows.len();
            let mut q: Vec<Vec<f64>> = Vec::with_capacity(k);
            let mut r = vec![vec![0.0; k]; k];
            for c in 0..k {
                let mut v: Vec<f64> = rows.iter().map(|&row| cand[row * k + c]).collect();
                let norm0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                for _ in 0..2 {
                    for (j, qj) in q.iter().enumerate() {
                        let s: f64 = qj.iter().zip(&v).map(|(a, b)| a * b).sum();
                        v.iter_mut().zip(qj).for_each(|(x, y)| *x -= s * y);
                        r[j][c] += s;
                    }
                }
                let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                if norm0 > 0.0 && nv > RANK_TOL * norm0 && q.len() < m {
                    r[q.len()][c] = nv;
                    v.iter_mut().for_each(|x| *x /= nv);
                    q.push(v);
                }
            }
            let kept = q.len();
            // row t of Q is (q_0[t], .., q_{kept-1}[t])
            let qrows: Vec<f64> = (0..m)
                .flat_map(|t| q.iter().map(move |qj| qj[t]).collect::<Vec<_>>())
                .collect();
            let rrows: Vec<f64> = r[..kept].iter().flatten().copied().collect();
            (rows, qrows, kept, rrows)
        })
        .collect();
    let coarse = Nodes::from_sizes(per_agg.iter().map(|x| x.2));
    let nc = *coarse.ptr.last().unwrap();
    // every unknown's row has its aggregate's `kept` entries
    let mut len = vec![0usize; n];
    for (rows, _, kept, _) in &per_agg {
        for &row in rows {
            len[row] = *kept;
        }
    }
    let mut indptr = Vec::with_capacity(n + 1);
    indptr.push(0);
    for l in &len {
        indptr.push(indptr.last().unwrap() + l);
    }
    drop(len);
    let nnz = *indptr.last().unwrap();
    let mut indices = vec![0u32; nnz];
    let mut values = vec![0.0; nnz];
    let mut candidates = vec![0.0; nc * k];
    for (a, (rows, qrows, kept, rrows)) in per_agg.into_iter().enumerate() {
        let c0 = coarse.ptr[a];
        for (t, &row) in rows.iter().enumerate() {
            for j in 0..kept {
                indices[indptr[row] + j] = (c0 + j) as u32;
                values[indptr[row] + j] = qrows[t * kept + j];
            }
        }
        candidates[c0 * k..(c0 + kept) * k].copy_from_slice(&rrows);
    }
    Tentative {
        p: Csr {
            nrows: n,
            ncols: nc,
            indptr,
            indices,
            values,
        },
        coarse,
        candidates,
    }
}

/// Concatenates row blocks `(row lengths, indices, values)` computed in order.
fn concatenate(nrows: usize, ncols: usize, parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)>) -> Csr {
    let nnz: usize = parts.iter().map(|p| p.1.len()).sum();
    let mut indptr = Vec::with_capacity(nrows + 1);
    let mut indices = Vec::with_capacity(nnz);
    let mut values = Vec::with_capacity(nnz);
    indptr.push(0);
    for (lens, idx, val) in parts {
        for l in lens {
            indptr.push(indptr.last().unwrap() + l);
        }
        indices.extend_from_slice(&idx);
        values.extend_from_slice(&val);
    }
    assert_eq!(indptr.len(), nrows + 1);
    Csr {
        nrows,
        ncols,
        indptr,
        indices,
        values,
    }
}

/// `P = P_tent - omega D^{-1} A P_tent` (`D` the block diagonal). Each row of `P_tent` is
/// one aggregate's column block, so a row of the product is a short list of blocks; every
/// block touched is stored whole (zeros included), which keeps the pattern of `P^T A P`
/// symmetric. A node's rows share their block list.
pub fn smooth(a: &Csr, dinv: &BlockDiag, tent: &Tentative, omega: f64) -> Csr {
    let pt = &tent.p;
    let nn = dinv.nodes();
    let chunk = 4096;
    let parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> = (0..nn.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(nn));
            let mut lens = Vec::new();
            let mut idx = Vec::new();
            let mut val = Vec::new();
            // (first column, width, offset into each row's accumulator)
            let mut blocks: Vec<(u32, usize, usize)> = Vec::new();
            let mut width: usize;
            // (A P_tent) rows of the node, then the rows of P
            let mut t: Vec<Vec<f64>> = Vec::new();
            let mut out: Vec<f64> = Vec::new();
            for node in lo..hi {
                let (blk, r0, s) = dinv.block(node);
                blocks.clear();
                width = 0;
                t.iter_mut().for_each(|v| v.clear());
                t.resize(s, Vec::new());
                let find = |blocks: &mut Vec<(u32, usize, usize)>,
                            width: &mut usize,
                            t: &mut Vec<Vec<f64>>,
                            c0: u32,
                            w: usize| {
                    match blocks.iter().position(|x| x.0 == c0) {
                        Some(b) => blocks[b].2,
                        None => {
                            blocks.push((c0, w, *width));
                            *width += w;
                            t.iter_mut().for_each(|v| v.resize(*width, 0.0));
                            *width - w
                        }
                    }
                };
                for p in 0..s {
                    let (ac, av) = a.row(r0 + p);
                    for (&j, &x) in ac.iter().zip(av) {
                        let (pc, pv) = pt.row(j as usize);
                        if pc.is_empty() {
                            continue;
                        }
                        let off = find(&mut blocks, &mut width, &mut t, pc[0], pc.len());
                        for (q, &v) in pv.iter().enumerate() {
                            t[p][off + q] += x * v;
                        }
                    }
                }
                // the node's own block of P_tent (all its rows are in one aggregate)
                let own = pt.row(r0);
                let own_off = if own.0.is_empty() {
                    None
                } else {
                    Some(find(&mut blocks, &mut width, &mut t, own.0[0], own.0.len()))
                };
                blocks.sort_unstable_by_key(|x| x.0);
                for p in 0..s {
                    out.clear();
                    out.resize(width, 0.0);
                    for q in 0..s {
                        let w = -omega * blk[p * s + q];
                        if w != 0.0 {
                            out.iter_mut().zip(&t[q]).for_each(|(o, v)| *o += w * v);
                        }
                    }
                    if let Some(off) = own_off {
                        let (_, pv) = pt.row(r0 + p);
                        for (q, &v) in pv.iter().enumerate() {
                            out[off + q] += v;
                        }
                    }
                    for &(c0, w, off) in &blocks {
                        for q in 0..w {
                            idx.push(c0 + q as u32);
                            val.push(out[off + q]);
                        }
                    }
                    lens.push(width);
                }
            }
            (lens, idx, val)
        })
        .collect();
    concatenate(pt.nrows, pt.ncols, parts)
}

/// The Galerkin operator `P^T A P`, one aggregate's block of rows at a time: the rows `i` of
/// `P` that reach the aggregate are those of its unknowns and of their neighbours in `A`;
/// for each, the row `(A P)_i` is formed in a dense accumulator and added, weighted by
/// `P_{i, block}`, to the block's rows. Nothing of the size of `A P` is stored.
/// The result is symmetrised (`(A_c + A_c^T) / 2`, rounding only).
pub fn galerkin(
    a: &Csr,
    p: &Csr,
    fine: &Nodes,
    coarse: &Nodes,
    agg_ptr: &[usize],
    agg_nodes: &[u32],
) -> Csr {
    let na = coarse.len();
    let nc = p.ncols;
    let kmax = (0..na)
        .map(|a| coarse.ptr[a + 1] - coarse.ptr[a])
        .max()
        .unwrap_or(0);
    let parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> = (0..na.div_ceil(AGG_CHUNK))
        .into_par_iter()
        .map_init(
            || {
                (
                    vec![0.0f64; nc],
                    vec![u32::MAX; nc],
                    vec![0.0f64; nc * kmax.max(1)],
                    vec![u32::MAX; nc],
                )
            },
            |(acc, mark, out, out_mark), c| {
                let (lo, hi) = (c * AGG_CHUNK, ((c + 1) * AGG_CHUNK).min(na));
                let mut lens = Vec::new();
                let mut idx = Vec::new();
                let mut val = Vec::new();
                let mut rows: Vec<u32> = Vec::new();
                let mut near: Vec<u32> = Vec::new();
                let mut touched: Vec<u32> = Vec::new();
                let mut out_touched: Vec<u32> = Vec::new();
                for ag in lo..hi {
                    let (c0, r) = (coarse.ptr[ag], coarse.ptr[ag + 1] - coarse.ptr[ag]);
                    // the nodes of the aggregate and their neighbours, then their rows (a
                    // row of P depends on the A-rows of its whole node)
                    near.clear();
                    for &node in &agg_nodes[agg_ptr[ag]..agg_ptr[ag + 1]] {
                        near.push(node);
                        for u in fine.ptr[node as usize]..fine.ptr[node as usize + 1] {
                            near.extend(a.row(u).0.iter().map(|&j| fine.of[j as usize]));
                        }
                    }
                    near.sort_unstable();
                    near.dedup();
                    rows.clear();
                    for &node in &near {
                        rows.extend(
                            (fine.ptr[node as usize]..fine.ptr[node as usize + 1])
                                .map(|u| u as u32),
                        );
                    }
                    out_touched.clear();
                    for &i in &rows {
                        let i = i as usize;
                        let (pc, pv) = p.row(i);
                        let Ok(s) = pc.binary_search(&(c0 as u32)) else {
                            continue;
                        };
                        let weights = &pv[s..s + r];
                        // (A P)_i
                        touched.clear();
                        let (ac, av) = a.row(i);
                        for (&j, &x) in ac.iter().zip(av) {
                            let (qc, qv) = p.row(j as usize);
                            for (&col, &y) in qc.iter().zip(qv) {
                                let col = col as usize;
                                if mark[col] != i as u32 {
                                    mark[col] = i as u32;
                                    acc[col] = 0.0;
                                    touched.push(col as u32);
                                }
                                acc[col] += x * y;
                            }
                        }
                        for &col in &touched {
                            let col = col as usize;
                            if out_mark[col] != ag as u32 {
                                out_mark[col] = ag as u32;
                                out[col * kmax..col * kmax + r]
                                    .iter_mut()
                                    .for_each(|v| *v = 0.0);
                                out_touched.push(col as u32);
                            }
                            let v = acc[col];
                            for (q, &wq) in weights.iter().enumerate() {
                                out[col * kmax + q] += wq * v;
                            }
                        }
                        // a reused marker must not match the next row's index
                        for &col in &touched {
                            mark[col as usize] = u32::MAX;
                        }
                    }
                    out_touched.sort_unstable();
                    for q in 0..r {
                        for &col in &out_touched {
                            idx.push(col);
                            val.push(out[col as usize * kmax + q]);
                        }
                        lens.push(out_touched.len());
                    }
                    for &col in &out_touched {
                        out_mark[col as usize] = u32::MAX;
                    }
                }
                (lens, idx, val)
            },
        )
        .collect();
    let mut ac = concatenate(nc, nc, parts);
    ac.symmetrise();
    ac
}

/// An estimate of `rho(D^{-1} A)` for SPD `A` and its block diagonal `D`: the largest Ritz
/// value of `steps` Lanczos steps on `D^{-1} A` in the `D` inner product, from a fixed
/// random vector (it approaches the spectral radius from below).
pub fn spectral_radius(a: &Csr, dinv: &BlockDiag, steps: usize, seed: u64) -> f64 {
    let n = a.nrows;
    let mut rng = Rng::new(seed);
    let mut r = rng.vec(n, 1.0);
    let mut z = vec![0.0; n];
    dinv.axpby(0.0, &[], 1.0, &r, &mut z);
    let mut beta = dot(&r, &z).sqrt();
    let mut u_prev = vec![0.0; n];
    let mut v = vec![0.0; n];
    let mut w = vec![0.0; n];
    let (mut alpha, mut betas) = (Vec::new(), Vec::new());
    let mut b_prev = 0.0;
    for _ in 0..steps.min(n) {
        if beta.is_nan() || beta <= 0.0 {
            break;
        }
        // v = z / beta (D-normalised), u = r / beta = D v
        v.par_iter_mut().zip(&z).for_each(|(x, y)| *x = y / beta);
        r.par_iter_mut().for_each(|x| *x /= beta);
        a.mul_vec(&v, &mut w);
        w.par_iter_mut()
            .zip(&u_prev)
            .for_each(|(x, u)| *x -= b_prev * u);
        let al = dot(&v, &w);
        w.par_iter_mut().zip(&r).for_each(|(x, u)| *x -= al * u);
        alpha.push(al);
        std::mem::swap(&mut u_prev, &mut r);
        std::mem::swap(&mut r, &mut w);
        dinv.axpby(0.0, &[], 1.0, &r, &mut z);
        b_prev = beta_next(&r, &z);
        if b_prev <= 1e-14 * al.abs() {
            break;
        }
        betas.push(b_prev);
        beta = b_prev;
    }
    let k = alpha.len();
    if k == 0 {
        return 1.0;
    }
    let t = DMatrix::from_fn(k, k, |i, j| {
        if i == j {
            alpha[i]
        } else if i + 1 == j && i < betas.len() {
            betas[i]
        } else if j + 1 == i && j < betas.len() {
            betas[j]
        } else {
            0.0
        }
    });
    t.symmetric_eigenvalues().max()
}

fn beta_next(r: &[f64], z: &[f64]) -> f64 {
    let s = dot(r, z);
    if s > 0.0 {
        s.sqrt()
    } else {
        0.0
    }
}
