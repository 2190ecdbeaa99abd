use super::*;
use crate::cholesky::SparseCholesky;
use crate::eigen::{lambda_min_factored, LanczosOptions};
use crate::rng::Rng;
use crate::test_problems::{grid_laplacian, max_rel_diff};

#[test]
fn grid_laplacian_with_the_constant_candidate() {
    // The 5-point Dirichlet Laplacian of a 70 x 60 grid: PCG against the sparse Cholesky
    // solution, LOBPCG against the closed form of its least eigenvalue.
    let (nx, ny) = (70, 60);
    let a = grid_laplacian(nx, ny);
    let ones = vec![vec![1.0; a.nrows]];
    let opts = AmgOptions {
        coarse_size: 150,
        ..Default::default()
    };
    let h = Hierarchy::new(Csr::from_csr(&a), 1, &ones, &opts).unwrap();
    assert!(h.levels().len() >= 3);
    let s2 = |k: usize, m: usize| {
        (k as f64 * std::f64::consts::PI / (2.0 * (m + 1) as f64))
            .sin()
            .powi(2)
    };
    let truth = 4.0 * (s2(1, nx) + s2(1, ny));
    let chol = SparseCholesky::new(&a, 1).unwrap();
    let reference = lambda_min_factored(&a, &chol, &LanczosOptions::default(), "test").unwrap();
    assert!((reference.value - truth).abs() < 1e-9 * truth);
    let pair = lobpcg_smallest(&h, &LobpcgOptions::default(), "test").unwrap();
    assert!(
        (pair.value - truth).abs() < 1e-8 * truth,
        "{} vs {truth}",
        pair.value
    );
    let b = Rng::new(3).vec(a.nrows, 1.0);
    let exact = chol.solve_checked(&a, &b, "test").unwrap();
    let mut x = vec![0.0; b.len()];
    pcg(&h, &b, &mut x, &PcgOptions::default(), "test").unwrap();
    assert!(max_rel_diff(&x, &exact) < 1e-8);
}

#[test]
fn rejects_bad_inputs() {
    let a = Csr::from_csr(&crate::test_problems::random_spd(10, 1));
    assert!(Hierarchy::new(a.clone(), 3, &[vec![1.0; 10]], &AmgOptions::default()).is_err());
    assert!(Hierarchy::new(a.clone(), 1, &[], &AmgOptions::default()).is_err());
    assert!(Hierarchy::new(a, 1, &[vec![1.0; 9]], &AmgOptions::default()).is_err());
}
