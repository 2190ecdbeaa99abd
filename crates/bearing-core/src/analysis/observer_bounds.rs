//! Bounds on the observer terms of Proposition 1 for formations too large for the
//! eigenbasis of `L_ff`: `lambda_min(P_f)` from below and `V2(0)` from above, with only
//! `w x w` work, from a Lyapunov inequality for `I (x) P^{-1}` (docs/certificate.md, "Large
//! formations").
//!
//! In the eigenbasis of `L_ff`, `P_f` is block diagonal with blocks `P_k` solving
//! `A_k^T P_k + P_k A_k = -I`, `A_k = S - mu lambda_k P F^T F`. With the Riccati solution `P`
//! and `Q = P^{-1}`, `A_k^T Q + Q A_k = -C(lambda_k)`, `C(l) = Q^2 + (2 mu l - 1) F^T F`,
//! which grows with `l`. For every `lambda_k` in `[l_lo, l_hi]` therefore
//! `c_lo I <= C(l_lo) <= C(lambda_k) <= C(l_hi) <= c_hi I`, and the comparison lemma for
//! Lyapunov equations gives `Q / c_hi <= P_k <= Q / c_lo` (when `c_lo > 0`, which also makes
//! every `A_k` Hurwitz).

use crate::error::Result;
use nalgebra::DMatrix;

/// The bounds and the numbers behind them.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverBounds {
    /// `c_lo = lambda_min(C(l_lo))`; positive means `S_f` is Hurwitz.
    pub c_lo: f64,
    /// `c_hi = lambda_max(C(l_hi))`.
    pub c_hi: f64,
    /// A lower bound on `lambda_min(P_f)`: the larger of `lambda_min(Q) / c_hi` and
    /// `1 / (2 (|S| + mu l_hi |P F^T F|))`.
    pub lambda_min_pf_lower: f64,
    /// An upper bound on `V2(0)`: `sum_i eta_tilde_i^T Q eta_tilde_i / c_lo`.
    pub v2_upper: f64,
}

/// The largest singular value, within the bounded SVD of [`bearing_linalg::spectral`].
fn spectral_norm(m: &DMatrix<f64>) -> Result<f64> {
    Ok(bearing_linalg::spectral::singular_values("observer bounds", m.clone(), None)?.max())
}

/// Eigenvalues of a symmetric `w x w` matrix, within the bounded decomposition.
fn eigenvalues(m: DMatrix<f64>) -> Result<nalgebra::DVector<f64>> {
    Ok(bearing_linalg::spectral::symmetric_eigenvalues(
        "observer bounds",
        m,
    )?)
}

/// The bounds for Riccati solution `p`, leader system `(s, f)`, observer gain `mu`, and an
/// interval `[l_lo, l_hi]` that holds every eigenvalue of `L_ff`; `eta_tilde` is row-major
/// `n_f x w`. `None` when `c_lo <= 0` (the inequality then proves nothing).
pub fn observer_bounds(
    p: &DMatrix<f64>,
    s: &DMatrix<f64>,
    f: &DMatrix<f64>,
    mu: f64,
    l_lo: f64,
    l_hi: f64,
    eta_tilde: &[f64],
) -> Result<Option<ObserverBounds>> {
    let w = p.nrows();
    let q = p
        .clone()
        .cholesky()
        .ok_or_else(|| {
            crate::error::CoreError::numerical(
                "observer_bounds",
                "the Riccati solution P is not positive definite",
            )
        })?
        .inverse();
    let ftf = f.transpose() * f;
    let c_of = |l: f64| {
        let c = &q * &q + &ftf * (2.0 * mu * l - 1.0);
        (c.clone() + c.transpose()) * 0.5
    };
    let c_lo = eigenvalues(c_of(l_lo))?.min();
    if c_lo.is_nan() || c_lo <= 0.0 {
        return Ok(None);
    }
    let c_hi = eigenvalues(c_of(l_hi))?.max();
    let q_min = eigenvalues(q.clone())?.min();
    let s_f_norm = spectral_norm(s)? + mu * l_hi * spectral_norm(&(p * &ftf))?;
    // For a unit eigenvector x of P_k with eigenvalue pi: -1 = x^T (A^T P_k + P_k A) x =
    // 2 pi x^T A x >= -2 pi |A|, so pi >= 1 / (2 |A|); |A_k| <= |S| + mu l_hi |P F^T F|.
    let lambda_min_pf_lower = (q_min / c_hi).max(0.5 / s_f_norm);
    let mut quad = 0.0;
    for e in eta_tilde.chunks_exact(w) {
        for a in 0..w {
            for b in 0..w {
                quad += e[a] * q[(a, b)] * e[b];
            }
        }
    }
    Ok(Some(ObserverBounds {
        c_lo,
        c_hi,
        lambda_min_pf_lower,
        v2_upper: quad / c_lo,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems::seed_leader;
    use bearing_linalg::lyapunov::solve_continuous_lyapunov;

    #[test]
    fn every_block_lies_between_the_bounds() {
        // The law behind the bounds: Q / c_hi <= P(l) <= Q / c_lo in the Loewner order for
        // every l in [l_lo, l_hi], with P(l) solved directly.
        let leader = seed_leader();
        let p = leader.riccati().unwrap().p;
        let (s, f) = (leader.s(), leader.f());
        let q = p.clone().try_inverse().unwrap();
        for (mu, l_lo, l_hi) in [(1.0, 0.6, 5.0), (2.0, 0.3, 12.0), (10.0, 0.06, 9.0)] {
            let b = observer_bounds(&p, s, f, mu, l_lo, l_hi, &[0.0; 3])
                .unwrap()
                .expect("gain condition holds");
            for k in 0..=40 {
                let l = l_lo + (l_hi - l_lo) * k as f64 / 40.0;
                let a = s - &p * f.transpose() * f * (mu * l);
                let pk = solve_continuous_lyapunov(&a, &DMatrix::identity(3, 3)).unwrap();
                let below = (&pk - &q / b.c_hi).symmetric_eigenvalues().min();
                let above = (&q / b.c_lo - &pk).symmetric_eigenvalues().min();
                assert!(below >= -1e-10 && above >= -1e-10, "l {l}: {below} {above}");
                let pk_min = pk.symmetric_eigenvalues().min();
                assert!(b.lambda_min_pf_lower <= pk_min * (1.0 + 1e-12), "l {l}");
            }
        }
    }

    #[test]
    fn no_bound_exactly_when_c_lo_is_not_positive() {
        let leader = seed_leader();
        let p = leader.riccati().unwrap().p;
        let q = p.clone().try_inverse().unwrap();
        let ftf = leader.f().transpose() * leader.f();
        for (mu, l_lo) in [(1.0, 1e-3), (0.01, 0.01), (1.0, 0.5), (3.0, 0.2)] {
            let c = &q * &q + &ftf * (2.0 * mu * l_lo - 1.0);
            let c_min = ((&c + c.transpose()) * 0.5).symmetric_eigenvalues().min();
            let b = observer_bounds(&p, leader.s(), leader.f(), mu, l_lo, 5.0, &[0.0; 3]).unwrap();
            assert_eq!(b.is_some(), c_min > 0.0, "mu {mu} l_lo {l_lo}: {c_min}");
        }
    }
}
