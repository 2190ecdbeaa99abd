//! Tests of `riccati`: against closed forms, independent computations and laws.

use super::*;
use crate::lyapunov::is_hurwitz;
use std::f64::consts::{FRAC_PI_2, PI, SQRT_2};

use crate::rng::Rng;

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
    let terms = 2.0 * s.norm() * p_norm + p_norm * p_norm * g.norm() + (s.nrows() as f64).sqrt();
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
    let mut rng = Rng::new(0x2545_f491_4f6c_dd1d);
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
        let sol =
            solve_riccati(&s, &f).unwrap_or_else(|e| panic!("trial {trial} (w={w}, d={d}): {e}"));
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
        LinalgError::Riccati { message } => message,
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
            LinalgError::InvalidInput { field, message } => {
                assert_eq!(field, name, "{message}")
            }
            other => panic!("expected InvalidInput for {name}, got {other:?}"),
        }
    }
}

#[test]
fn sign_iteration_bound_is_an_error_with_bound_and_change() {
    let (s, f) = seed_pair();
    let options = RiccatiOptions {
        max_sign_iterations: 2,
        ..RiccatiOptions::default()
    };
    let err = solve_riccati_with(&s, &f, &options).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LinalgError::Numerical { .. }), "{err:?}");
    assert!(
        msg.starts_with("solve_riccati (matrix sign iteration):")
            && msg.contains("within 2 Newton steps (the iteration bound)")
            && msg.contains("last relative change"),
        "{msg}"
    );
    // and the default bound is far from what the same problem needs
    let sol = solve_riccati(&s, &f).unwrap();
    assert!(
        sol.iterations < MAX_SIGN_ITERATIONS / 5,
        "{}",
        sol.iterations
    );
    assert!(!sol.polish_bound_hit && sol.polish_steps < MAX_POLISH_STEPS);
}

#[test]
fn polish_bound_is_named_when_the_residual_is_refused() {
    // A weakly observable pair: the sign function alone leaves a residual above the
    // tolerance here (see weakly_observable_seed_follows_the_small_gain_law), so without
    // polishing the residual check refuses P, and says that polishing stopped at its bound.
    let (s, f) = seed_pair();
    let fc = &f * 3e-8;
    let options = RiccatiOptions {
        max_polish_steps: 0,
        ..RiccatiOptions::default()
    };
    let err = solve_riccati_with(&s, &fc, &options).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LinalgError::Riccati { .. }), "{err:?}");
    assert!(
        msg.contains("after 0 Newton–Kleinman steps (the iteration bound)"),
        "{msg}"
    );
    assert!(solve_riccati(&s, &fc).is_ok());
}
