//! Tests of `lyapunov`: against closed forms, independent computations and laws.

use super::*;

use crate::rng::Rng;

fn relative_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    lyapunov_residual(a, x, q).norm() / (2.0 * a.norm() * x.norm() + q.norm())
}

/// A random matrix shifted so its spectral abscissa is exactly `-margin`.
fn random_stable(rng: &mut Rng, n: usize, margin: f64) -> DMatrix<f64> {
    let m = rng.matrix(n, n);
    let shift = spectral_abscissa(&m) + margin;
    m - DMatrix::identity(n, n) * shift
}

/// Independent truth: the Kronecker system `(I ⊗ A^T + A^T ⊗ I) vec X = -vec Q` by LU.
fn kronecker_solution(a: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let at = a.transpose();
    let eye = DMatrix::<f64>::identity(n, n);
    let k = eye.kronecker(&at) + at.kronecker(&eye);
    let rhs = -DMatrix::from_column_slice(n * n, 1, q.as_slice());
    let v = k.lu().solve(&rhs).expect("Kronecker system is nonsingular");
    DMatrix::from_column_slice(n, n, v.as_slice())
}

#[test]
fn scalar_closed_form() {
    // a x + x a + q = 0 gives x = -q / (2 a), whatever the sign of a.
    for &(a, q) in &[(-1.0, 1.0), (-0.25, 3.0), (2.0, -5.0), (-1e-3, 1e-3)] {
        let x = solve_continuous_lyapunov(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, q),
        )
        .unwrap();
        let exact = -q / (2.0 * a);
        assert!(
            (x[(0, 0)] - exact).abs() <= 1e-15 * exact.abs(),
            "a={a} q={q}"
        );
    }
}

#[test]
fn random_stable_residual_and_kronecker_agreement() {
    let mut rng = Rng::new(0x9e37_79b9_7f4a_7c15);
    let mut worst = 0.0_f64;
    for &n in &[1, 2, 3, 5, 8, 13, 20] {
        for _ in 0..5 {
            let a = random_stable(&mut rng, n, 0.1);
            let c = rng.matrix(n, n);
            let q = &c * c.transpose() + DMatrix::identity(n, n);
            let x = solve_continuous_lyapunov(&a, &q).unwrap();
            let res = relative_residual(&a, &x, &q);
            worst = worst.max(res);
            assert!(res < 1e-14, "n={n}: residual {res:e}");
            assert_eq!(x, x.transpose(), "symmetric Q gives exactly symmetric X");
            // Hurwitz A and Q > 0 give X > 0 (the integral representation).
            assert!(
                x.clone().cholesky().is_some(),
                "n={n}: X not positive definite"
            );
            let xk = kronecker_solution(&a, &q);
            let diff = (&x - &xk).norm() / xk.norm();
            assert!(diff < 1e-10, "n={n}: Kronecker disagreement {diff:e}");
        }
    }
    eprintln!("worst relative Lyapunov residual: {worst:e}");
}

#[test]
fn unstable_and_nonsymmetric_cases() {
    // A need not be Hurwitz, and Q need not be symmetric: only lambda_i + lambda_j != 0.
    let mut rng = Rng::new(12345);
    for &n in &[2, 4, 7] {
        let a = rng.matrix(n, n) * 2.0 + DMatrix::identity(n, n) * 3.0;
        let q = rng.matrix(n, n);
        let x = solve_continuous_lyapunov(&a, &q).unwrap();
        let res = relative_residual(&a, &x, &q);
        assert!(res < 1e-13, "n={n}: residual {res:e}");
        let xk = kronecker_solution(&a, &q);
        assert!((&x - &xk).norm() <= 1e-9 * xk.norm());
    }
}

#[test]
fn rotation_block_closed_form() {
    // A = [[-s, w], [-w, -s]]: for Q = I the solution is X = I / (2 s), because
    // A^T + A = -2 s I.
    let (s, w) = (0.3, 5.0);
    let a = DMatrix::from_row_slice(2, 2, &[-s, w, -w, -s]);
    let x = solve_continuous_lyapunov(&a, &DMatrix::identity(2, 2)).unwrap();
    let exact = DMatrix::<f64>::identity(2, 2) / (2.0 * s);
    assert!((&x - &exact).norm() < 1e-14 * exact.norm());
}

#[test]
fn singular_equation_is_refused() {
    // Eigenvalues 1 and -1 sum to zero; so do i and -i.
    for a in [
        DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]),
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]),
        DMatrix::zeros(3, 3),
    ] {
        let err =
            solve_continuous_lyapunov(&a, &DMatrix::identity(a.nrows(), a.nrows())).unwrap_err();
        match err {
            LinalgError::Numerical { routine, message } => {
                assert_eq!(routine, ROUTINE);
                assert!(message.contains("share the eigenvalue"), "{message}");
            }
            other => panic!("expected Numerical, got {other:?}"),
        }
    }
}

#[test]
fn bad_inputs_are_refused() {
    let a = DMatrix::<f64>::identity(2, 2) * -1.0;
    let cases = [
        (DMatrix::zeros(2, 3), DMatrix::zeros(2, 3), "A"),
        (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0), "A"),
        (a.clone(), DMatrix::zeros(3, 3), "Q"),
        (
            DMatrix::from_row_slice(2, 2, &[-1.0, f64::NAN, 0.0, -1.0]),
            DMatrix::identity(2, 2),
            "A",
        ),
        (
            a.clone(),
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, f64::INFINITY]),
            "Q",
        ),
    ];
    for (a, q, name) in cases {
        match solve_continuous_lyapunov(&a, &q).unwrap_err() {
            LinalgError::InvalidInput { field, .. } => assert_eq!(field, name),
            other => panic!("expected InvalidInput for {name}, got {other:?}"),
        }
    }
}

fn cyclic_shift(n: usize) -> DMatrix<f64> {
    let mut p = DMatrix::zeros(n, n);
    for i in 0..n {
        p[((i + 1) % n, i)] = 1.0;
    }
    p
}

#[test]
fn stalled_qr_is_restarted() {
    // Even cyclic shifts stall nalgebra's QR; the orthogonal restart must give a correct
    // Schur form A = Q^T U T U^H Q and the n-th roots of unity as eigenvalues.
    for n in [6, 8, 12] {
        let a = cyclic_shift(n);
        assert!(Schur::try_new(a.clone(), f64::EPSILON, max_qr_iterations(n)).is_none());
        let eig = eigenvalues(&a).expect("restart converges");
        assert_eq!(eig.len(), n);
        for z in &eig {
            assert!(
                (z.powu(n as u32) - Complex::new(1.0, 0.0)).norm() < 1e-12,
                "{z}"
            );
        }
        assert!((spectral_abscissa(&a) - 1.0).abs() < 1e-12);

        let ac = a.map(|v| Complex::new(v, 0.0));
        let RestartedSchur { schur, similarity } = schur_retrying(&ac).unwrap();
        let q = similarity.expect("the plain iteration stalls, so a similarity was used");
        let (u, t) = schur.unpack();
        let qc = q.map(|v| Complex::new(v, 0.0));
        let rebuilt = qc.tr_mul(&u) * t * u.adjoint() * qc;
        assert!((rebuilt - ac).norm() < 1e-12);
    }
}

#[test]
fn stability_tests() {
    let stable = DMatrix::from_row_slice(2, 2, &[-1.0, 100.0, 0.0, -2.0]);
    assert!(is_hurwitz(&stable));
    assert!((spectral_abscissa(&stable) + 1.0).abs() < 1e-12);
    // Eigenvalues -0.5 +- 2i.
    let focus = DMatrix::from_row_slice(2, 2, &[-0.5, 2.0, -2.0, -0.5]);
    assert!((spectral_abscissa(&focus) + 0.5).abs() < 1e-12);
    let rotation = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    assert!(!is_hurwitz(&rotation));
    assert!(spectral_abscissa(&rotation).abs() < 1e-12);
    // Triangular: the eigenvalues are the diagonal.
    let tri = DMatrix::from_row_slice(3, 3, &[-3.0, 1.0, 4.0, 0.0, 0.25, 2.0, 0.0, 0.0, -1.0]);
    assert!((spectral_abscissa(&tri) - 0.25).abs() < 1e-12);
    assert!(!is_hurwitz(&tri));
    assert!(!is_hurwitz(&DMatrix::zeros(2, 3)));
    assert!(spectral_abscissa(&DMatrix::zeros(2, 3)).is_nan());
    assert!(!is_hurwitz(&DMatrix::from_element(1, 1, f64::NAN)));
    assert_eq!(spectral_abscissa(&DMatrix::zeros(0, 0)), f64::NEG_INFINITY);
}

#[test]
fn schur_bound_is_reported_when_every_restart_hits_it() {
    // One sweep cannot triangularise the cyclic shift, nor any similar copy of it: the
    // error must name the routine and the bound rather than loop.
    let a = cyclic_shift(6);
    let err = match ComplexSchur::new(&a, 1) {
        Err(e) => e,
        Ok(_) => panic!("one QR sweep triangularised a 6 x 6 cyclic shift"),
    };
    let msg = err.to_string();
    assert!(matches!(err, LinalgError::Numerical { .. }), "{err:?}");
    assert!(
        msg.starts_with("solve_continuous_lyapunov:") && msg.contains("within 1 QR sweeps"),
        "{msg}"
    );
    assert!(ComplexSchur::new(&a, max_qr_iterations(6)).is_ok());
}
