//! The multigrid, LOBPCG and PCG of bearing-linalg on the paper's matrices: bearing
//! Laplacians `B_ff` and graph Laplacians `L_ff` of generated formations, checked against
//! the sparse Cholesky factor and the factored Lanczos.

use bearing_core::generators::{
    default_radius, lattice_2d, lattice_3d, random_geometric, Generated,
};
use bearing_core::paper::laplacian::{bearing_laplacian_sparse, laplacian_sparse, Block};
use bearing_linalg::amg::*;
use bearing_linalg::cholesky::SparseCholesky;
use bearing_linalg::eigen::{lambda_min_factored, LanczosOptions};
use bearing_linalg::sparse::CsrMatrix;
use bearing_linalg::test_problems::max_rel_diff;
use bearing_linalg::{LinalgError, Rng};
/// Small coarse levels, so that problems of a few thousand unknowns get several levels.
fn small_coarse() -> AmgOptions {
    AmgOptions {
        coarse_size: 150,
        rho_safety: std::env::var("RS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(1.1),
        degree: std::env::var("DEG")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(2),
        strength: std::env::var("TH")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.08),
        lanczos_steps: std::env::var("LS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(20),
        ..Default::default()
    }
}

/// `B_ff` of a generated formation with the candidates: translations and, if `scaling`,
/// the followers' nominal positions.
fn bearing_problem(g: &Generated, scaling: bool) -> (CsrMatrix, Vec<Vec<f64>>) {
    let f = g.formation().unwrap();
    let d = g.dim;
    let bff = bearing_laplacian_sparse(&f, Block::Followers, Block::Followers);
    let mut cands = translations(f.n_followers(), d);
    if scaling {
        cands.push(
            f.followers()
                .iter()
                .flat_map(|&a| g.positions[a * d..(a + 1) * d].to_vec())
                .collect(),
        );
    }
    (bff, cands)
}

fn generated() -> Vec<(&'static str, Generated)> {
    vec![
        ("lattice 2-D", lattice_2d(60, 50, 10.0).unwrap()),
        ("lattice 3-D", lattice_3d(14, 12, 10, 1.0).unwrap()),
        (
            "random 2-D",
            random_geometric(3000, 2, default_radius(3000, 2), 5).unwrap(),
        ),
        (
            "random 3-D",
            random_geometric(1500, 3, default_radius(1500, 3), 6).unwrap(),
        ),
    ]
}

#[test]
fn pcg_matches_the_sparse_cholesky_solution() {
    for (name, g) in generated() {
        for scaling in [false, true] {
            let (bff, cands) = bearing_problem(&g, scaling);
            let mut rng = Rng::new(11);
            let b = rng.vec(bff.nrows, 1.0);
            let exact = SparseCholesky::new(&bff, g.dim)
                .unwrap()
                .solve_checked(&bff, &b, "test")
                .unwrap();
            let h = Hierarchy::new(Csr::from_csr(&bff), g.dim, &cands, &small_coarse()).unwrap();
            assert!(h.levels().len() >= 3, "{name}: {:?}", h.levels());
            let oc = h.operator_complexity();
            assert!(oc > 1.0 && oc < 2.5, "{name}: operator complexity {oc}");
            let mut x = vec![0.0; b.len()];
            let rep = pcg(&h, &b, &mut x, &PcgOptions::default(), "test").unwrap();
            assert!(rep.relative_residual <= 1e-12, "{name}: {rep:?}");
            // Lattices take 20-30 iterations; random geometric formations in the plane have
            // nearly flexible spots (soft local modes the candidates do not span) and take
            // up to ~300 at this size.
            let bound = if name.starts_with("random 2-D") {
                400
            } else {
                60
            };
            assert!(rep.iterations < bound, "{name}: {rep:?}");
            let e = max_rel_diff(&x, &exact);
            assert!(e < 1e-7, "{name} scaling {scaling}: {e:e} after {rep:?}");
        }
    }
}

#[test]
fn lobpcg_matches_the_factored_lanczos() {
    for (name, g) in generated() {
        let (bff, cands) = bearing_problem(&g, true);
        let chol = SparseCholesky::new(&bff, g.dim).unwrap();
        let reference =
            lambda_min_factored(&bff, &chol, &LanczosOptions::default(), "test").unwrap();
        let h = Hierarchy::new(Csr::from_csr(&bff), g.dim, &cands, &small_coarse()).unwrap();
        let pair = lobpcg_smallest(&h, &LobpcgOptions::default(), "test").unwrap();
        let rel = (pair.value - reference.value).abs() / reference.value;
        assert!(
            rel < 1e-8,
            "{name}: {} vs {} ({rel:e})",
            pair.value,
            reference.value
        );
        assert!(pair.residual <= 1e-6, "{name}: {pair:?}");
        // the vector is an eigenvector: checked with an independent product
        let mut y = vec![0.0; bff.nrows];
        bff.mul_vec(&pair.vector, &mut y);
        let r: f64 = y
            .iter()
            .zip(&pair.vector)
            .map(|(a, v)| (a - pair.value * v).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(r <= 1e-6 * pair.value, "{name}: residual {r:e}");
    }
}

#[test]
fn scalar_laplacian_with_the_constant_candidate() {
    let g = lattice_2d(70, 60, 1.0).unwrap();
    let f = g.formation().unwrap();
    let lff = laplacian_sparse(&f, Block::Followers, Block::Followers);
    let ones = vec![vec![1.0; lff.nrows]];
    let h = Hierarchy::new(Csr::from_csr(&lff), 1, &ones, &small_coarse()).unwrap();
    assert!(h.levels().len() >= 3);
    let chol = SparseCholesky::new(&lff, 1).unwrap();
    let reference = lambda_min_factored(&lff, &chol, &LanczosOptions::default(), "test").unwrap();
    let pair = lobpcg_smallest(&h, &LobpcgOptions::default(), "test").unwrap();
    assert!((pair.value - reference.value).abs() < 1e-8 * reference.value);
    let b = Rng::new(3).vec(lff.nrows, 1.0);
    let exact = chol.solve_checked(&lff, &b, "test").unwrap();
    let mut x = vec![0.0; b.len()];
    pcg(&h, &b, &mut x, &PcgOptions::default(), "test").unwrap();
    assert!(max_rel_diff(&x, &exact) < 1e-8);
}

#[test]
fn the_vcycle_is_symmetric_positive_definite() {
    // x^T M y = y^T M x and x^T M x > 0 for the preconditioner M = one V-cycle, on random
    // vectors, for a bearing Laplacian (blocks of 2, three candidates) and a scalar one.
    let g = lattice_2d(40, 35, 10.0).unwrap();
    let (bff, cands) = bearing_problem(&g, true);
    let f = g.formation().unwrap();
    let lff = laplacian_sparse(&f, Block::Followers, Block::Followers);
    let cases = [
        (
            Hierarchy::new(Csr::from_csr(&bff), 2, &cands, &small_coarse()).unwrap(),
            2,
        ),
        (
            Hierarchy::new(
                Csr::from_csr(&lff),
                1,
                &[vec![1.0; lff.nrows]],
                &small_coarse(),
            )
            .unwrap(),
            1,
        ),
    ];
    let mut rng = Rng::new(77);
    for (h, block) in &cases {
        assert!(h.levels().len() >= 3, "block {block}: {:?}", h.levels());
        let n = h.matrix().nrows;
        let mut ws = h.workspace();
        for _ in 0..5 {
            let x = rng.vec(n, 1.0);
            let y = rng.vec(n, 1.0);
            let (mut mx, mut my) = (vec![0.0; n], vec![0.0; n]);
            h.vcycle(&x, &mut mx, &mut ws);
            h.vcycle(&y, &mut my, &mut ws);
            let (ymx, xmy) = (csr::dot(&y, &mx), csr::dot(&x, &my));
            let scale = csr::norm(&x) * csr::norm(&my);
            assert!(
                (ymx - xmy).abs() <= 1e-12 * scale,
                "block {block}: {ymx} vs {xmy}"
            );
            assert!(csr::dot(&x, &mx) > 0.0, "block {block}");
        }
    }
}

#[test]
fn pcg_iterations_do_not_grow_with_the_lattice() {
    let its = |side: usize| {
        let g = lattice_2d(side, side, 10.0).unwrap();
        let (bff, cands) = bearing_problem(&g, true);
        let h = Hierarchy::new(Csr::from_csr(&bff), 2, &cands, &small_coarse()).unwrap();
        let b = Rng::new(5).vec(bff.nrows, 1.0);
        let mut x = vec![0.0; b.len()];
        let rep = pcg(&h, &b, &mut x, &PcgOptions::default(), "test").unwrap();
        (rep.iterations, h.levels().len())
    };
    let (small, small_levels) = its(32);
    let (large, large_levels) = its(128);
    assert!(large_levels > small_levels, "{small_levels} {large_levels}");
    // 16 times the unknowns; the condition number of B_ff grows about 16 times
    assert!(
        (large as f64) <= 1.5 * small as f64 + 2.0,
        "{small} iterations at 32^2, {large} at 128^2"
    );
}

#[test]
fn iteration_bounds_give_structured_errors() {
    let g = lattice_2d(40, 40, 10.0).unwrap();
    let (bff, cands) = bearing_problem(&g, false);
    let h = Hierarchy::new(Csr::from_csr(&bff), 2, &cands, &small_coarse()).unwrap();
    let b = Rng::new(9).vec(bff.nrows, 1.0);
    let mut x = vec![0.0; b.len()];
    let tight = PcgOptions {
        max_iter: 3,
        rtol: 1e-12,
    };
    let err = pcg(&h, &b, &mut x, &tight, "target").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LinalgError::Numerical { .. }), "{err:?}");
    assert!(
        msg.starts_with("target:") && msg.contains("bound of 3 iterations"),
        "{msg}"
    );
    let lob = LobpcgOptions {
        max_iter: 2,
        ..Default::default()
    };
    let err = lobpcg_smallest(&h, &lob, "lambda_min(B_ff)").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LinalgError::Numerical { .. }), "{err:?}");
    assert!(
        msg.starts_with("lambda_min(B_ff):") && msg.contains("bound of 2 iterations"),
        "{msg}"
    );
}

#[test]
fn a_singular_matrix_has_a_zero_least_eigenvalue() {
    // One leader: B_ff misses the scaling about it. The coarsest level is factorised with a
    // shift and LOBPCG finds the zero eigenvalue and its vector (B_ff v ~ 0).
    let g = lattice_2d(30, 30, 1.0).unwrap();
    let f0 = g.formation().unwrap();
    let f = bearing_core::Formation::new(f0.n(), 2, f0.edges(), f0.bearings(), &[0]).unwrap();
    let bff = bearing_laplacian_sparse(&f, Block::Followers, Block::Followers);
    let mut cands = translations(f.n_followers(), 2);
    cands.push(g.positions[2..].to_vec());
    let h = Hierarchy::new(Csr::from_csr(&bff), 2, &cands, &small_coarse()).unwrap();
    let pair = lobpcg_smallest(&h, &LobpcgOptions::default(), "test").unwrap();
    assert!(pair.value.abs() < 1e-12 * h.norm_inf(), "{}", pair.value);
    // the scaling about leader 0 (at the origin) is the free motion
    let cos = csr::dot(&pair.vector, &cands[2]).abs() / csr::norm(&cands[2]);
    assert!(cos > 1.0 - 1e-8, "{cos}");
}
