//! The observer's filter Riccati equation `P S^T + S P - P F^T F P + I = 0` and its detectability test.

use nalgebra::{Complex, DMatrix, SVD};

use crate::error::{LinalgError, Result};
use crate::lyapunov::{
    eigenvalues, ensure_finite, max_qr_iterations, solve_continuous_lyapunov, spectral_abscissa,
};

/// Bound on Newton steps of the sign iteration; it converges quadratically once it is close,
/// and determinant scaling gets it close in a handful of steps for any reasonable problem.
pub const MAX_SIGN_ITERATIONS: usize = 100;
/// Largest accepted `||residual||_F / max(1, ||P||_F)`.
pub const RESIDUAL_TOLERANCE: f64 = 1e-8;
/// Bound on Newton–Kleinman steps after the sign function; one usually reaches rounding level.
pub const MAX_POLISH_STEPS: usize = 50;

/// Iteration bounds of [`solve_riccati_with`]. The default is what [`solve_riccati`] uses;
/// smaller bounds exist so that tests can force each bound to be hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RiccatiOptions {
    /// Newton steps of the matrix sign iteration; reaching it is a
    /// [`LinalgError::Numerical`] naming the bound and the last relative change.
    pub max_sign_iterations: usize,
    /// Newton–Kleinman polishing steps. Reaching it is not an error by itself: the answer
    /// is then judged by its residual like any other, and a refusal says that the bound was
    /// reached.
    pub max_polish_steps: usize,
}

impl Default for RiccatiOptions {
    fn default() -> Self {
        RiccatiOptions {
            max_sign_iterations: MAX_SIGN_ITERATIONS,
            max_polish_steps: MAX_POLISH_STEPS,
        }
    }
}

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
    /// Newton–Kleinman polishing steps taken (at most [`RiccatiOptions::max_polish_steps`]).
    pub polish_steps: usize,
    /// Whether polishing stopped at [`RiccatiOptions::max_polish_steps`] rather than because
    /// the residual stalled; the residual above is verified either way.
    pub polish_bound_hit: bool,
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
/// * [`LinalgError::InvalidInput`] (fields `S`, `F`) if `S` is empty or not square, `F` has no
///   rows or not `w` columns, or an entry is NaN or infinite.
/// * [`LinalgError::Riccati`] if `(S, F)` is not detectable (the message names the unstable,
///   unobservable eigenvalue of `S`) or the computed `P` fails a check.
/// * [`LinalgError::Numerical`] if an eigenvalue, sign or Lyapunov computation breaks down.
pub fn solve_riccati(s: &DMatrix<f64>, f: &DMatrix<f64>) -> Result<RiccatiSolution> {
    solve_riccati_with(s, f, &RiccatiOptions::default())
}

/// [`solve_riccati`] with explicit iteration bounds.
pub fn solve_riccati_with(
    s: &DMatrix<f64>,
    f: &DMatrix<f64>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    validate(s, f)?;
    if let Some(mode) = unstable_unobservable_mode(s, f)? {
        return Err(LinalgError::Riccati {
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
    let (sign, iterations) = matrix_sign(&hamiltonian, options.max_sign_iterations)?;
    let mut p = stable_subspace_solution(&sign, w)?;

    // Newton–Kleinman steps are exact Newton on the Riccati operator: from the sign
    // function's answer one step usually reaches rounding level. Near-undetectable pairs make
    // the sign function inaccurate; from a stabilizing start Newton still converges, and
    // monotonically (each iterate after the first bounds P from above), but not at once, and
    // the residual may rise before it falls; so keep stepping until it stalls twice.
    let mut best = riccati_residual(s, &g, &p);
    let mut current = p.clone();
    let mut stalls = 0;
    let mut polish_steps = 0;
    let mut polish_bound_hit = true;
    for _ in 0..options.max_polish_steps {
        polish_steps += 1;
        // Failure means the iterate was far off; the checks below judge what we have.
        let Ok(next) = kleinman_step(&a, &g, &current) else {
            polish_bound_hit = false;
            break;
        };
        let res = riccati_residual(s, &g, &next);
        if !res.is_finite() {
            polish_bound_hit = false;
            break;
        }
        if res < best {
            best = res;
            p.copy_from(&next);
            stalls = 0;
        } else {
            stalls += 1;
            if stalls == 2 {
                polish_bound_hit = false;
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
        polish_steps,
        polish_bound_hit,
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
        return Err(LinalgError::invalid(
            "S",
            format!(
                "has shape {}x{}; expected a non-empty square w x w matrix",
                s.nrows(),
                s.ncols()
            ),
        ));
    }
    if f.nrows() == 0 || f.ncols() != w {
        return Err(LinalgError::invalid(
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
        LinalgError::numerical(
            "is_detectable",
            format!(
                "the eigenvalues of S did not converge within {} QR sweeps (the iteration \
                 bound), even after orthogonal restarts",
                max_qr_iterations(w)
            ),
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
        let sweeps = 1000 * (w + 1);
        // Unordered: nalgebra's ordered SVD panics while sorting when an entry overflowed
        // to NaN (S with entries near f64::MAX), and only the least value is needed.
        let svd =
            SVD::try_new_unordered(pbh, false, false, f64::EPSILON, sweeps).ok_or_else(|| {
                LinalgError::numerical(
                    "is_detectable",
                    format!(
                        "the SVD of the PBH matrix [lambda I - S; F] did not converge within \
                     {sweeps} QR sweeps (the iteration bound)"
                    ),
                )
            })?;
        if svd.singular_values.iter().any(|v| !v.is_finite()) {
            return Err(LinalgError::numerical(
                "is_detectable",
                "the SVD of the PBH matrix [lambda I - S; F] overflowed; S or F has entries \
                 too large for double precision",
            ));
        }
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
fn matrix_sign(h: &DMatrix<f64>, max_iterations: usize) -> Result<(DMatrix<f64>, usize)> {
    const ROUTINE: &str = "solve_riccati (matrix sign iteration)";
    let n = h.nrows();
    let mut z = h.clone();
    let mut scaling = true;
    let mut previous_change = f64::INFINITY;
    for iteration in 1..=max_iterations {
        let lu = z.clone().lu();
        let z_inv = lu.try_inverse().ok_or_else(|| {
            LinalgError::numerical(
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
            return Err(LinalgError::numerical(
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
    Err(LinalgError::numerical(
        ROUTINE,
        format!(
            "no convergence within {max_iterations} Newton steps (the iteration bound); the \
             last relative change ||Z_k+1 - Z_k|| / ||Z_k+1|| was {previous_change:.3e}; the \
             Hamiltonian has eigenvalues on or near the imaginary axis"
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
            LinalgError::numerical(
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
    let fail = |message: String| Err(LinalgError::Riccati { message });
    if p.iter().any(|v| !v.is_finite()) {
        return fail("the computed P has non-finite entries".into());
    }
    if p != &p.transpose() {
        return fail("the computed P is not symmetric".into());
    }
    if p.clone().cholesky().is_none() {
        let min_eig =
            crate::spectral::symmetric_eigenvalues("solve_riccati (check of P)", p.clone())
                .map_or(f64::NAN, |e| e.min());
        return fail(format!(
            "the computed P is not positive definite (smallest eigenvalue {min_eig:e})"
        ));
    }
    // Written so that NaN fails too.
    if solution.residual.is_nan() || solution.residual >= RESIDUAL_TOLERANCE {
        let bound = if solution.polish_bound_hit {
            format!(
                " after {} Newton–Kleinman steps (the iteration bound)",
                solution.polish_steps
            )
        } else {
            format!(" after {} Newton–Kleinman steps", solution.polish_steps)
        };
        return fail(format!(
            "the residual {:e} of the computed P exceeds {RESIDUAL_TOLERANCE:e}{bound} \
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
mod tests;
