//! Continuous Lyapunov equations `A^T X + X A + Q = 0` and eigenvalue-based stability tests.

use nalgebra::{Complex, ComplexField, DMatrix, Dyn, Schur};

use crate::error::{LinalgError, Result};

const ROUTINE: &str = "solve_continuous_lyapunov";

/// Solves the continuous Lyapunov equation `A^T X + X A + Q = 0` for `X`.
///
/// The transpose sits on the *left* factor: this is the observability form used by
/// Newton–Kleinman steps for `A^T P + P A - P B B^T P + Q = 0`. For the controllability form
/// `A X + X A^T + Q = 0`, pass `A^T` as `a`. When `A` is Hurwitz,
/// `X = ∫_0^∞ exp(A^T t) Q exp(A t) dt`, so a symmetric positive (semi)definite `Q` gives a
/// symmetric positive (semi)definite `X`. `A` need not be Hurwitz: the solution exists and is
/// unique exactly when no two eigenvalues of `A` sum to zero (`A` and `-A` share no
/// eigenvalue). `Q` need not be symmetric; when it is, `X` is returned exactly symmetric.
///
/// Method: Bartels–Stewart on the complex Schur form `A = U T U^H`, which turns the equation
/// into `T^H Y + Y T + U^H Q U = 0`, solved entry by entry by substitution; then one step of
/// iterative refinement on the residual. Cost `O(w^3)`; meant for small dense `A`
/// (`w` up to a few hundred).
///
/// # Errors
///
/// * [`LinalgError::InvalidInput`] (fields `A`, `Q`) if `A` is empty or not square, `Q` does not
///   have the shape of `A`, or an entry is NaN or infinite.
/// * [`LinalgError::Numerical`] (routine `solve_continuous_lyapunov`) if `A` and `-A` share an
///   eigenvalue (the equation is singular), or the Schur decomposition does not converge.
pub fn solve_continuous_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(LinalgError::invalid(
            "A",
            format!(
                "has shape {}x{}; expected a non-empty square matrix",
                a.nrows(),
                a.ncols()
            ),
        ));
    }
    if q.shape() != a.shape() {
        return Err(LinalgError::invalid(
            "Q",
            format!(
                "has shape {}x{}; expected {n}x{n}, the shape of A",
                q.nrows(),
                q.ncols()
            ),
        ));
    }
    ensure_finite("A", a)?;
    ensure_finite("Q", q)?;

    let schur = ComplexSchur::new(a, max_qr_iterations(n))?;
    let mut x = schur.solve(q)?;
    // Substitution is backward stable, but one refinement step on the true residual removes
    // what rounding in the two unitary transformations left behind; keep it only if it helps.
    let r = lyapunov_residual(a, &x, q);
    let r_norm = r.norm();
    if r_norm > 0.0 {
        let refined = &x + schur.solve(&r)?;
        if lyapunov_residual(a, &refined, q).norm() < r_norm {
            x = refined;
        }
    }
    // The antisymmetric part of X solves the equation with the antisymmetric part of Q, so
    // for symmetric Q it is pure rounding and dropping it cannot increase the residual.
    if is_symmetric(q) {
        x = (&x + x.transpose()) * 0.5;
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::numerical(
            ROUTINE,
            "the solution overflowed; A and -A nearly share an eigenvalue",
        ));
    }
    Ok(x)
}

/// Whether every eigenvalue of the square matrix `a` has a strictly negative real part.
///
/// Returns `false` for a non-square matrix, a matrix with a NaN or infinite entry, or one
/// whose eigenvalues cannot be computed; an empty matrix is (vacuously) Hurwitz.
pub fn is_hurwitz(a: &DMatrix<f64>) -> bool {
    spectral_abscissa(a) < 0.0
}

/// The spectral abscissa of the square matrix `a`: the largest real part of its eigenvalues.
///
/// Returns `-inf` for an empty matrix and NaN for a non-square matrix, a matrix with a NaN or
/// infinite entry, or one whose eigenvalues cannot be computed (so that `< 0.0` is false).
pub fn spectral_abscissa(a: &DMatrix<f64>) -> f64 {
    match eigenvalues(a) {
        Some(eig) => eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max),
        None => f64::NAN,
    }
}

/// The (complex) eigenvalues of a real square matrix, from its real Schur form.
///
/// `None` if `a` is not square, has a non-finite entry, or the QR iteration exceeds its
/// bound: nalgebra's unbounded variant can loop forever, and no caller may hang.
pub fn eigenvalues(a: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = a.nrows();
    if a.ncols() != n || a.iter().any(|v| !v.is_finite()) {
        return None;
    }
    if n == 0 {
        return Some(Vec::new());
    }
    // Eigenvalues are invariant under the similarity a retry may apply.
    schur_retrying(a).map(|r| r.schur.complex_eigenvalues().iter().copied().collect())
}

/// Refuses a matrix with a NaN or infinite entry, naming the first one.
pub fn ensure_finite(field: &str, m: &DMatrix<f64>) -> Result<()> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(LinalgError::invalid(
                    field,
                    format!("entry ({i}, {j}) is {v}; expected a finite number"),
                ));
            }
        }
    }
    Ok(())
}

/// Generous bound on total QR sweeps: a few per eigenvalue is typical.
pub fn max_qr_iterations(n: usize) -> usize {
    100 * n.max(10)
}

/// Schur decomposition with a bounded number of QR sweeps, retried on orthogonally similar
/// copies `Q A Q^T` when the sweeps stall.
///
/// nalgebra's shifted QR has no exceptional shifts, so structured matrices can trap it
/// forever (the 6 x 6 cyclic permutation does); a fixed pseudo-random orthogonal similarity
/// keeps the spectrum and the conditioning but breaks the structure.
fn schur_retrying<T>(a: &DMatrix<T>) -> Option<RestartedSchur<T>>
where
    T: ComplexField<RealField = f64>,
{
    schur_retrying_within(a, max_qr_iterations(a.nrows()))
}

/// [`schur_retrying`] with `sweeps` QR sweeps allowed per attempt (at least 1: nalgebra
/// reads 0 as no bound).
fn schur_retrying_within<T>(a: &DMatrix<T>, sweeps: usize) -> Option<RestartedSchur<T>>
where
    T: ComplexField<RealField = f64>,
{
    let n = a.nrows();
    let sweeps = sweeps.max(1);
    if let Some(schur) = Schur::try_new(a.clone(), f64::EPSILON, sweeps) {
        return Some(RestartedSchur {
            schur,
            similarity: None,
        });
    }
    for seed in 1..=3 {
        let q = pseudo_random_orthogonal(n, seed);
        let qt = q.map(T::from_real);
        let similar = &qt * a * qt.transpose();
        if let Some(schur) = Schur::try_new(similar, f64::EPSILON, sweeps) {
            return Some(RestartedSchur {
                schur,
                similarity: Some(q),
            });
        }
    }
    None
}

/// The Schur form of `A` or of `Q A Q^T`; in the second case `A = Q^T U T U^H Q`.
struct RestartedSchur<T: ComplexField> {
    schur: Schur<T, Dyn>,
    similarity: Option<DMatrix<f64>>,
}

/// A deterministic orthogonal matrix: the Q factor of a xorshift-filled matrix.
fn pseudo_random_orthogonal(n: usize, seed: u64) -> DMatrix<f64> {
    let mut state = 0x9e37_79b9_7f4a_7c15_u64.wrapping_mul(seed) | 1;
    let m = DMatrix::from_fn(n, n, |_, _| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    });
    m.qr().q()
}

/// `A^T X + X A + Q`.
fn lyapunov_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    a.tr_mul(x) + x * a + q
}

/// Symmetric up to rounding: a relative tolerance so that `Q + P G P` computed in floating
/// point still counts.
fn is_symmetric(m: &DMatrix<f64>) -> bool {
    let asym = (m - m.transpose()).norm();
    asym <= 1e3 * f64::EPSILON * m.norm()
}

/// `(U, T)` of a complex Schur form `A = U T U^H`.
pub type ComplexSchurForm = (DMatrix<Complex<f64>>, DMatrix<Complex<f64>>);

/// The complex Schur form `A = U T U^H` of a finite real square matrix (`T` upper
/// triangular, `U` unitary), within [`max_qr_iterations`] sweeps per attempt and 3
/// orthogonal restarts; `None` when every attempt hits the bound.
pub fn complex_schur(a: &DMatrix<f64>) -> Option<ComplexSchurForm> {
    let ac = a.map(|v| Complex::new(v, 0.0));
    let RestartedSchur { schur, similarity } =
        schur_retrying_within(&ac, max_qr_iterations(a.nrows()))?;
    let (mut u, t) = schur.unpack();
    if let Some(q) = similarity {
        u = q.map(|v| Complex::new(v, 0.0)).tr_mul(&u);
    }
    Some((u, t))
}

/// The real Schur form `A = Q T Q^T` of a finite real square matrix (`T` quasi upper
/// triangular with 1 x 1 and 2 x 2 diagonal blocks, `Q` orthogonal), bounded as
/// [`complex_schur`].
pub fn real_schur(a: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let RestartedSchur { schur, similarity } =
        schur_retrying_within(a, max_qr_iterations(a.nrows()))?;
    let (mut q, t) = schur.unpack();
    if let Some(r) = similarity {
        q = r.tr_mul(&q);
    }
    Some((q, t))
}

/// `A = U T U^H` with `T` upper triangular, kept to solve several right-hand sides.
struct ComplexSchur {
    u: DMatrix<Complex<f64>>,
    t: DMatrix<Complex<f64>>,
    /// Below this, `conj(t_ii) + t_jj` is treated as zero.
    singular_tol: f64,
}

impl ComplexSchur {
    /// The complex Schur form of `a`, each attempt bounded by `sweeps` QR sweeps.
    fn new(a: &DMatrix<f64>, sweeps: usize) -> Result<Self> {
        let n = a.nrows();
        let ac = a.map(|v| Complex::new(v, 0.0));
        let RestartedSchur { schur, similarity } =
            schur_retrying_within(&ac, sweeps).ok_or_else(|| {
                LinalgError::numerical(
                    ROUTINE,
                    format!(
                        "the Schur decomposition of the {n} x {n} matrix A did not converge \
                         within {} QR sweeps (the iteration bound), even after 3 orthogonal \
                         restarts",
                        sweeps.max(1)
                    ),
                )
            })?;
        let (mut u, t) = schur.unpack();
        if let Some(q) = similarity {
            u = q.map(|v| Complex::new(v, 0.0)).tr_mul(&u);
        }
        // Computed eigenvalues carry errors of order eps * ||A||; a sum below a small multiple
        // of that is indistinguishable from an exact zero.
        let singular_tol = 100.0 * (n as f64) * f64::EPSILON * a.norm();
        Ok(Self { u, t, singular_tol })
    }

    /// Solves `A^T X + X A + C = 0` for real `C`.
    fn solve(&self, c: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let n = self.t.nrows();
        let t = &self.t;
        let cc = c.map(|v| Complex::new(v, 0.0));
        // For real A, A^T = A^H = U T^H U^H, so Y = U^H X U solves T^H Y + Y T = -U^H C U.
        let mut y = self.u.ad_mul(&cc) * &self.u;
        // Entry (i, j) needs Y[k, j] for k < i and Y[i, k] for k < j: sweep columns left to
        // right and each column top to bottom.
        for j in 0..n {
            for i in 0..n {
                let mut rhs = -y[(i, j)];
                for k in 0..i {
                    rhs -= t[(k, i)].conj() * y[(k, j)];
                }
                for k in 0..j {
                    rhs -= y[(i, k)] * t[(k, j)];
                }
                let denom = t[(i, i)].conj() + t[(j, j)];
                if denom.norm() <= self.singular_tol {
                    let lambda = t[(j, j)];
                    return Err(LinalgError::numerical(
                        ROUTINE,
                        format!(
                            "A and -A share the eigenvalue {:.6}{:+.6}i, so A^T X + X A + Q = 0 \
                             has no unique solution",
                            lambda.re, lambda.im
                        ),
                    ));
                }
                y[(i, j)] = rhs / denom;
            }
        }
        let x = &self.u * y * self.u.adjoint();
        Ok(x.map(|z| z.re))
    }
}

#[cfg(test)]
mod tests;
