use super::*;
use crate::test_problems::{close, dense_extremes, grid_laplacian, path_laplacian, random_spd};
use std::f64::consts::PI;

#[test]
fn extremes_of_random_spd_match_the_dense_eigen_solver() {
    for (n, seed) in [(40, 1), (250, 2), (400, 3)] {
        let a = random_spd(n, seed);
        let (lo, hi) = dense_extremes(&a);
        let opts = LanczosOptions::default();
        let min = lambda_min_psd(&a, 1, &opts, "test").unwrap();
        let max = lambda_max(&a, &opts, "test").unwrap();
        assert!(close(min.value, lo, 1e-8), "n {n}: {} vs {lo}", min.value);
        assert!(close(max.value, hi, 1e-8), "n {n}: {} vs {hi}", max.value);
        // the returned vectors are eigenvectors, checked with an independent product
        assert!(min.residual < 1e-6 && max.residual < 1e-6, "{min:?}");
    }
}

#[test]
fn grid_spectra_follow_the_closed_form() {
    // the 5-point Dirichlet Laplacian: 4 sin^2(j pi / 2(nx+1)) + 4 sin^2(k pi / 2(ny+1))
    let (nx, ny) = (23, 17);
    let s2 = |k: usize, m: usize| (k as f64 * PI / (2.0 * (m + 1) as f64)).sin().powi(2);
    let opts = LanczosOptions::default();
    let l = grid_laplacian(nx, ny);
    let lmin = lambda_min_psd(&l, 1, &opts, "test").unwrap().value;
    let lmax = lambda_max(&l, &opts, "test").unwrap().value;
    assert!(close(lmin, 4.0 * (s2(1, nx) + s2(1, ny)), 1e-9), "{lmin}");
    assert!(close(lmax, 4.0 * (s2(nx, nx) + s2(ny, ny)), 1e-9), "{lmax}");
}

#[test]
fn singular_matrix_gives_zero_and_its_kernel() {
    // The Laplacian of a path: kernel spanned by the constant vector.
    let n = 60;
    let a = path_laplacian(n);
    let pair = lambda_min_psd(&a, 1, &LanczosOptions::default(), "test").unwrap();
    assert!(pair.value.abs() < 1e-9, "{}", pair.value);
    let c = 1.0 / (n as f64).sqrt();
    let align: f64 = pair.vector.iter().map(|v| v * c).sum();
    assert!((align.abs() - 1.0).abs() < 1e-6, "{align}");
}

#[test]
fn iteration_bound_is_reported_with_solver_and_residual() {
    let a = random_spd(300, 9);
    let opts = LanczosOptions {
        max_iter: 3,
        ..Default::default()
    };
    let msg = lambda_max(&a, &opts, "lambda_max(test)")
        .unwrap_err()
        .to_string();
    assert!(msg.starts_with("lambda_max(test)"), "{msg}");
    assert!(
        msg.contains("bound of 3") && msg.contains("residual"),
        "{msg}"
    );
}

#[test]
fn small_basis_restarts_and_still_converges() {
    let a = random_spd(200, 4);
    let (lo, hi) = dense_extremes(&a);
    let opts = LanczosOptions {
        basis: 6,
        ..Default::default()
    };
    assert!(close(
        lambda_min_psd(&a, 1, &opts, "t").unwrap().value,
        lo,
        1e-8
    ));
    assert!(close(lambda_max(&a, &opts, "t").unwrap().value, hi, 1e-8));
}

#[test]
fn a_close_pair_at_the_top_converges_with_the_thick_restart() {
    // Two largest eigenvalues 1e-7 apart (relative 1e-8), the rest below 9: a restart
    // from one Ritz vector keeps a mixture of the pair whose residual stalls near 1e-8.
    let n = 400;
    let mut t: Vec<(usize, usize, f64)> = (0..n - 2)
        .map(|i| (i, i, 9.0 * i as f64 / (n - 3) as f64))
        .collect();
    t.push((n - 2, n - 2, 10.0 - 1e-7));
    t.push((n - 1, n - 1, 10.0));
    let a = CsrMatrix::from_triplets(n, n, &t);
    let opts = LanczosOptions {
        basis: 12,
        ..Default::default()
    };
    let max = lambda_max(&a, &opts, "t").unwrap();
    assert!((max.value - 10.0).abs() < 1e-12, "{}", max.value);
    assert!(max.iterations < opts.max_iter);
}

#[test]
fn proven_bounds_lie_under_the_true_value_and_close_to_it() {
    let (nx, ny) = (23, 17);
    let s2 = |k: usize, m: usize| (k as f64 * PI / (2.0 * (m + 1) as f64)).sin().powi(2);
    let l = grid_laplacian(nx, ny);
    let truth = 4.0 * (s2(1, nx) + s2(1, ny));
    let est = lambda_min_psd(&l, 1, &LanczosOptions::default(), "t")
        .unwrap()
        .value;
    for b in [
        proven_lower_bound(&l, 1, est).unwrap(),
        proven_lower_bound_dense(&l.to_dense(), est),
    ] {
        assert!(b.proven(), "{b:?}");
        assert!(
            b.bound <= truth && truth - b.bound <= 1e-8 * truth,
            "{b:?} vs {truth}"
        );
        assert!(b.estimate >= truth * (1.0 - 1e-12));
    }
    for (n, seed) in [(60, 5), (300, 6)] {
        let a = random_spd(n, seed);
        let (lo, _) = dense_extremes(&a);
        let est = lambda_min_psd(&a, 1, &LanczosOptions::default(), "t")
            .unwrap()
            .value;
        let b = proven_lower_bound(&a, 1, est).unwrap();
        assert!(
            b.proven() && b.bound <= lo && lo - b.bound <= 1e-8 * lo,
            "{b:?} {lo}"
        );
    }
}

#[test]
fn an_estimate_too_large_is_not_proven() {
    let a = random_spd(120, 8);
    let (lo, _) = dense_extremes(&a);
    // 1.0001 lo: the first margins (1e-9 .. 1e-5) fail, 1e-3 proves 0.9991 lo
    let b = proven_lower_bound(&a, 1, 1.0001 * lo).unwrap();
    assert!(b.proven() && b.attempts == 4, "{b:?}");
    assert!(b.bound <= lo && b.bound >= 0.999 * lo, "{b:?}");
    // three times lo: even half of it is above lo, nothing is proven and the bound is 0
    for b in [
        proven_lower_bound(&a, 1, 3.0 * lo).unwrap(),
        proven_lower_bound_dense(&a.to_dense(), 3.0 * lo),
    ] {
        assert!(!b.proven() && b.bound == 0.0 && b.attempts == 6, "{b:?}");
    }
    // a singular matrix: the estimate of its zero is never proven positive
    let p = path_laplacian(40);
    let est = lambda_min_psd(&p, 1, &LanczosOptions::default(), "t")
        .unwrap()
        .value;
    let b = proven_lower_bound(&p, 1, est.abs().max(1e-12)).unwrap();
    assert!(b.bound <= 1e-12, "{b:?}");
}
