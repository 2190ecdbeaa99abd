//! Iterative solvers stop at their bound with an error naming the solver and the bound,
//! where the bound can be set from outside the module (the others are tested beside their
//! code: riccati, lyapunov, lp, spectral, eigen).

use bearing_core::paper::laplacian::{bearing_laplacian_sparse, Block};
use bearing_core::{CoreError, Formation};
use bearing_linalg::eigen::{lambda_max, LanczosOptions};

#[test]
fn lanczos_reports_its_iteration_bound() {
    // A ring of 12 with chords: B_ff is positive definite, and two Lanczos products cannot
    // resolve its largest eigenvalue to 1e-12.
    let p: Vec<f64> = (0..12)
        .flat_map(|k| {
            let a = k as f64 * 0.7;
            [a.cos() * (1.0 + 0.1 * k as f64), a.sin()]
        })
        .collect();
    let e: Vec<(usize, usize)> = (0..12)
        .flat_map(|i| [(i, (i + 1) % 12), (i, (i + 3) % 12)])
        .collect();
    let f = Formation::from_positions(&p, 2, &e, &[0, 5]).unwrap();
    let bff = bearing_laplacian_sparse(&f, Block::Followers, Block::Followers);
    let tight = LanczosOptions {
        max_iter: 2,
        tol: 1e-12,
        basis: 8,
        ..LanczosOptions::default()
    };
    // the core sees the solver's error as its own, of the same kind and message
    let err = CoreError::from(lambda_max(&bff, &tight, "lambda_max(B_ff)").unwrap_err());
    assert!(matches!(err, CoreError::Numerical { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.starts_with("lambda_max(B_ff):") && msg.contains("bound of 2 operator products"),
        "{msg}"
    );
    // with its default bound the same problem is solved
    assert!(lambda_max(&bff, &LanczosOptions::default(), "lambda_max(B_ff)").is_ok());
}
