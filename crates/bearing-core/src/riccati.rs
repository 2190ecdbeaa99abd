//! The observer's filter Riccati equation `P S^T + S P - P F^T F P + I = 0` and its detectability test.

use nalgebra::{Complex, DMatrix, SVD};

use crate::error::{CoreError, Result};
use crate::lyapunov::{eigenvalues, ensure_finite, solve_continuous_lyapunov, spectral_abscissa};

/// Bound on Newton steps of the sign iteration; it converges quadratically once it is close,
/// and determinant scaling gets it close in a handful of steps for any reasonable problem.
const MAX_SIGN_ITERATIONS: usize = 100;
/// Largest accepted `||residual||_F / max(1, ||P||_F)`.
const RESIDUAL_TOLERANCE: f64 = 1e-8;
/// Bound on Newton–Kleinman steps after the sign function; one usually reaches rounding level.
const MAX_POLISH_STEPS: usize = 50;

/// The stabilizing solution of `P S^T + S P - P F^T F P + I = 0`, with the numbers that
/// certify it.
#[derive(Debug, Clone)]
pub struct RiccatiSolution {
    /// The symmetric positive definite solution `P` (w x w); the observer gain is `P F^T`.
    pub p: DMatrix<f64>,
    /// `||P S^T + S P - P F^T F P + I||_F / max(1, ||P||_F)`.
    pub residual: f64,
    /// Largest real part of the eigenvalues of `S^T - F^T F P` (equivalently of
    /// `S - P F^T F`); negative, since `P` is the stabilizing solution.
    pub closed_loop_abscissa: f64,
    /// Newton steps the matrix sign iteration took (the polishing steps are not counted).
    pub iterations: usize,
}

/// Solves the paper's Riccati equation `P S^T + S P - P F^T F P + I = 0` for the symmetric
/// positive definite `P` that makes `S - P F^T F` Hurwitz.
///
/// `S` is the leader's `w x w` system matrix and `F` its `d x w` output matrix. Such a `P`
/// exists exactly when `(S, F)` is detectable (Kucera 1972, Theorem 3), which is checked
/// first. The equation is the control CARE `A^T P + P A - P B B^T P + Q = 0` with `A = S^T`,
/// `B = F^T`, `Q = I`; it is solved with the matrix sign function of its Hamiltonian
/// (Newton iteration with determinant scaling), the stable invariant subspace by least
/// squares, and Newton–Kleinman steps (each a Lyapunov solve) for as long as they reduce the
/// residual. The answer is verified before it is
/// returned: finite, symmetric, positive definite, residual below `1e-8`, and
/// `S^T - F^T F P` Hurwitz.
///
/// # Errors
///
/// * [`CoreError::InvalidInput`] (fields `S`, `F`) if `S` is empty or not square, `F` has no
///   rows or not `w` columns, or an entry is NaN or infinite.
/// * [`CoreError::Riccati`] if `(S, F)` is not detectable (the message names the unstable,
///   unobservable eigenvalue of `S`) or the computed `P` fails a check.
/// * [`CoreError::Numerical`] if an eigenvalue, sign or Lyapunov computation breaks down.
pub fn solve_riccati(s: &DMatrix<f64>, f: &DMatrix<f64>) -> Result<RiccatiSolution> {
    validate(s, f)?;
    if let Some(mode) = unstable_unobservable_mode(s, f)? {
        return Err(CoreError::Riccati {
            message: format!(
                "(S, F) is not detectable: the mode lambda = {} of S is unstable and \
                 unobservable through F",
                format_complex(mode)
            ),
        });
    }

    let w = s.nrows();
    let a = s.transpose();
    let g = f.tr_mul(f);
    let hamiltonian = hamiltonian(&a, &g);
    let (sign, iterations) = matrix_sign(&hamiltonian)?;
    let mut p = stable_subspace_solution(&sign, w)?;

    // Newton–Kleinman steps are exact Newton on the Riccati operator: from the sign
    // function's answer one step usually reaches rounding level. Near-undetectable pairs make
    // the sign function inaccurate; from a stabilizing start Newton still converges, and
    // monotonically (each iterate after the first bounds P from above), but not at once, and
    // the residual may rise before it falls; so keep stepping until it stalls twice.
    let mut best = riccati_residual(s, &g, &p);
    let mut current = p.clone();
    let mut stalls = 0;
    for _ in 0..MAX_POLISH_STEPS {
        // Failure means the iterate was far off; the checks below judge what we have.
        let Ok(next) = kleinman_step(&a, &g, &current) else {
            break;
        };
        let res = riccati_residual(s, &g, &next);
        if !res.is_finite() {
            break;
        }
        if res < best {
            best = res;
            p.copy_from(&next);
            stalls = 0;
        } else {
            stalls += 1;
            if stalls == 2 {
                break;
            }
        }
        current = next;
    }

    let solution = RiccatiSolution {
        closed_loop_abscissa: spectral_abscissa(&(&a - &g * &p)),
        p,
        residual: best,
        iterations,
    };
    verify(&solution)?;
    Ok(solution)
}

/// Whether `(S, F)` is detectable, by the Popov–Belevitch–Hautus test.
///
/// For every eigenvalue `lambda` of `S` with `Re(lambda) >= 0`, `(S, F)` is detectable only if
/// `[lambda I - S; F]` has full column rank `w`. The rank is read from the singular values of
/// that complex matrix, with `F` first rescaled to the Frobenius norm of `S` so that the
/// answer does not depend on the units of either: a singular value below
/// `sqrt(eps) * ||S||_F` counts as zero, and a real part above `-sqrt(eps) * ||S||_F` counts
/// as `>= 0`, because computed eigenvalues of defective matrices err by about that much.
///
/// Returns `(true, None)` when detectable, and `(false, Some((re, im)))` with an offending
/// eigenvalue otherwise (of a complex pair, the one with `im > 0`). Returns `(false, None)`
/// when the question cannot be answered: shapes that [`solve_riccati`] would refuse,
/// non-finite entries, or an eigenvalue or SVD computation that does not converge.
pub fn is_detectable(s: &DMatrix<f64>, f: &DMatrix<f64>) -> (bool, Option<(f64, f64)>) {
    if validate(s, f).is_err() {
        return (false, None);
    }
    match unstable_unobservable_mode(s, f) {
        Ok(None) => (true, None),
        Ok(Some(mode)) => (false, Some((mode.re, mode.im))),
        Err(_) => (false, None),
    }
}

/// Refuses shapes and entries the Riccati equation cannot take.
fn validate(s: &DMatrix<f64>, f: &DMatrix<f64>) -> Result<()> {
    let w = s.nrows();
    if w == 0 || s.ncols() != w {
        return Err(CoreError::invalid(
            "S",
            format!(
                "has shape {}x{}; expected a non-empty square w x w matrix",
                s.nrows(),
                s.ncols()
            ),
        ));
    }
    if f.nrows() == 0 || f.ncols() != w {
        return Err(CoreError::invalid(
            "F",
            format!(
                "has shape {}x{}; expected d x {w} with d >= 1 (w = {w} is the size of S)",
                f.nrows(),
                f.ncols()
            ),
        ));
    }
    ensure_finite("S", s)?;
    ensure_finite("F", f)
}

/// An eigenvalue of `S` that is not asymptotically stable and not observable through `F`,
/// if there is one (the one with the largest real part, upper half-plane for a pair).
fn unstable_unobservable_mode(s: &DMatrix<f64>, f: &DMatrix<f64>) -> Result<Option<Complex<f64>>> {
    let w = s.nrows();
    let eig = eigenvalues(s).ok_or_else(|| {
        CoreError::numerical(
            "is_detectable",
            "the eigenvalues of S could not be computed (QR iteration did not converge)",
        )
    })?;
    let root_eps = f64::EPSILON.sqrt();
    let s_norm = s.norm();
    let re_tol = root_eps * s_norm;
    // Observability does not change when S or F is scaled, so neither should the test: F is
    // rescaled to the norm of S before ranks are compared against one yardstick.
    let yardstick = if s_norm > 0.0 { s_norm } else { 1.0 };
    let f_norm = f.norm();
    let f_scaled = if f_norm > 0.0 {
        f * (yardstick / f_norm)
    } else {
        f.clone()
    };
    let rank_tol = root_eps * yardstick;

    let mut offending: Option<Complex<f64>> = None;
    for &lambda in &eig {
        if lambda.re < -re_tol {
            continue;
        }
        // [lambda I - S; F], complex (w + d) x w.
        let pbh = DMatrix::from_fn(w + f.nrows(), w, |i, j| {
            if i < w {
                let diag = if i == j {
                    lambda
                } else {
                    Complex::new(0.0, 0.0)
                };
                diag - Complex::new(s[(i, j)], 0.0)
            } else {
                Complex::new(f_scaled[(i - w, j)], 0.0)
            }
        });
        let svd =
            SVD::try_new(pbh, false, false, f64::EPSILON, 1000 * (w + 1)).ok_or_else(|| {
                CoreError::numerical(
                    "is_detectable",
                    "the SVD of the PBH matrix [lambda I - S; F] did not converge",
                )
            })?;
        let sigma_min = svd
            .singular_values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if sigma_min <= rank_tol {
            let candidate = Complex::new(lambda.re, lambda.im.abs());
            if offending.is_none_or(|o| candidate.re > o.re) {
                offending = Some(candidate);
            }
        }
    }
    Ok(offending)
}

/// `0.000+1.571i`, with rounding noise shown as zero rather than `-0.000`.
fn format_complex(z: Complex<f64>) -> String {
    let snap = |v: f64| if v.abs() < 5e-4 { 0.0 } else { v };
    format!("{:.3}{:+.3}i", snap(z.re), snap(z.im))
}

/// `H = [[A, -G], [-I, -A^T]]` with `G = B B^T`, whose stable invariant subspace is
/// `span [I; P]` for the stabilizing `P`.
fn hamiltonian(a: &DMatrix<f64>, g: &DMatrix<f64>) -> DMatrix<f64> {
    let w = a.nrows();
    let mut h = DMatrix::zeros(2 * w, 2 * w);
    h.view_mut((0, 0), (w, w)).copy_from(a);
    h.view_mut((0, w), (w, w)).copy_from(&(-g));
    h.view_mut((w, 0), (w, w)).fill_with_identity();
    h.view_mut((w, 0), (w, w)).neg_mut();
    h.view_mut((w, w), (w, w)).copy_from(&(-a.transpose()));
    h
}

/// `sign(H)` by Newton's iteration `Z <- (c Z + (c Z)^{-1}) / 2`, with the returned count of
/// steps.
///
/// Determinant scaling `c = |det Z|^{-1/n}` moves all eigenvalues towards the unit circle,
/// which removes the long linear phase the plain iteration has for eigenvalues far from
/// `±1`; it is dropped once close, where it would spoil quadratic convergence.
fn matrix_sign(h: &DMatrix<f64>) -> Result<(DMatrix<f64>, usize)> {
    const ROUTINE: &str = "solve_riccati (matrix sign iteration)";
    let n = h.nrows();
    let mut z = h.clone();
    let mut scaling = true;
    let mut previous_change = f64::INFINITY;
    for iteration in 1..=MAX_SIGN_ITERATIONS {
        let lu = z.clone().lu();
        let z_inv = lu.try_inverse().ok_or_else(|| {
            CoreError::numerical(
                ROUTINE,
                "an iterate became singular; the Hamiltonian has an eigenvalue on the \
                 imaginary axis",
            )
        })?;
        let c = if scaling {
            // log|det Z| from the LU diagonal: the determinant itself overflows easily.
            let log_det: f64 = lu.u().diagonal().iter().map(|u| u.abs().ln()).sum();
            (-log_det / n as f64).exp()
        } else {
            1.0
        };
        let next = (&z * c + z_inv / c) * 0.5;
        if next.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::numerical(
                ROUTINE,
                "the iterates overflowed; the Hamiltonian is too close to having an \
                 eigenvalue on the imaginary axis",
            ));
        }
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if change < 1e-2 {
            scaling = false;
        }
        // Quadratic convergence: once the change stops shrinking, rounding has taken over.
        if change <= 1e-13 || (change < 1e-6 && change >= previous_change) {
            return Ok((z, iteration));
        }
        previous_change = change;
    }
    Err(CoreError::numerical(
        ROUTINE,
        format!(
            "no convergence within {MAX_SIGN_ITERATIONS} Newton steps; the Hamiltonian has \
             eigenvalues on or near the imaginary axis"
        ),
    ))
}

/// `P` from `W = sign(H)`: `(W + I) [I; P] = 0`, i.e. the overdetermined
/// `[W12; W22 + I] P = -[W11 + I; W21]`, solved by least squares (QR) and symmetrised.
fn stable_subspace_solution(sign: &DMatrix<f64>, w: usize) -> Result<DMatrix<f64>> {
    let mut shifted = sign + DMatrix::<f64>::identity(2 * w, 2 * w);
    let lhs = shifted.columns(w, w).clone_owned();
    shifted.neg_mut();
    let rhs = shifted.columns(0, w).clone_owned();
    let qr = lhs.qr();
    let p = qr
        .r()
        .solve_upper_triangular(&qr.q().tr_mul(&rhs))
        .ok_or_else(|| {
            CoreError::numerical(
                "solve_riccati (stable subspace)",
                "[W12; W22 + I] is rank deficient; the stable invariant subspace of the \
                 Hamiltonian is not a graph [I; P]",
            )
        })?;
    Ok((&p + p.transpose()) * 0.5)
}

/// One Newton–Kleinman step: `X` with `A_c^T X + X A_c + I + P G P = 0`, `A_c = A - G P`.
fn kleinman_step(a: &DMatrix<f64>, g: &DMatrix<f64>, p: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let w = a.nrows();
    let closed = a - g * p;
    let q = DMatrix::<f64>::identity(w, w) + p * g * p;
    let x = solve_continuous_lyapunov(&closed, &q)?;
    // Exact symmetry is part of the contract of RiccatiSolution::p.
    Ok((&x + x.transpose()) * 0.5)
}

/// `||P S^T + S P - P G P + I||_F / max(1, ||P||_F)` with `G = F^T F`.
fn riccati_residual(s: &DMatrix<f64>, g: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let w = s.nrows();
    let res = p * s.transpose() + s * p - p * g * p + DMatrix::<f64>::identity(w, w);
    res.norm() / p.norm().max(1.0)
}

/// Refuses an answer that is not the stabilizing solution, saying which check failed.
fn verify(solution: &RiccatiSolution) -> Result<()> {
    let p = &solution.p;
    let fail = |message: String| Err(CoreError::Riccati { message });
    if p.iter().any(|v| !v.is_finite()) {
        return fail("the computed P has non-finite entries".into());
    }
    if p != &p.transpose() {
        return fail("the computed P is not symmetric".into());
    }
    if p.clone().cholesky().is_none() {
        let min_eig = p.symmetric_eigenvalues().min();
        return fail(format!(
            "the computed P is not positive definite (smallest eigenvalue {min_eig:e})"
        ));
    }
    // Written so that NaN fails too.
    if solution.residual.is_nan() || solution.residual >= RESIDUAL_TOLERANCE {
        return fail(format!(
            "the residual {:e} of the computed P exceeds {RESIDUAL_TOLERANCE:e} \
             (||P||_F = {:e}); (S, F) is too close to undetectable for this precision",
            solution.residual,
            p.norm()
        ));
    }
    if solution.closed_loop_abscissa.is_nan() || solution.closed_loop_abscissa >= 0.0 {
        return fail(format!(
            "S^T - F^T F P is not Hurwitz (spectral abscissa {:e}); P is not the stabilizing \
             solution",
            solution.closed_loop_abscissa
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lyapunov::is_hurwitz;
    use std::f64::consts::{FRAC_PI_2, PI, SQRT_2};

    /// Small deterministic xorshift generator in [-1, 1).
    struct XorShift(u64);

    impl XorShift {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }

        fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
            DMatrix::from_fn(r, c, |_, _| self.next())
        }

        fn below(&mut self, n: usize) -> usize {
            (((self.next() + 1.0) * 0.5 * n as f64) as usize).min(n - 1)
        }
    }

    fn m(r: usize, c: usize, rows: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, rows)
    }

    fn rel_diff(x: &DMatrix<f64>, exact: &DMatrix<f64>) -> f64 {
        (x - exact).norm() / exact.norm()
    }

    /// The residual (as `riccati_residual` normalises it) that rounding alone leaves when the
    /// three terms are formed in floating point: below it, polishing cannot help.
    fn rounding_floor(s: &DMatrix<f64>, g: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
        let p_norm = p.norm();
        let terms =
            2.0 * s.norm() * p_norm + p_norm * p_norm * g.norm() + (s.nrows() as f64).sqrt();
        4.0 * f64::EPSILON * terms / p_norm.max(1.0)
    }

    fn seed_pair() -> (DMatrix<f64>, DMatrix<f64>) {
        let w = FRAC_PI_2;
        let s = m(3, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, w, 0.0, -w, 0.0]);
        let f = m(2, 3, &[0.6, 0.0, 0.0, 0.3, 0.3, 0.0]);
        (s, f)
    }

    /// Everything a caller may rely on, checked from scratch rather than through `verify`.
    fn assert_stabilizing(s: &DMatrix<f64>, f: &DMatrix<f64>, sol: &RiccatiSolution, tol: f64) {
        let p = &sol.p;
        let w = s.nrows();
        let res = p * s.transpose() + s * p - p * f.tr_mul(f) * p + DMatrix::identity(w, w);
        let residual = res.norm() / p.norm().max(1.0);
        assert!(residual < tol, "residual {residual:e} >= {tol:e}");
        assert!((residual - sol.residual).abs() <= 1e-3 * residual.max(1e-300) + 1e-300);
        assert_eq!(p, &p.transpose());
        assert!(
            p.symmetric_eigenvalues().min() > 0.0,
            "P not positive definite"
        );
        let closed = s.transpose() - f.tr_mul(f) * p;
        assert!(is_hurwitz(&closed));
        assert!(sol.closed_loop_abscissa < 0.0);
        assert!(sol.iterations >= 1 && sol.iterations <= MAX_SIGN_ITERATIONS);
        // At rounding level: within a small multiple of what forming the products leaves.
        let floor = rounding_floor(s, &f.tr_mul(f), p);
        assert!(
            sol.residual <= 16.0 * floor,
            "residual {residual:e}, floor {floor:e}"
        );
    }

    /// Independent truth for the seed: the filter Riccati differential equation
    /// `dP/dt = S P + P S^T - P F^T F P + I` from `P(0) = 0` converges to the stabilizing
    /// solution when `(S, F)` is detectable (it is the Kalman filter's error covariance).
    /// Integrated by RK4 until the right-hand side vanishes to rounding.
    fn riccati_flow_limit(s: &DMatrix<f64>, f: &DMatrix<f64>) -> DMatrix<f64> {
        let w = s.nrows();
        let g = f.tr_mul(f);
        let rhs = |p: &DMatrix<f64>| -> DMatrix<f64> {
            s * p + p * s.transpose() - p * &g * p + DMatrix::identity(w, w)
        };
        let dt = 0.05;
        let mut p = DMatrix::zeros(w, w);
        for _ in 0..100_000 {
            let k1 = rhs(&p);
            if k1.norm() < 1e-13 * (1.0 + p.norm()) {
                return p;
            }
            let k2 = rhs(&(&p + &k1 * (dt / 2.0)));
            let k3 = rhs(&(&p + &k2 * (dt / 2.0)));
            let k4 = rhs(&(&p + &k3 * dt));
            p += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
        panic!("Riccati flow did not settle");
    }

    /// The general CARE `A^T X + X A - X B R^{-1} B^T X + Q = 0` (Q, R positive definite)
    /// through our filter form: with `Q = M^T M`, `R = L L^T`, `Y = M^{-T} X M^{-1}` solves
    /// ours with `S = (M A M^{-1})^T`, `F = (M B L^{-T})^T`.
    fn care_via_filter_form(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        r: &DMatrix<f64>,
        q: &DMatrix<f64>,
    ) -> DMatrix<f64> {
        let m_factor = q.clone().cholesky().unwrap().l().transpose();
        let m_inv = m_factor.clone().try_inverse().unwrap();
        let l_inv = r.clone().cholesky().unwrap().l().try_inverse().unwrap();
        let s = (&m_factor * a * &m_inv).transpose();
        let f = (&m_factor * b * l_inv.transpose()).transpose();
        let sol = solve_riccati(&s, &f).unwrap();
        assert_stabilizing(&s, &f, &sol, 1e-12);
        m_factor.transpose() * sol.p * m_factor
    }

    #[test]
    fn seed_pair_matches_the_riccati_flow() {
        let (s, f) = seed_pair();
        assert_eq!(is_detectable(&s, &f), (true, None));
        let sol = solve_riccati(&s, &f).unwrap();
        assert_stabilizing(&s, &f, &sol, 1e-12);
        let limit = riccati_flow_limit(&s, &f);
        let diff = rel_diff(&sol.p, &limit);
        assert!(
            diff < 1e-10,
            "sign-function P and Riccati-flow P differ by {diff:e}"
        );
        eprintln!(
            "seed: residual {:e}, abscissa {}, {} sign steps, |P - flow|/|P| {diff:e}\nP = {}",
            sol.residual, sol.closed_loop_abscissa, sol.iterations, sol.p
        );
    }

    #[test]
    fn scalar_closed_form() {
        // w = 1: 2 a p - b^2 p^2 + 1 = 0 has roots (a ± r) / b^2 with r = sqrt(a^2 + b^2); the
        // positive one, (a + r) / b^2 = 1 / (r - a), leaves a - b^2 p = -r < 0. Each form is
        // evaluated where it does not cancel; the second needs no b != 0, and for b = 0 and
        // a < 0 it is the Lyapunov value -1 / (2 a).
        for &a in &[-3.0, -1e-3, 0.0, 0.5, 2.0, 40.0] {
            for &b in &[0.1, 1.0, 3.0, -2.0] {
                let sol = solve_riccati(&m(1, 1, &[a]), &m(1, 1, &[b])).unwrap();
                let r = f64::hypot(a, b);
                let exact = if a > 0.0 {
                    (a + r) / (b * b)
                } else {
                    1.0 / (r - a)
                };
                let p = sol.p[(0, 0)];
                assert!(
                    (p - exact).abs() <= 1e-13 * exact,
                    "a={a} b={b}: {p} vs {exact}"
                );
                assert!((sol.closed_loop_abscissa + r).abs() <= 1e-12 * r);
            }
        }
        let sol = solve_riccati(&m(1, 1, &[-2.0]), &m(1, 1, &[0.0])).unwrap();
        assert!((sol.p[(0, 0)] - 0.25).abs() < 1e-15);
    }

    #[test]
    fn carex_9_double_integrator() {
        // CAREX Example 9 (Benner, Laub, Mehrmann 1995): A = [[0, d], [0, 0]], B = [0; 1],
        // R = 1, Q = I; X = [[s/d, 1], [1, s]] with s = sqrt(1 + 2d). Q = R = I already, so
        // S = A^T and F = B^T.
        for &d in &[1.0, 10.0, 100.0, 1e4] {
            let s = m(2, 2, &[0.0, 0.0, d, 0.0]);
            let f = m(1, 2, &[0.0, 1.0]);
            let sq = (1.0 + 2.0 * d).sqrt();
            let exact = m(2, 2, &[sq / d, 1.0, 1.0, sq]);
            let sol = solve_riccati(&s, &f).unwrap();
            assert_stabilizing(&s, &f, &sol, 1e-12);
            let diff = rel_diff(&sol.p, &exact);
            assert!(diff < 1e-10, "d={d}: {diff:e}");
            eprintln!(
                "CAREX 9, d={d}: residual {:e}, |P-X|/|X| {diff:e}",
                sol.residual
            );
        }
    }

    #[test]
    fn carex_12_reflected_diagonal() {
        // CAREX Example 12: C = I - (2/3) 1 1^T (symmetric and orthogonal),
        // A = d C diag(1, 2, 3) C, G = I / d (B = I, R = d I), Q = C diag(1/d, 1, d) C,
        // X = C diag(d^2 + sqrt(1 + d^4), 2 d^2 + sqrt(d + 4 d^4), 3 d^2 + d sqrt(1 + 9 d^2)) C.
        let c = DMatrix::<f64>::identity(3, 3) - DMatrix::from_element(3, 3, 2.0 / 3.0);
        for &d in &[1.0, 10.0] {
            let dd = d * d;
            let a = &c * DMatrix::from_diagonal(&nalgebra::dvector![1.0, 2.0, 3.0]) * &c * d;
            let q = &c * DMatrix::from_diagonal(&nalgebra::dvector![1.0 / d, 1.0, d]) * &c;
            let q = (&q + q.transpose()) * 0.5;
            let x = nalgebra::dvector![
                dd + (1.0 + dd * dd).sqrt(),
                2.0 * dd + (d + 4.0 * dd * dd).sqrt(),
                3.0 * dd + d * (1.0 + 9.0 * dd).sqrt()
            ];
            let exact = &c * DMatrix::from_diagonal(&x) * &c;
            let eye = DMatrix::<f64>::identity(3, 3);
            let got = care_via_filter_form(&a, &eye, &(&eye * d), &q);
            let diff = rel_diff(&got, &exact);
            assert!(diff < 1e-10, "d={d}: {diff:e}");
            eprintln!("CAREX 12, d={d}: |X-exact|/|X| {diff:e}");
        }
    }

    #[test]
    fn carex_16_circulant() {
        // CAREX Example 16: A = circulant tridiagonal (-2 on the diagonal, 1 beside it,
        // wrapping), G = Q = I. A is symmetric with Fourier eigenvectors and eigenvalues
        // l_k = -2 + 2 cos(2 pi k / n), so X is circulant with eigenvalues
        // l_k + sqrt(l_k^2 + 1) (the scalar case with b = 1).
        let n = 8;
        let mut a = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            a[(i, i)] = -2.0;
            a[(i, (i + 1) % n)] = 1.0;
            a[((i + 1) % n, i)] = 1.0;
        }
        let su: Vec<f64> = (0..n)
            .map(|k| {
                let l = -2.0 + 2.0 * (2.0 * PI * k as f64 / n as f64).cos();
                l + (l * l + 1.0).sqrt()
            })
            .collect();
        let exact = DMatrix::from_fn(n, n, |i, j| {
            let shift = i as f64 - j as f64;
            su.iter()
                .enumerate()
                .map(|(k, x)| x * (2.0 * PI * shift * k as f64 / n as f64).cos())
                .sum::<f64>()
                / n as f64
        });
        let f = DMatrix::identity(n, n);
        let sol = solve_riccati(&a.transpose(), &f).unwrap();
        assert_stabilizing(&a.transpose(), &f, &sol, 1e-12);
        let diff = rel_diff(&sol.p, &exact);
        assert!(diff < 1e-10, "{diff:e}");
        eprintln!(
            "CAREX 16, n={n}: residual {:e}, |P-X|/|X| {diff:e}",
            sol.residual
        );
    }

    #[test]
    fn carex_1_and_10_through_the_transformation() {
        // CAREX Example 1: A = [[0, 1], [0, 0]], B = [0; 1], R = 1, Q = diag(1, 2);
        // X = [[2, 1], [1, 2]].
        let got = care_via_filter_form(
            &m(2, 2, &[0.0, 1.0, 0.0, 0.0]),
            &m(2, 1, &[0.0, 1.0]),
            &m(1, 1, &[1.0]),
            &m(2, 2, &[1.0, 0.0, 0.0, 2.0]),
        );
        let exact = m(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        assert!(rel_diff(&got, &exact) < 1e-10, "{got}");
        // CAREX Example 10: A = [[d + 1, 1], [1, d + 1]], B = R = I, Q = d^2 I;
        // x1 = (2 (d + 1) + sqrt(2 (d + 1)^2 + 2) + sqrt(2) d) / 2, x2 = x1 / (x1 - d - 1).
        for &d in &[0.5, 0.1, 1e-3] {
            let d1 = d + 1.0;
            let eye = DMatrix::<f64>::identity(2, 2);
            let got =
                care_via_filter_form(&m(2, 2, &[d1, 1.0, 1.0, d1]), &eye, &eye, &(&eye * (d * d)));
            let x1 = (2.0 * d1 + (2.0 * d1 * d1 + 2.0).sqrt() + SQRT_2 * d) / 2.0;
            let x2 = x1 / (x1 - d1);
            let exact = m(2, 2, &[x1, x2, x2, x1]);
            let diff = rel_diff(&got, &exact);
            assert!(diff < 1e-10, "d={d}: {diff:e}");
        }
    }

    #[test]
    fn diagonal_detectable_but_unobservable() {
        // S = diag(-1, 0), F = [0, 1]: the unobservable mode -1 is stable. Entry by entry:
        // -2 p11 - p12^2 + 1 = 0, -p12 (1 + p22) = 0, 1 - p22^2 = 0, so P = diag(1/2, 1).
        let s = m(2, 2, &[-1.0, 0.0, 0.0, 0.0]);
        let f = m(1, 2, &[0.0, 1.0]);
        assert_eq!(is_detectable(&s, &f), (true, None));
        let sol = solve_riccati(&s, &f).unwrap();
        assert_stabilizing(&s, &f, &sol, 1e-12);
        assert!(rel_diff(&sol.p, &m(2, 2, &[0.5, 0.0, 0.0, 1.0])) < 1e-12);
    }

    #[test]
    fn random_detectable_pairs() {
        let mut rng = XorShift(0x2545_f491_4f6c_dd1d);
        let mut worst = 0.0_f64;
        let mut most_steps = 0;
        let mut worst_backward = 0.0_f64;
        let mut largest_p = 0.0_f64;
        for trial in 0..200 {
            let w = 1 + rng.below(10);
            let d = 1 + rng.below(3);
            let (s, f) = if trial % 2 == 0 || w == 1 {
                // Generic: observable with probability one, unstable modes included.
                (rng.matrix(w, w) * 2.0, rng.matrix(d, w))
            } else {
                // Detectable but not observable: a stable block that neither the output nor
                // the observed block sees, hidden by a random change of coordinates.
                let wo = 1 + rng.below(w - 1);
                let wu = w - wo;
                let mut s = DMatrix::zeros(w, w);
                s.view_mut((0, 0), (wo, wo))
                    .copy_from(&(rng.matrix(wo, wo) * 2.0));
                s.view_mut((wo, 0), (wu, wo)).copy_from(&rng.matrix(wu, wo));
                let su = rng.matrix(wu, wu);
                let shift = spectral_abscissa(&su) + 0.2;
                s.view_mut((wo, wo), (wu, wu))
                    .copy_from(&(su - DMatrix::identity(wu, wu) * shift));
                let mut f = DMatrix::zeros(d, w);
                f.view_mut((0, 0), (d, wo)).copy_from(&rng.matrix(d, wo));
                let t = DMatrix::identity(w, w) + rng.matrix(w, w) * 0.3;
                let t_inv = t.clone().try_inverse().unwrap();
                (&t * s * &t_inv, f * t_inv)
            };
            assert!(is_detectable(&s, &f).0, "trial {trial}: {s} {f}");
            let sol = solve_riccati(&s, &f)
                .unwrap_or_else(|e| panic!("trial {trial} (w={w}, d={d}): {e}"));
            assert_stabilizing(&s, &f, &sol, 1e-9);
            worst = worst.max(sol.residual);
            // Rounding in the products alone leaves a residual of order
            // eps (||S|| ||P|| + ||P||^2 ||G||); relative to that the answer is at rounding
            // level even where P is huge because (S, F) is barely observable.
            let p_norm = sol.p.norm();
            let scale = 2.0 * s.norm() * p_norm + p_norm * p_norm * f.tr_mul(&f).norm() + 1.0;
            let backward = sol.residual * p_norm.max(1.0) / scale;
            assert!(
                backward < 1e-14,
                "trial {trial}: scaled residual {backward:e}"
            );
            worst_backward = worst_backward.max(backward);
            largest_p = largest_p.max(p_norm);
            most_steps = most_steps.max(sol.iterations);
        }
        eprintln!(
            "random pairs: worst residual {worst:e}, worst scaled residual {worst_backward:e}, \
             largest ||P|| {largest_p:e}, most sign steps {most_steps}"
        );
    }

    fn riccati_message(s: &DMatrix<f64>, f: &DMatrix<f64>) -> String {
        match solve_riccati(s, f).unwrap_err() {
            CoreError::Riccati { message } => message,
            other => panic!("expected a Riccati error, got {other:?}"),
        }
    }

    #[test]
    fn undetectable_pairs_name_the_mode() {
        // S = diag(1, 0), F = [0, 1]: the eigenvector e1 of lambda = 1 has F e1 = 0.
        let s = m(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        let f = m(1, 2, &[0.0, 1.0]);
        assert_eq!(is_detectable(&s, &f), (false, Some((1.0, 0.0))));
        let msg = riccati_message(&s, &f);
        assert!(msg.contains("not detectable"), "{msg}");
        assert!(msg.contains("lambda = 1.000+0.000i"), "{msg}");

        // The seed's S seen through its first coordinate only: the oscillator (+-i pi/2)
        // is invisible.
        let (s, _) = seed_pair();
        let f = m(1, 3, &[1.0, 0.0, 0.0]);
        let (ok, mode) = is_detectable(&s, &f);
        let (re, im) = mode.unwrap();
        assert!(!ok && re.abs() < 1e-12 && (im - FRAC_PI_2).abs() < 1e-12);
        let msg = riccati_message(&s, &f);
        assert!(msg.contains("lambda = 0.000+1.571i"), "{msg}");

        // A Jordan block at 0 observed through its top state only: [0 1] sees x2, which
        // x1 never drives.
        let s = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let f = m(1, 2, &[0.0, 1.0]);
        assert!(!is_detectable(&s, &f).0);
        assert!(riccati_message(&s, &f).contains("lambda = 0.000+0.000i"));
        // ...whereas [1 0] sees x1, whose derivative is x2: observable.
        let f = m(1, 2, &[1.0, 0.0]);
        assert_eq!(is_detectable(&s, &f), (true, None));
        assert_stabilizing(&s, &f, &solve_riccati(&s, &f).unwrap(), 1e-12);

        // Zero output matrix and a non-Hurwitz S.
        let s = m(2, 2, &[-1.0, 0.0, 0.0, 0.5]);
        assert!(riccati_message(&s, &DMatrix::zeros(1, 2)).contains("lambda = 0.500+0.000i"));
    }

    #[test]
    fn weakly_observable_seed_follows_the_small_gain_law() {
        // With F scaled by c -> 0, P = P0 / c + P1 + O(c) (the oscillator and the constant
        // mode are barely seen), so c P(c) converges at rate c. A sign function alone gets
        // this badly wrong (its Hamiltonian has eigenvalues within 1e-10 of the imaginary
        // axis); the Newton–Kleinman polish must still land on the stabilizing solution.
        let (s, f) = seed_pair();
        let scaled = |c: f64| {
            let fc = &f * c;
            let sol = solve_riccati(&s, &fc).unwrap();
            assert_stabilizing(&s, &fc, &sol, 1e-12);
            sol.p * c
        };
        let (p7, p9) = (scaled(1e-7), scaled(1e-9));
        let diff = rel_diff(&p9, &p7);
        assert!(
            diff < 1e-5,
            "c P(c) moved by {diff:e} between c = 1e-7 and 1e-9"
        );
    }

    #[test]
    fn structured_s_that_stalls_plain_qr() {
        // The 6 x 6 cyclic shift (x_{i+1}' = x_i) has the sixth roots of unity as eigenvalues
        // and traps nalgebra's unrestarted QR. Observed through x_1 it is observable: every
        // state reaches x_1 around the cycle.
        let n = 6;
        let mut s = DMatrix::zeros(n, n);
        for i in 0..n {
            s[((i + 1) % n, i)] = 1.0;
        }
        let mut f = DMatrix::zeros(1, n);
        f[(0, 0)] = 1.0;
        assert_eq!(is_detectable(&s, &f), (true, None));
        assert_stabilizing(&s, &f, &solve_riccati(&s, &f).unwrap(), 1e-12);
        // Observed through x_1 + x_2 + ... + x_6 instead, only the mode lambda = 1 (the
        // all-ones direction) is seen: the others, unstable or marginal, are not.
        let f = DMatrix::from_element(1, n, 1.0);
        let (ok, mode) = is_detectable(&s, &f);
        let (re, im) = mode.unwrap();
        assert!(!ok && (re - 0.5).abs() < 1e-9 && (im - 0.75_f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn bad_inputs_name_the_argument() {
        let (s, f) = seed_pair();
        let mut s_nan = s.clone();
        s_nan[(1, 2)] = f64::NAN;
        let mut f_inf = f.clone();
        f_inf[(0, 1)] = f64::INFINITY;
        let cases = [
            (DMatrix::zeros(3, 2), f.clone(), "S"),
            (DMatrix::zeros(0, 0), DMatrix::zeros(1, 0), "S"),
            (s.clone(), DMatrix::zeros(2, 2), "F"),
            (s.clone(), DMatrix::zeros(0, 3), "F"),
            (s_nan, f.clone(), "S"),
            (s.clone(), f_inf, "F"),
        ];
        for (s, f, name) in cases {
            assert_eq!(is_detectable(&s, &f), (false, None));
            match solve_riccati(&s, &f).unwrap_err() {
                CoreError::InvalidInput { field, message } => {
                    assert_eq!(field, name, "{message}")
                }
                other => panic!("expected InvalidInput for {name}, got {other:?}"),
            }
        }
    }
}
