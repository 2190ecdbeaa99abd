//! Iterative solvers stop at their bound with an error naming the solver and the bound,
//! where the bound can be set from outside the module (the others are tested beside their
//! code: riccati, lyapunov, lp, spectral).

use bearing_core::laplacian::{bearing_laplacian_sparse, Block};
use bearing_core::target::block_jacobi_cg;
use bearing_core::{CoreError, Formation};

#[test]
fn block_jacobi_cg_reports_its_iteration_bound() {
    // A ring of 12 with chords: B_ff is positive definite, and one CG step cannot solve it.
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
    let rhs: Vec<f64> = (0..bff.nrows).map(|k| 1.0 + k as f64).collect();
    let err = block_jacobi_cg(&bff, 2, &rhs, 1e-14, 1).unwrap_err();
    assert!(matches!(err, CoreError::Numerical { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.starts_with("block_jacobi_cg:") && msg.contains("within 1 iterations"),
        "{msg}"
    );
    // with its default-sized bound the same system is solved
    assert!(block_jacobi_cg(&bff, 2, &rhs, 1e-14, 10_000).is_ok());
}
