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
use crate::error::{CoreError, Result};
use crate::testing::Rng;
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

/// Orthonormalises `v` against the orthonormal `basis` and among themselves (Gram-Schmidt,
/// twice), applying the same combinations to `av` (= `A v`) when given. Vectors whose
/// remaining norm is below `1e-10` of their original are dropped.
fn orthonormalise(basis: &[&[f64]], v: &mut Vecs, mut av: Option<&mut Vecs>, abasis: &[&[f64]]) {
    let mut keep = vec![true; v.len()];
    for i in 0..v.len() {
        let n0 = norm(&v[i]);
        for _ in 0..2 {
            for (q, aq) in basis
                .iter()
                .zip(abasis.iter().map(Some).chain(std::iter::repeat(None)))
            {
                let c = dot(q, &v[i]);
                axpy(-c, q, &mut v[i]);
                if let (Some(av), Some(aq)) = (av.as_deref_mut(), aq) {
                    axpy(-c, aq, &mut av[i]);
                }
            }
            for j in 0..i {
                if !keep[j] {
                    continue;
                }
                let (lo, hi) = v.split_at_mut(i);
                let c = dot(&lo[j], &hi[0]);
                axpy(-c, &lo[j], &mut hi[0]);
                if let Some(av) = av.as_deref_mut() {
                    let (alo, ahi) = av.split_at_mut(i);
                    axpy(-c, &alo[j], &mut ahi[0]);
                }
            }
        }
        let nv = norm(&v[i]);
        if !(n0 > 0.0 && nv > 1e-10 * n0) {
            keep[i] = false;
            continue;
        }
        let s = 1.0 / nv;
        v[i].par_iter_mut().for_each(|x| *x *= s);
        if let Some(av) = av.as_deref_mut() {
            av[i].par_iter_mut().for_each(|x| *x *= s);
        }
    }
    let mut k = 0;
    v.retain(|_| {
        k += 1;
        keep[k - 1]
    });
    if let Some(av) = av {
        let mut k = 0;
        av.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }
}

/// `sum_j s_j c_j` for the columns `c` of the coefficient matrix (rows `offset..`).
fn combine(n: usize, s: &[&[f64]], coef: &DMatrix<f64>, col: usize, offset: usize) -> Vec<f64> {
    let mut out = vec![0.0; n];
    for (j, v) in s.iter().enumerate() {
        let c = coef[(offset + j, col)];
        if c != 0.0 {
            axpy(c, v, &mut out);
        }
    }
    out
}

/// The least eigenpair of the hierarchy's finest matrix by LOBPCG with the V-cycle as
/// preconditioner. [`CoreError::Numerical`] naming `routine` when `opts.max_iter`
/// iterations do not converge.
pub fn lobpcg_smallest(h: &Hierarchy, opts: &LobpcgOptions, routine: &str) -> Result<EigenPair> {
    let a = h.matrix();
    let n = a.nrows;
    let m = opts.block.clamp(1, n.max(1));
    let anorm = h.norm_inf().max(f64::MIN_POSITIVE);
    let mut ws = h.workspace();
    let mut rng = Rng::new(opts.seed);
    let mut x: Vecs = (0..m).map(|_| rng.vec(n, 1.0)).collect();
    orthonormalise(&[], &mut x, None, &[]);
    let apply = |v: &Vecs| -> Vecs {
        v.iter()
            .map(|u| {
                let mut y = vec![0.0; n];
                a.mul_vec(u, &mut y);
                y
            })
            .collect()
    };
    let mut ax = apply(&x);
    let mut p: Vecs = Vec::new();
    let mut ap: Vecs = Vec::new();
    let mut theta = vec![0.0; x.len()];
    let mut last;
    let mut it = 0;
    loop {
        // residuals of the current X
        let resid: Vecs = (0..x.len())
            .map(|j| {
                let t = dot(&x[j], &ax[j]);
                theta[j] = t;
                let mut r = ax[j].clone();
                axpy(-t, &x[j], &mut r);
                r
            })
            .collect();
        let r0 = norm(&resid[0]);
        last = r0 / theta[0].abs().max(f64::MIN_POSITIVE);
        if r0 <= opts.tol * theta[0].abs() || r0 <= opts.abs_tol * anorm {
            // confirm with a fresh product (the recurrences for A X drift)
            let mut y = vec![0.0; n];
            a.mul_vec(&x[0], &mut y);
            let t = dot(&x[0], &y);
            axpy(-t, &x[0], &mut y);
            let r = norm(&y);
            if r <= opts.tol * t.abs() || r <= opts.abs_tol * anorm {
                return Ok(EigenPair {
                    value: t,
                    residual: r / t.abs().max(f64::MIN_POSITIVE),
                    vector: x.swap_remove(0),
                    iterations: it,
                });
            }
            ax = apply(&x);
            continue;
        }
        if it >= opts.max_iter {
            break;
        }
        it += 1;
        // W = T R, orthonormal against X and each other; A W afresh
        let mut w: Vecs = resid
            .iter()
            .map(|r| {
                let mut z = vec![0.0; n];
                h.vcycle(r, &mut z, &mut ws);
                z
            })
            .collect();
        {
            let xb: Vec<&[f64]> = x.iter().map(|v| v.as_slice()).collect();
            orthonormalise(&xb, &mut w, None, &[]);
        }
        let aw = apply(&w);
        // P against X and W
        {
            let basis: Vec<&[f64]> = x.iter().chain(&w).map(|v| v.as_slice()).collect();
            let abasis: Vec<&[f64]> = ax.iter().chain(&aw).map(|v| v.as_slice()).collect();
            orthonormalise(&basis, &mut p, Some(&mut ap), &abasis);
        }
        let s: Vec<&[f64]> = x.iter().chain(&w).chain(&p).map(|v| v.as_slice()).collect();
        let as_: Vec<&[f64]> = ax
            .iter()
            .chain(&aw)
            .chain(&ap)
            .map(|v| v.as_slice())
            .collect();
        let k = s.len();
        let g = DMatrix::from_fn(k, k, |i, j| 0.5 * (dot(s[i], as_[j]) + dot(s[j], as_[i])));
        let eig = g.symmetric_eigen();
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let keep = m.min(k);
        let coef = DMatrix::from_fn(k, keep, |i, j| eig.eigenvectors[(i, order[j])]);
        let nx = x.len();
        let x_new: Vecs = (0..keep).map(|j| combine(n, &s, &coef, j, 0)).collect();
        let ax_new: Vecs = (0..keep).map(|j| combine(n, &as_, &coef, j, 0)).collect();
        // P: the part of the new X outside the old X (none when X spans the whole space)
        let outside = if k > nx { keep } else { 0 };
        let p_new: Vecs = (0..outside)
            .map(|j| combine(n, &s[nx..], &coef, j, nx))
            .collect();
        let ap_new: Vecs = (0..outside)
            .map(|j| combine(n, &as_[nx..], &coef, j, nx))
            .collect();
        x = x_new;
        ax = ax_new;
        p = p_new;
        ap = ap_new;
        theta.resize(x.len(), 0.0);
    }
    Err(CoreError::numerical(
        routine,
        format!(
            "LOBPCG did not converge within its bound of {} iterations (tolerance {:e}); \
             relative residual {last:.3e} at Rayleigh quotient {:.6e}",
            opts.max_iter, opts.tol, theta[0]
        ),
    ))
}
