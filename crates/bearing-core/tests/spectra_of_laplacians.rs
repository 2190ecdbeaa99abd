//! The Lanczos solvers of bearing-linalg on the paper's matrices: the Laplacians of a
//! Dirichlet grid (closed-form spectra) and of a braced lattice (against the dense solver).

use bearing_core::paper::laplacian::{bearing_laplacian_sparse, laplacian_sparse, Block};
use bearing_core::testing::dirichlet_grid;
use bearing_linalg::eigen::{lambda_max, lambda_min_psd, LanczosOptions};
use bearing_linalg::test_problems::{close, dense_extremes};
use std::f64::consts::PI;

#[test]
fn dirichlet_grid_spectra_follow_the_closed_form() {
    // L_ff is the 5-point Dirichlet Laplacian: 4 sin^2(j pi / 2(nx+1)) + 4 sin^2(k pi / 2(ny+1));
    // B_ff splits into 1-D Dirichlet paths along x (size nx) and y (size ny).
    let (nx, ny) = (23, 17);
    let f = dirichlet_grid(nx, ny);
    let s2 = |k: usize, m: usize| (k as f64 * PI / (2.0 * (m + 1) as f64)).sin().powi(2);
    let opts = LanczosOptions::default();
    let l = laplacian_sparse(&f, Block::Followers, Block::Followers);
    let lmin = lambda_min_psd(&l, 1, &opts, "test").unwrap().value;
    let lmax = lambda_max(&l, &opts, "test").unwrap().value;
    assert!(close(lmin, 4.0 * (s2(1, nx) + s2(1, ny)), 1e-9), "{lmin}");
    assert!(close(lmax, 4.0 * (s2(nx, nx) + s2(ny, ny)), 1e-9), "{lmax}");
    let b = bearing_laplacian_sparse(&f, Block::Followers, Block::Followers);
    let m = nx.max(ny);
    let bmin = lambda_min_psd(&b, 2, &opts, "test").unwrap().value;
    let bmax = lambda_max(&b, &opts, "test").unwrap().value;
    assert!(close(bmin, 4.0 * s2(1, m), 1e-9), "{bmin}");
    assert!(close(bmax, 4.0 * s2(m, m), 1e-9), "{bmax}");
}

#[test]
fn formation_spectra_match_the_dense_path() {
    // A braced lattice of a few hundred followers (the benchmark family).
    let g = bearing_core::generators::lattice_2d(16, 19, 10.0).unwrap();
    let f = g.formation().unwrap();
    assert!(f.n_followers() > 250);
    let opts = LanczosOptions::default();
    for a in [
        bearing_laplacian_sparse(&f, Block::Followers, Block::Followers),
        laplacian_sparse(&f, Block::Followers, Block::Followers),
    ] {
        let (lo, hi) = dense_extremes(&a);
        assert!(close(
            lambda_min_psd(&a, 1, &opts, "t").unwrap().value,
            lo,
            1e-8
        ));
        assert!(close(lambda_max(&a, &opts, "t").unwrap().value, hi, 1e-8));
    }
}
