//! Chebyshev smoothing: the polynomial in `D^{-1} A` of given degree that is smallest on
//! `[lo, hi]`, the upper part of the spectrum of `D^{-1} A` (`hi >= rho(D^{-1} A)`). As an
//! operator the smoother is `x <- x + S (b - A x)` with `S = q(D^{-1} A) D^{-1}` symmetric,
//! and `|1 - lambda q(lambda)| < 1` on `(0, hi]`: used before and after the coarse
//! correction it keeps the V-cycle symmetric positive definite. Each step is one product
//! with `A`, parallel.

use super::csr::{Csr, ROW_CHUNK};
use super::jacobi::BlockDiag;
use rayon::prelude::*;

/// The Chebyshev smoother of one level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chebyshev {
    /// Lower end of the damped interval.
    pub lo: f64,
    /// Upper end, at least the spectral radius of `D^{-1} A`.
    pub hi: f64,
    /// Products with `A` per application.
    pub degree: usize,
}

/// Scratch of one smoothing: the search direction and its successor.
#[derive(Debug, Clone)]
pub struct Scratch {
    d: Vec<f64>,
    dn: Vec<f64>,
}

impl Scratch {
    /// Scratch for `n` unknowns.
    pub fn new(n: usize) -> Self {
        Scratch {
            d: vec![0.0; n],
            dn: vec![0.0; n],
        }
    }
}

impl Chebyshev {
    /// `degree` steps of the Chebyshev semi-iteration from `x` with residual `r = b - A x`
    /// (Saad, Iterative Methods, Alg. 12.1): on exit `x` is smoothed and, if `residual`,
    /// `r = b - A x` again (one more product is then not needed by the caller).
    fn run(
        &self,
        a: &Csr,
        dinv: &BlockDiag,
        x: &mut [f64],
        r: &mut [f64],
        s: &mut Scratch,
        residual: bool,
    ) {
        let theta = 0.5 * (self.hi + self.lo);
        let delta = 0.5 * (self.hi - self.lo);
        let sigma = theta / delta;
        let mut rho = 1.0 / sigma;
        dinv.axpby(0.0, &[], 1.0 / theta, r, &mut s.d);
        for k in 0..self.degree {
            let last = k + 1 == self.degree;
            if last && !residual {
                x.par_iter_mut()
                    .zip(s.d.par_iter())
                    .for_each(|(xi, di)| *xi += di);
                break;
            }
            let rho_new = 1.0 / (2.0 * sigma - rho);
            let (c1, c2) = (rho_new * rho, 2.0 * rho_new / delta);
            let d = &s.d;
            x.par_chunks_mut(ROW_CHUNK)
                .zip(r.par_chunks_mut(ROW_CHUNK))
                .enumerate()
                .for_each(|(c, (xs, rs))| {
                    let r0 = c * ROW_CHUNK;
                    for t in 0..xs.len() {
                        let i = r0 + t;
                        let (cols, vals) = a.row(i);
                        let mut ad = 0.0;
                        for (&j, &v) in cols.iter().zip(vals) {
                            ad += v * d[j as usize];
                        }
                        xs[t] += d[i];
                        rs[t] -= ad;
                    }
                });
            dinv.axpby(c1, &s.d, c2, r, &mut s.dn);
            std::mem::swap(&mut s.d, &mut s.dn);
            rho = rho_new;
        }
    }

    /// Pre-smoothing from a zero guess: `x = S b`, and `r = b - A x` on exit.
    pub fn pre(
        &self,
        a: &Csr,
        dinv: &BlockDiag,
        b: &[f64],
        x: &mut [f64],
        r: &mut [f64],
        s: &mut Scratch,
    ) {
        x.par_iter_mut().for_each(|v| *v = 0.0);
        r.copy_from_slice(b);
        self.run(a, dinv, x, r, s, true);
    }

    /// Post-smoothing: `x <- x + S (b - A x)`; `r` is scratch.
    pub fn post(
        &self,
        a: &Csr,
        dinv: &BlockDiag,
        b: &[f64],
        x: &mut [f64],
        r: &mut [f64],
        s: &mut Scratch,
    ) {
        a.residual(b, x, r);
        self.run(a, dinv, x, r, s, false);
    }
}
