//! `lambda_min` of a large SPD (or positive semidefinite) matrix without a factor: LOBPCG
//! (Knyazev 2001) preconditioned by the multigrid V-cycle.
//!
//! What the result guarantees. The value is the Rayleigh quotient `theta = x^T A x` of the
//! returned unit vector, so `theta >= lambda_min`; with the residual `r = |A x - theta x|`
//! (computed afresh, one product) some eigenvalue lies in `[theta - r, theta + r]`
//! (Krylov-Bogoliubov), and if `delta` separates `theta` from the rest of the spectrum then
//! `theta - lambda <= r^2 / delta` (Kato-Temple). That the eigenvalue found is the *least*
//! is, as for Lanczos from a random start, not proven: a random start has a component along
//! the least eigenvector, and the preconditioned iteration moves towards the least Rayleigh
//! quotient of its growing subspace.

use super::csr::{axpy, dot, norm};
use super::Hierarchy;
use crate::eigen::EigenPair;
use crate::error::{LinalgError, Result};
use crate::rng::Rng;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Stopping rule of [`lobpcg_smallest`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LobpcgOptions {
    /// Bound on the iterations (each one V-cycle per block vector and one product).
    pub max_iter: usize,
    /// Converged when `|A x - theta x| <= tol theta` ...
    pub tol: f64,
    /// ... or `|A x - theta x| <= abs_tol |A|_inf` (rounding level: a zero eigenvalue).
    pub abs_tol: f64,
    /// Vectors iterated together (the least Ritz pair is the answer; more vectors converge in
    /// fewer iterations when the least eigenvalues cluster).
    pub block: usize,
    /// Seed of the random start.
    pub seed: u64,
}

impl Default for LobpcgOptions {
    fn default() -> Self {
        LobpcgOptions {
            max_iter: 400,
            tol: 1e-7,
            abs_tol: 1e-14,
            block: 2,
            seed: 0x10b9_c6a1,
        }
    }
}

type Vecs = Vec<Vec<f64>>;

/// Entries a parallel task of the fused block operations handles.
const CHUNK: usize = 4096;

/// The chunk `c` of every vector of `vs`, for in-place updates of several vectors at once:
/// `out[c][j]` is chunk `c` of `vs[j]`.
fn chunks_of(vs: &mut [Vec<f64>]) -> Vec<Vec<&mut [f64]>> {
    let n = vs.first().map_or(0, |v| v.len());
    let mut out: Vec<Vec<&mut [f64]>> = (0..n.div_ceil(CHUNK))
        .map(|_| Vec::with_capacity(vs.len()))
        .collect();
    for v in vs.iter_mut() {
        for (c, ch) in v.chunks_mut(CHUNK).enumerate() {
            out[c].push(ch);
        }
    }
    out
}

/// The blocks' vectors one after the other, as the slices [`grams`] takes.
fn stacked<const N: usize>(blocks: [&[Vec<f64>]; N]) -> Vec<&[f64]> {
    blocks
        .iter()
        .flat_map(|b| b.iter().map(Vec::as_slice))
        .collect()
}

/// `G = S^T (A S)` and `M = S^T S` (`k x k`, row-major) in one pass over the vectors, partial
/// sums over fixed chunks added in order (independent of the thread count).
fn grams(s: &[&[f64]], as_: &[&[f64]]) -> (Vec<f64>, Vec<f64>) {
    let k = s.len();
    let n = s[0].len();
    let parts: Vec<Vec<f64>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let (lo, hi) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
            let mut acc = vec![0.0; 2 * k * k];
            for i in 0..k {
                for j in 0..k {
                    let (si, aj, sj) = (&s[i][lo..hi], &as_[j][lo..hi], &s[j][lo..hi]);
                    let mut g = 0.0;
                    for (u, v) in si.iter().zip(aj) {
                        g += u * v;
                    }
                    acc[i * k + j] = g;
                    if j >= i {
                        let mut m = 0.0;
                        for (u, v) in si.iter().zip(sj) {
                            m += u * v;
                        }
                        acc[k * k + i * k + j] = m;
                    }
                }
            }
            acc
        })
        .collect();
    let mut g = vec![0.0; k * k];
    let mut m = vec![0.0; k * k];
    for part in parts {
        for t in 0..k * k {
            g[t] += part[t];
            m[t] += part[k * k + t];
        }
    }
    for i in 0..k {
        for j in 0..i {
            m[i * k + j] = m[j * k + i];
        }
    }
    (g, m)
}

/// Rayleigh-Ritz on the span of `S` (not orthonormalised: `G = S^T A S`, `M = S^T S`): the
/// coefficients `C` (`k x keep`, column-major by Ritz vector) of the `keep` least Ritz
/// vectors, `C^T M C = I`, and their values. Directions of `S` that are dependent to
/// `1e-12` (relative eigenvalue of the scaled `M`) are dropped.
fn rayleigh_ritz(g: &[f64], m: &[f64], k: usize, keep: usize) -> (DMatrix<f64>, Vec<f64>) {
    let scale: Vec<f64> = (0..k)
        .map(|i| {
            let d = m[i * k + i];
            if d > 0.0 {
                1.0 / d.sqrt()
            } else {
                0.0
            }
        })
        .collect();
    let ms = DMatrix::from_fn(k, k, |i, j| m[i * k + j] * scale[i] * scale[j]);
    let gs = DMatrix::from_fn(k, k, |i, j| {
        0.5 * (g[i * k + j] + g[j * k + i]) * scale[i] * scale[j]
    });
    let em = ms.symmetric_eigen();
    let top = em.eigenvalues.iter().fold(0.0f64, |a, &v| a.max(v));
    let cols: Vec<usize> = (0..k)
        .filter(|&i| em.eigenvalues[i] > 1e-12 * top)
        .collect();
    // B = V_kept Lambda^{-1/2}: M-orthonormal basis of the scaled span
    let b = DMatrix::from_fn(k, cols.len(), |i, j| {
        em.eigenvectors[(i, cols[j])] / em.eigenvalues[cols[j]].sqrt()
    });
    let h = b.transpose() * &gs * &b;
    let h = (&h + h.transpose()) * 0.5;
    let eh = h.symmetric_eigen();
    let mut order: Vec<usize> = (0..eh.eigenvalues.len()).collect();
    order.sort_by(|&i, &j| eh.eigenvalues[i].total_cmp(&eh.eigenvalues[j]));
    let keep = keep.min(order.len());
    let y = DMatrix::from_fn(order.len(), keep, |i, j| eh.eigenvectors[(i, order[j])]);
    let mut c = b * y;
    for i in 0..k {
        for j in 0..keep {
            c[(i, j)] *= scale[i];
        }
    }
    let values = (0..keep).map(|j| eh.eigenvalues[order[j]]).collect();
    (c, values)
}

/// The least eigenpair of the hierarchy's finest matrix by LOBPCG with the V-cycle as
/// preconditioner. [`LinalgError::Numerical`] naming `routine` when `opts.max_iter`
/// iterations do not converge.
///
/// Each iteration is one V-cycle and one product per block vector, one pass for the
/// residuals, one for both Gram matrices of the basis `S = [X, W, P]` and one that replaces
/// `X`, `A X`, `P`, `A P` by their combinations in place (Rayleigh-Ritz on `S` without
/// orthonormalising it: the small generalised eigenproblem is solved on the span of `S`
/// with its dependent directions dropped).
pub fn lobpcg_smallest(h: &Hierarchy, opts: &LobpcgOptions, routine: &str) -> Result<EigenPair> {
    let a = h.matrix();
    let n = a.nrows;
    let m = opts.block.clamp(1, n.max(1));
    let anorm = h.norm_inf().max(f64::MIN_POSITIVE);
    let mut ws = h.workspace();
    let mut rng = Rng::new(opts.seed);
    let mut x: Vecs = (0..m).map(|_| rng.vec(n, 1.0)).collect();
    for v in &mut x {
        let s = 1.0 / norm(v);
        v.par_iter_mut().for_each(|t| *t *= s);
    }
    let mut ax: Vecs = vec![vec![0.0; n]; m];
    for (u, y) in x.iter().zip(&mut ax) {
        a.mul_vec(u, y);
    }
    let mut w: Vecs = vec![vec![0.0; n]; m];
    let mut aw: Vecs = vec![vec![0.0; n]; m];
    let mut p: Vecs = vec![vec![0.0; n]; m];
    let mut ap: Vecs = vec![vec![0.0; n]; m];
    let mut np = 0;
    let mut theta = vec![0.0; m];
    let mut last;
    let mut it = 0;
    loop {
        // Rayleigh quotients, residuals into aw (the V-cycle's input)
        let mut rnorm = vec![0.0; m];
        for j in 0..m {
            let t = dot(&x[j], &ax[j]) / dot(&x[j], &x[j]);
            theta[j] = t;
            aw[j]
                .par_iter_mut()
                .zip(ax[j].par_iter().zip(x[j].par_iter()))
                .for_each(|(r, (y, u))| *r = y - t * u);
            rnorm[j] = norm(&aw[j]) / norm(&x[j]);
        }
        let r0 = rnorm[0];
        last = r0 / theta[0].abs().max(f64::MIN_POSITIVE);
        if r0 <= opts.tol * theta[0].abs() || r0 <= opts.abs_tol * anorm {
            // confirm with a fresh product (the recurrences for A X drift)
            let xn = norm(&x[0]);
            let v: Vec<f64> = x[0].iter().map(|t| t / xn).collect();
            let mut y = vec![0.0; n];
            a.mul_vec(&v, &mut y);
            let t = dot(&v, &y);
            axpy(-t, &v, &mut y);
            let r = norm(&y);
            if r <= opts.tol * t.abs() || r <= opts.abs_tol * anorm {
                return Ok(EigenPair {
                    value: t,
                    residual: r / t.abs().max(f64::MIN_POSITIVE),
                    vector: v,
                    iterations: it,
                });
            }
            for (u, y) in x.iter().zip(&mut ax) {
                a.mul_vec(u, y);
            }
            continue;
        }
        if it >= opts.max_iter {
            break;
        }
        it += 1;
        // W = T R, then A W
        for j in 0..m {
            h.vcycle(&aw[j], &mut w[j], &mut ws);
            let s = 1.0 / norm(&w[j]).max(f64::MIN_POSITIVE);
            w[j].par_iter_mut().for_each(|t| *t *= s);
            a.mul_vec(&w[j], &mut aw[j]);
        }
        let (c, _) = {
            let s = stacked([&x, &w, &p[..np]]);
            let as_ = stacked([&ax, &aw, &ap[..np]]);
            let (g, mm) = grams(&s, &as_);
            rayleigh_ritz(&g, &mm, s.len(), m)
        };
        let k = 2 * m + np;
        let keep = c.ncols();
        if keep < m {
            return Err(LinalgError::numerical(
                routine,
                format!(
                    "LOBPCG lost its basis after {it} iterations ({keep} independent Ritz \
                     vectors for a block of {m})"
                ),
            ));
        }
        // in place, chunk by chunk: X <- S C, A X <- A S C, P <- S[m..] C[m..], likewise A P
        let cs: Vec<f64> = (0..k)
            .flat_map(|i| (0..m).map(move |j| (i, j)))
            .map(|(i, j)| c[(i, j)])
            .collect();
        let wc = chunks_of(&mut w);
        let awc = chunks_of(&mut aw);
        let mut xc = chunks_of(&mut x);
        let mut axc = chunks_of(&mut ax);
        let mut pc = chunks_of(&mut p);
        let mut apc = chunks_of(&mut ap);
        let tasks: Vec<_> = wc
            .into_iter()
            .zip(awc)
            .zip(xc.drain(..).zip(axc.drain(..)))
            .zip(pc.drain(..).zip(apc.drain(..)))
            .collect();
        tasks.into_par_iter().for_each(
            |(((wch, awch), (mut xch, mut axch)), (mut pch, mut apch))| {
                let len = xch[0].len();
                let mut sv = vec![0.0; k];
                let mut asv = vec![0.0; k];
                for t in 0..len {
                    for j in 0..m {
                        sv[j] = xch[j][t];
                        asv[j] = axch[j][t];
                        sv[m + j] = wch[j][t];
                        asv[m + j] = awch[j][t];
                    }
                    for j in 0..np {
                        sv[2 * m + j] = pch[j][t];
                        asv[2 * m + j] = apch[j][t];
                    }
                    for j in 0..m {
                        let (mut pv, mut apv) = (0.0, 0.0);
                        for i in m..k {
                            pv += cs[i * m + j] * sv[i];
                            apv += cs[i * m + j] * asv[i];
                        }
                        let (mut xv, mut axv) = (pv, apv);
                        for i in 0..m {
                            xv += cs[i * m + j] * sv[i];
                            axv += cs[i * m + j] * asv[i];
                        }
                        xch[j][t] = xv;
                        axch[j][t] = axv;
                        pch[j][t] = pv;
                        apch[j][t] = apv;
                    }
                }
            },
        );
        np = m;
    }
    Err(LinalgError::numerical(
        routine,
        format!(
            "LOBPCG did not converge within its bound of {} iterations (tolerance {:e}); \
             relative residual {last:.3e} at Rayleigh quotient {:.6e}",
            opts.max_iter, opts.tol, theta[0]
        ),
    ))
}
