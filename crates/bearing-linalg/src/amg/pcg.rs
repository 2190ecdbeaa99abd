//! Conjugate gradients preconditioned by the V-cycle, stopped on the *true* residual.

use super::csr::{axpy, dot, norm};
use super::Hierarchy;
use crate::error::{LinalgError, Result};
use rayon::prelude::*;

/// Stopping rule of [`pcg`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcgOptions {
    /// Bound on the iterations (V-cycles).
    pub max_iter: usize,
    /// Converged when `|b - A x| <= rtol |b|`, the residual computed afresh (not the
    /// recurrence's, which drifts below the attainable accuracy).
    pub rtol: f64,
}

impl Default for PcgOptions {
    fn default() -> Self {
        PcgOptions {
            max_iter: 500,
            rtol: 1e-12,
        }
    }
}

/// What a solve achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcgReport {
    /// Iterations (V-cycles and products with `A`).
    pub iterations: usize,
    /// `|b - A x| / |b|` of the returned `x`, computed afresh.
    pub relative_residual: f64,
}

/// Solves `A x = b` for the hierarchy's finest `A` from the guess in `x`. A
/// [`LinalgError::Numerical`] naming `routine` when `opts.max_iter` iterations do not reach
/// `opts.rtol` (with the residual reached), or when the iteration breaks down (`p^T A p <= 0`:
/// `A` is not positive definite).
pub fn pcg(
    h: &Hierarchy,
    b: &[f64],
    x: &mut [f64],
    opts: &PcgOptions,
    routine: &str,
) -> Result<PcgReport> {
    let a = h.matrix();
    let n = b.len();
    let bnorm = norm(b);
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok(PcgReport {
            iterations: 0,
            relative_residual: 0.0,
        });
    }
    let mut ws = h.workspace();
    let mut r = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut p = vec![0.0; n];
    let mut q = vec![0.0; n];
    let target = opts.rtol * bnorm;
    let mut it = 0;
    let mut rel;
    // outer loop: restart from the true residual whenever the recurrence claims convergence
    loop {
        a.residual(b, x, &mut r);
        let rn = norm(&r);
        rel = rn / bnorm;
        if rn <= target {
            return Ok(PcgReport {
                iterations: it,
                relative_residual: rel,
            });
        }
        if it >= opts.max_iter || !rel.is_finite() {
            break;
        }
        h.vcycle(&r, &mut z, &mut ws);
        p.copy_from_slice(&z);
        let mut rz = dot(&r, &z);
        loop {
            a.mul_vec(&p, &mut q);
            let pq = dot(&p, &q);
            if !(pq > 0.0 && rz > 0.0) {
                return Err(LinalgError::numerical(
                    routine,
                    format!(
                        "conjugate gradients broke down after {it} iterations (p^T A p = \
                         {pq:.3e}, r^T M r = {rz:.3e}): the matrix or the preconditioner is \
                         not positive definite"
                    ),
                ));
            }
            let alpha = rz / pq;
            axpy(alpha, &p, x);
            axpy(-alpha, &q, &mut r);
            it += 1;
            let rn = norm(&r);
            if rn <= target || it >= opts.max_iter {
                break;
            }
            h.vcycle(&r, &mut z, &mut ws);
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            p.par_iter_mut()
                .zip(z.par_iter())
                .for_each(|(pi, zi)| *pi = zi + beta * *pi);
        }
    }
    Err(LinalgError::numerical(
        routine,
        format!(
            "conjugate gradients did not converge within its bound of {} iterations: \
             relative residual {rel:.3e}, tolerance {:e}",
            opts.max_iter, opts.rtol
        ),
    ))
}
