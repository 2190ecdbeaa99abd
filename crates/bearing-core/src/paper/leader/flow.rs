//! The leader's flow `exp(S t) eta0` at any time, from the complex Schur form of `S`.
//!
//! Scaling and squaring (nalgebra's `exp` of `S t`) squares `log2 |S t|` times, each squaring
//! doubling the relative error: a pure rotation at `t = 1e20` came back with norm `4e115`, and
//! at `t = 1e40` the squaring count overflowed into a loop that never ended. Here
//! `S = U T U^H` (`T` upper triangular) and `exp(S t) = U exp(T t) U^H`, with the diagonal
//! `exp(lambda_k t)` computed exactly: the phase `Im(lambda) t` as an exact two-term product
//! (fused multiply-add), so that `cos` and `sin` reduce it correctly whatever its size, and
//! real parts within the Schur form's rounding of zero taken as zero, so that a rotation stays
//! a rotation. The strictly upper part of `exp(T t)`:
//!
//! * `T` diagonal to rounding (a normal `S`: rotations, symmetric and skew parts): none;
//!   accurate at every `t`, a rotation keeping `|eta|` to a few ulps;
//! * eigenvalues pairwise apart by more than [`SEPARATION`]` |S|`: Parlett's recurrence,
//!   every term bounded by the coupling over the separation, at every `t`;
//! * otherwise (a non-normal `S` with repeated or clustered eigenvalues, e.g. a Jordan
//!   block): scaling and squaring, within `|t| |S|_1 <=` [`SQUARING_RANGE`] (at most about 20
//!   squarings, a relative error below `1e-9`); beyond it `t` is refused.

use crate::error::{CoreError, Result};
use bearing_linalg::lyapunov::{complex_schur, real_schur};
use nalgebra::{Complex, DMatrix, DVector};

/// Eigenvalues closer than this times `|S|_F` make Parlett's recurrence inaccurate (its
/// divisions amplify rounding by `|S| / separation`).
pub const SEPARATION: f64 = 1e-4;

/// Largest `|t| |S|_1` at which a non-normal `S` with clustered eigenvalues is exponentiated
/// by scaling and squaring.
pub const SQUARING_RANGE: f64 = 1e6;

/// A real part or a strictly upper entry of `T` within this many `w eps |S|_F` of zero is the
/// Schur form's own rounding, taken as zero.
const ROUNDING: f64 = 64.0;

/// `(cos(a t), sin(a t))` with the phase reduced exactly: `a t = hi + lo` exactly (`lo`
/// from a fused multiply-add), and the sum's cosine and sine from those of each part (libm
/// reduces `hi` of any size correctly; `|lo| <= ulp(hi) / 2`).
pub(crate) fn cos_sin_exact(a: f64, t: f64) -> (f64, f64) {
    let hi = a * t;
    let lo = a.mul_add(t, -hi);
    let (sh, ch) = hi.sin_cos();
    let (sl, cl) = lo.sin_cos();
    (ch * cl - sh * sl, sh * cl + ch * sl)
}

/// `exp(lambda t)`, the phase reduced exactly ([`cos_sin_exact`]).
pub(crate) fn exp_exact(lambda: Complex<f64>, t: f64) -> Complex<f64> {
    let modulus = if lambda.re == 0.0 {
        1.0
    } else {
        (lambda.re * t).exp()
    };
    let (c, s) = cos_sin_exact(lambda.im, t);
    Complex::new(c, s) * modulus
}

/// `exp(B t)` of a real 2 x 2 diagonal block `B = m I + N` of the real Schur form
/// (`m` the mean of its diagonal, taken as 0 within `rounding`; `N^2 = disc I`).
fn block_exp(b: [[f64; 2]; 2], t: f64, rounding: f64) -> [[f64; 2]; 2] {
    let m = 0.5 * (b[0][0] + b[1][1]);
    let m = if m.abs() <= rounding { 0.0 } else { m };
    let n = [[b[0][0] - m, b[0][1]], [b[1][0], b[1][1] - m]];
    let disc = n[0][0] * n[0][0] + n[0][1] * n[1][0];
    let growth = if m == 0.0 { 1.0 } else { (m * t).exp() };
    let combine = |c: f64, s: f64| {
        [
            [c + s * n[0][0], s * n[0][1]],
            [s * n[1][0], c + s * n[1][1]],
        ]
    };
    if n[0][0].abs() <= rounding && (n[0][1] + n[1][0]).abs() <= rounding {
        // skew to rounding: an exact rotation at w = (b - c) / 2, orthogonal whatever w (a
        // slow rotation next to a fast one would otherwise carry the fast one's rounding)
        let w = 0.5 * (n[0][1] - n[1][0]);
        let (c, s) = cos_sin_exact(w, t);
        [[c * growth, s * growth], [-s * growth, c * growth]]
    } else if disc < 0.0 {
        // a rotation at frequency w: cos(w t) I + sin(w t) / w N
        let w = (-disc).sqrt();
        let (c, s) = cos_sin_exact(w, t);
        let e = combine(c, s / w);
        e.map(|r| r.map(|x| x * growth))
    } else if disc == 0.0 {
        combine(1.0, t).map(|r| r.map(|x| x * growth))
    } else {
        // real eigenvalues m +- u: the two exponentials apart, so that neither overflows
        // while the other decays
        let u = disc.sqrt();
        let (ep, em) = (((m + u) * t).exp(), ((m - u) * t).exp());
        let (c, s) = (0.5 * (ep + em), 0.5 * (ep - em) / u);
        combine(c, s)
    }
}

/// `exp(S t) v` from the real Schur form when it is block diagonal to rounding (a normal
/// `S`): `Q diag(exp(B_k t)) Q^T v`, orthogonal blocks for the rotations. `None` when `T`
/// has coupling above `rounding`.
fn normal_flow(
    s: &DMatrix<f64>,
    t: f64,
    v: &DVector<f64>,
    rounding: f64,
) -> Result<Option<DVector<f64>>> {
    let w = s.nrows();
    let (q, tri) = real_schur(s).ok_or_else(|| no_schur(w))?;
    // the diagonal blocks: a 2 x 2 one where the subdiagonal is not zero
    let mut blocks = Vec::new();
    let mut k = 0;
    while k < w {
        let size = if k + 1 < w && tri[(k + 1, k)].abs() > rounding {
            2
        } else {
            1
        };
        blocks.push((k, size));
        k += size;
    }
    let mut coupling = 0.0f64;
    for &(k, size) in &blocks {
        for j in k + size..w {
            for i in k..k + size {
                coupling = coupling.max(tri[(i, j)].abs());
            }
        }
        if size == 2 {
            continue;
        }
        if k + 1 < w {
            coupling = coupling.max(tri[(k + 1, k)].abs());
        }
    }
    if coupling > rounding {
        return Ok(None);
    }
    let mut y = q.tr_mul(v);
    for &(k, size) in &blocks {
        if size == 1 {
            let l = tri[(k, k)];
            y[k] *= if l.abs() <= rounding {
                1.0
            } else {
                (l * t).exp()
            };
        } else {
            let b = [
                [tri[(k, k)], tri[(k, k + 1)]],
                [tri[(k + 1, k)], tri[(k + 1, k + 1)]],
            ];
            let e = block_exp(b, t, rounding);
            let (a, c) = (y[k], y[k + 1]);
            y[k] = e[0][0] * a + e[0][1] * c;
            y[k + 1] = e[1][0] * a + e[1][1] * c;
        }
    }
    Ok(Some(q * y))
}

fn no_schur(w: usize) -> CoreError {
    CoreError::numerical(
        "LeaderSystem.state",
        format!("the Schur form of the {w} x {w} matrix S did not converge within its bound"),
    )
}

/// Makes the computed eigenvalues of a real matrix exactly closed under conjugation: an
/// imaginary part within `rounding` is zero, and each eigenvalue of positive imaginary part
/// is averaged with the nearest conjugate of one of negative imaginary part (so that the
/// phases of a pair agree at every `t` and the flow stays real).
fn conjugate_pairs(lambda: &mut [Complex<f64>], rounding: f64) {
    for z in lambda.iter_mut() {
        if z.im.abs() <= rounding {
            z.im = 0.0;
        }
    }
    let mut paired = vec![false; lambda.len()];
    for k in 0..lambda.len() {
        if lambda[k].im <= 0.0 || paired[k] {
            continue;
        }
        let partner = (0..lambda.len())
            .filter(|&j| !paired[j] && lambda[j].im < 0.0)
            .min_by(|&a, &b| {
                let da = (lambda[a] - lambda[k].conj()).norm();
                let db = (lambda[b] - lambda[k].conj()).norm();
                da.total_cmp(&db)
            });
        if let Some(j) = partner {
            let mean = 0.5 * (lambda[k] + lambda[j].conj());
            lambda[k] = mean;
            lambda[j] = mean.conj();
            paired[k] = true;
            paired[j] = true;
        }
    }
}

/// `exp(S t) v` for the finite square `S` and vector `v`; `t` is refused (`InvalidInput`
/// naming `t`) when the answer is not finite (an eigenvalue with a positive real part at a
/// large `t`) or when `S` is non-normal with clustered eigenvalues and `|t| |S|_1` exceeds
/// [`SQUARING_RANGE`].
pub fn exp_times(s: &DMatrix<f64>, t: f64, v: &DVector<f64>) -> Result<DVector<f64>> {
    if !t.is_finite() {
        return Err(CoreError::invalid(
            "t",
            format!("{t}; expected a finite time"),
        ));
    }
    let w = s.nrows();
    let scale = s.norm();
    if t == 0.0 || scale == 0.0 {
        return Ok(v.clone());
    }
    let rounding = ROUNDING * w as f64 * f64::EPSILON * scale;
    if let Some(x) = normal_flow(s, t, v, rounding)? {
        return finite(t, s, x);
    }
    let (u, tri) = complex_schur(s).ok_or_else(|| no_schur(w))?;
    let mut lambda: Vec<Complex<f64>> = (0..w)
        .map(|k| {
            let z = tri[(k, k)];
            Complex::new(if z.re.abs() <= rounding { 0.0 } else { z.re }, z.im)
        })
        .collect();
    conjugate_pairs(&mut lambda, rounding);
    let separation = (0..w)
        .flat_map(|j| (0..j).map(move |i| (i, j)))
        .map(|(i, j)| (lambda[i] - lambda[j]).norm())
        .fold(f64::INFINITY, f64::min);
    if separation <= SEPARATION * scale {
        let reach = t.abs() * s.column_iter().map(|c| c.lp_norm(1)).fold(0.0, f64::max);
        if reach > SQUARING_RANGE {
            return Err(CoreError::invalid(
                "t",
                format!(
                    "{t}: S is not normal and has eigenvalues closer than {SEPARATION:e} |S| \
                     (a Jordan block or a cluster), for which exp(S t) is computed only within \
                     |t| |S|_1 <= {SQUARING_RANGE:e}; here |t| |S|_1 = {reach:.3e}"
                ),
            ));
        }
        return finite(t, s, (s * t).exp() * v);
    }
    // Parlett: T F = F T gives
    // f_ij (l_j - l_i) = t_ij (f_jj - f_ii) + sum_{i<k<j} (t_ik f_kj - f_ik t_kj)
    let mut f = DMatrix::<Complex<f64>>::zeros(w, w);
    for k in 0..w {
        f[(k, k)] = exp_exact(lambda[k], t);
    }
    for p in 1..w {
        for i in 0..w - p {
            let j = i + p;
            let mut acc = tri[(i, j)] * (f[(j, j)] - f[(i, i)]);
            for k in i + 1..j {
                acc += tri[(i, k)] * f[(k, j)] - f[(i, k)] * tri[(k, j)];
            }
            f[(i, j)] = acc / (lambda[j] - lambda[i]);
        }
    }
    let x = &u * (f * (u.adjoint() * v.map(|x| Complex::new(x, 0.0))));
    finite(t, s, x.map(|z| z.re))
}

/// `x`, or the refusal of `t` when an entry is not finite (overflow of a growing mode of
/// `s`, whose largest real part the message gives).
fn finite(t: f64, s: &DMatrix<f64>, x: DVector<f64>) -> Result<DVector<f64>> {
    if x.iter().all(|v| v.is_finite()) {
        return Ok(x);
    }
    let growth = bearing_linalg::lyapunov::spectral_abscissa(s);
    Err(CoreError::invalid(
        "t",
        format!(
            "{t}: eta(t) overflows (S has an eigenvalue with real part {growth:.6e}); expected \
             a time at which the leader state is representable"
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use bearing_linalg::Rng;

    fn rotation_block(w: f64) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0])
    }

    /// A deterministic orthogonal matrix.
    fn orthogonal(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = Rng::new(seed);
        DMatrix::from_fn(n, n, |_, _| rng.vec(1, 1.0)[0]).qr().q()
    }

    #[test]
    fn the_phase_is_reduced_exactly() {
        // cos(w t) for w t far beyond 2^53: the exact product's cosine, against the
        // angle-addition identity with the product split by hand (w = 3 = 2 + 1)
        let t = 1e20_f64;
        let z = exp_exact(Complex::new(0.0, 3.0), t);
        let (a, b) = (2.0 * t, t); // exact doubles
        let expect = Complex::new(
            a.cos() * b.cos() - a.sin() * b.sin(),
            a.sin() * b.cos() + a.cos() * b.sin(),
        );
        assert!((z - expect).norm() < 1e-14, "{z} vs {expect}");
        assert!((z.norm() - 1.0).abs() <= 4.0 * f64::EPSILON);
    }

    #[test]
    fn rotations_keep_the_norm_at_any_time() {
        // three rotations of different speeds and a fixed axis, mixed by an orthogonal Q
        let mut r = DMatrix::zeros(7, 7);
        for (k, w) in [0.5, std::f64::consts::FRAC_PI_2, 3.7].iter().enumerate() {
            r.view_mut((2 * k, 2 * k), (2, 2))
                .copy_from(&rotation_block(*w));
        }
        let q = orthogonal(7, 3);
        let s = &q * r * q.transpose();
        let v = DVector::from_fn(7, |i, _| (i as f64 + 1.0).sin());
        for t in [1.0, 1e3, 1e8, 1e20, 1e40, -1e30, 1e300] {
            let x = exp_times(&s, t, &v).unwrap();
            let rel = (x.norm() - v.norm()).abs() / v.norm();
            assert!(rel < 1e-13, "t = {t}: relative norm change {rel:e}");
        }
    }

    #[test]
    fn agrees_with_the_closed_form_and_with_pade_at_moderate_times() {
        let q = orthogonal(3, 5);
        let mut r = DMatrix::zeros(3, 3);
        r.view_mut((1, 1), (2, 2)).copy_from(&rotation_block(1.3));
        r[(0, 0)] = -0.4;
        let s = &q * &r * q.transpose();
        let v = DVector::from_vec(vec![1.0, -2.0, 0.5]);
        for t in [0.1, 1.0, 7.5, 100.0, 1e4] {
            let x = exp_times(&s, t, &v).unwrap();
            // closed form in the rotation's own basis
            let (sn, cs) = (1.3 * t).sin_cos();
            let mut e = DMatrix::zeros(3, 3);
            e[(0, 0)] = (-0.4 * t).exp();
            e.view_mut((1, 1), (2, 2))
                .copy_from(&DMatrix::from_row_slice(2, 2, &[cs, sn, -sn, cs]));
            let expect = &q * e * q.transpose() * &v;
            let tol = 1e-14 * (1.0 + 1.3 * t) * v.norm();
            assert!((&x - &expect).norm() < tol, "t = {t}: {x} vs {expect}");
        }
        // a non-normal S with distinct eigenvalues (Parlett) against Pade at moderate t
        let mut rng = Rng::new(11);
        let s = DMatrix::from_fn(5, 5, |_, _| rng.vec(1, 1.0)[0]);
        let v = DVector::from_fn(5, |i, _| i as f64 - 2.0);
        for t in [0.01, 0.3, 1.0, 2.0] {
            let x = exp_times(&s, t, &v).unwrap();
            let expect = (&s * t).exp() * &v;
            assert!(
                (&x - &expect).norm() <= 1e-11 * expect.norm().max(1.0),
                "t = {t}: {x} vs {expect}"
            );
        }
    }

    #[test]
    fn a_jordan_block_is_exact_within_range_and_refused_beyond() {
        // eta' = S eta with S = [[0, 1], [0, 0]]: eta(t) = (eta1 + t eta2, eta2)
        let s = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let v = DVector::from_vec(vec![1.0, 2.0]);
        for t in [0.5, 10.0, 1e5] {
            let x = exp_times(&s, t, &v).unwrap();
            assert!((x[0] - (1.0 + 2.0 * t)).abs() <= 1e-12 * (1.0 + 2.0 * t));
            assert!((x[1] - 2.0).abs() <= 1e-12);
        }
        match exp_times(&s, 1e40, &v) {
            Err(CoreError::InvalidInput { field, .. }) => assert_eq!(field, "t"),
            other => panic!("expected InvalidInput naming t, got {other:?}"),
        }
    }

    #[test]
    fn a_growing_mode_that_overflows_is_refused_naming_t() {
        let s = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let v = DVector::from_vec(vec![1.0, 1.0]);
        let x = exp_times(&s, 3.0, &v).unwrap();
        assert!((x[0] - 3.0f64.exp()).abs() < 1e-12 * 3.0f64.exp());
        match exp_times(&s, 1e40, &v) {
            Err(CoreError::InvalidInput { field, .. }) => assert_eq!(field, "t"),
            other => panic!("expected InvalidInput naming t, got {other:?}"),
        }
        // decaying modes at huge times are simply zero
        let x = exp_times(&(-s.abs()), 1e40, &v).unwrap();
        assert_eq!(x, DVector::zeros(2));
    }
}
