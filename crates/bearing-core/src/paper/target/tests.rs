use super::*;
use crate::error::CoreError;
use crate::paper::formation::Formation;
use crate::paper::laplacian::{bearing_laplacian_dense, laplacian_dense, Block};

#[test]
fn target_reproduces_the_nominal_configuration() {
    // A rigid square with a diagonal: given two leaders at their nominal positions the
    // unique target is the nominal configuration itself.
    let p = [0.0, 0.0, 2.0, 0.0, 2.0, 1.0, 0.0, 1.0];
    let e = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)];
    let f = Formation::from_positions(&p, 2, &e, &[0, 2]).unwrap();
    let t = target(&f, &[0.0, 0.0, 2.0, 1.0], &SolverOptions::for_target()).unwrap();
    for (a, b) in t.iter().zip(p) {
        assert!((a - b).abs() < 1e-12, "{t:?}");
    }
    assert!(lambda_min_bearing_ff(&f, &SolverOptions::default()).unwrap() > 0.0);
}

#[test]
fn singular_bff_names_the_free_follower() {
    // Follower 2 only sees leader 0 along the x axis: it can slide along x.
    let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
    let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
    let err = target(&f, &[0.0, 0.0, 0.0, 1.0], &SolverOptions::for_target()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("Assumption 1") && msg.contains("follower 2"),
        "{msg}"
    );
}

#[test]
fn sparse_target_matches_dense_solve() {
    let g = crate::generators::lattice_2d(12, 9, 10.0).unwrap();
    let f = g.formation().unwrap();
    let lp: Vec<f64> = f
        .leaders()
        .iter()
        .flat_map(|&a| [g.positions[2 * a] + 0.3, g.positions[2 * a + 1] - 0.2])
        .collect();
    let dense = target_followers(&f, &lp, &SolverOptions::with_dense_limit(usize::MAX)).unwrap();
    let sparse = target_followers(&f, &lp, &SolverOptions::with_dense_limit(0)).unwrap();
    for (a, b) in dense.iter().zip(&sparse) {
        assert!((a - b).abs() < 1e-10 * (1.0 + a.abs()), "{a} {b}");
    }
    let (lambda, t, _) =
        lambda_min_and_target(&f, &lp, &SolverOptions::with_dense_limit(0)).unwrap();
    let dense_lambda =
        lambda_min_bearing_ff(&f, &SolverOptions::with_dense_limit(usize::MAX)).unwrap();
    assert!((lambda - dense_lambda).abs() < 1e-9 * dense_lambda);
    assert_eq!(t.unwrap(), sparse);
}

#[test]
fn sparse_path_refuses_singular_bff_and_names_the_free_follower() {
    // As above, on the sparse path: follower 2 slides along x.
    let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
    let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
    for dense_limit in [0, usize::MAX] {
        let msg = target_followers(
            &f,
            &[0.0, 0.0, 0.0, 1.0],
            &SolverOptions::with_dense_limit(dense_limit),
        )
        .unwrap_err()
        .to_string();
        assert!(
            msg.contains("Assumption 1") && msg.contains("follower 2"),
            "{msg}"
        );
        assert!(
            msg.contains("(1.000, 0.000)") || msg.contains("(-1.000, 0.000)"),
            "{msg}"
        );
    }
    let (lambda, t, _) = lambda_min_and_target(
        &f,
        &[0.0, 0.0, 0.0, 1.0],
        &SolverOptions::with_dense_limit(0),
    )
    .unwrap();
    assert!(lambda.abs() < 1e-9 && t.is_err());
}

#[test]
fn sparse_path_refuses_a_lattice_with_one_leader() {
    // One leader: B_ff misses the scaling about it (a whole-formation motion), singular
    // to rounding at a size where the dense null-vector search is not used.
    let g = crate::generators::lattice_2d(15, 15, 1.0).unwrap();
    let f0 = g.formation().unwrap();
    let f = Formation::new(f0.n(), 2, f0.edges(), f0.bearings(), &[0]).unwrap();
    let err = target_followers(&f, &[0.0, 0.0], &SolverOptions::with_dense_limit(0)).unwrap_err();
    assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
    assert!(
        lambda_min_bearing_ff(&f, &SolverOptions::with_dense_limit(0))
            .unwrap()
            .abs()
            < 1e-9
    );
}

#[test]
fn singular_threshold_follows_the_degree_not_the_size() {
    // Interior agents of the braced lattice have six neighbours at every size, so the
    // threshold is 1e-12 * 2 * 6 for 4 x 4 and 300 x 300 alike.
    for side in [4, 300] {
        let f = crate::generators::lattice_2d(side, side, 1.0)
            .unwrap()
            .formation()
            .unwrap();
        assert!((singular_threshold(&f) - 1.2e-11).abs() < 1e-25);
    }
}

#[test]
fn gershgorin_bounds_lambda_max_of_lff() {
    let g = crate::generators::lattice_2d(9, 7, 1.0).unwrap();
    let f = g.formation().unwrap();
    let (_, hi) = laplacian_ff_extremes(&f, &SolverOptions::with_dense_limit(usize::MAX)).unwrap();
    let (_, hi_sparse) = laplacian_ff_extremes(&f, &SolverOptions::with_dense_limit(0)).unwrap();
    assert!((hi - hi_sparse).abs() < 1e-8 * hi);
    assert!(laplacian_ff_upper_bound(&f) >= hi);
}

/// The sparse paths of every size: the factor (never the multigrid) and the multigrid
/// (a zero budget).
fn factor_only() -> SolverOptions {
    SolverOptions {
        factor_budget_bytes: usize::MAX,
        ..SolverOptions::with_dense_limit(0)
    }
}

fn multigrid_only() -> SolverOptions {
    SolverOptions {
        factor_budget_bytes: 0,
        ..SolverOptions::with_dense_limit(0)
    }
}

use bearing_linalg::test_problems::max_rel_diff as rel;

#[test]
fn multigrid_path_matches_the_factor_path() {
    for g in [
        crate::generators::lattice_2d(60, 50, 10.0).unwrap(),
        crate::generators::lattice_3d(14, 12, 10, 1.0).unwrap(),
    ] {
        let f = g.formation().unwrap();
        let d = f.dim();
        let pos = &g.positions;
        // leaders moved off their nominal positions: a target that is not the nominal one
        let lp: Vec<f64> = f
            .leaders()
            .iter()
            .enumerate()
            .flat_map(|(k, &a)| (0..d).map(move |p| pos[a * d + p] * 1.3 + 0.1 * (k + p) as f64))
            .collect();
        let (lf, tf, rf) = lambda_min_and_target(&f, &lp, &factor_only()).unwrap();
        let (lm, tm, rm) = lambda_min_and_target(&f, &lp, &multigrid_only()).unwrap();
        assert_eq!(rf.path, SolverPath::Factor);
        assert_eq!(rm.path, SolverPath::Multigrid);
        assert!(rm.levels.len() >= 2, "{:?}", rm.levels);
        let (tf, tm) = (tf.unwrap(), tm.unwrap());
        assert!(rel(&tm, &tf) < 1e-9, "dim {d}: target {:e}", rel(&tm, &tf));
        assert!((lm - lf).abs() < 1e-8 * lf, "dim {d}: {lm} vs {lf}");
        let t = target_followers(&f, &lp, &multigrid_only()).unwrap();
        assert!(rel(&t, &tf) < 1e-9);
        // lambda_min alone: the harmonic extension of a pseudo-random leader vector
        let l = lambda_min_bearing_ff(&f, &multigrid_only()).unwrap();
        assert!((l - lf).abs() < 1e-8 * lf, "dim {d}: {l} vs {lf}");
        let lo_f = lambda_min_laplacian_ff(&f, &factor_only()).unwrap().0;
        let (lo, rep) = lambda_min_laplacian_ff(&f, &multigrid_only()).unwrap();
        assert_eq!(rep.path, SolverPath::Multigrid);
        assert!((lo - lo_f).abs() < 1e-8 * lo_f, "dim {d}: {lo} vs {lo_f}");
    }
    // both ends of L_ff (plain Lanczos for lambda_max converges at this size)
    let f = crate::generators::lattice_2d(20, 15, 1.0)
        .unwrap()
        .formation()
        .unwrap();
    let (lo_f, hi_f) = laplacian_ff_extremes(&f, &factor_only()).unwrap();
    let (lo_m, hi_m) = laplacian_ff_extremes(&f, &multigrid_only()).unwrap();
    assert!((lo_m - lo_f).abs() < 1e-8 * lo_f, "{lo_m} vs {lo_f}");
    assert!((hi_m - hi_f).abs() < 1e-8 * hi_f, "{hi_m} vs {hi_f}");
}

#[test]
fn lower_bounds_are_proven_where_a_factor_is_affordable_and_zero_beyond() {
    let g = crate::generators::lattice_2d(14, 11, 1.0).unwrap();
    let f = g.formation().unwrap();
    let truth_b = bearing_laplacian_dense(&f, Block::Followers, Block::Followers)
        .symmetric_eigenvalues()
        .min();
    let truth_l = laplacian_dense(&f, Block::Followers, Block::Followers)
        .symmetric_eigenvalues()
        .min();
    let est_b = lambda_min_bearing_ff(&f, &factor_only()).unwrap();
    let est_l = lambda_min_laplacian_ff(&f, &factor_only()).unwrap().0;
    let dense = SolverOptions::with_dense_limit(usize::MAX);
    for opts in [factor_only(), dense] {
        let b = bearing_ff_lower_bound(&f, est_b, &opts).unwrap();
        let l = laplacian_ff_lower_bound(&f, est_l, &opts).unwrap();
        for (x, truth) in [(b, truth_b), (l, truth_l)] {
            assert!(x.proven() && x.bound <= truth, "{x:?} {truth}");
            assert!(truth - x.bound <= 1e-8 * truth, "{x:?} {truth}");
        }
    }
    // the multigrid path affords no factor: nothing is proven, the bound is 0
    let b = bearing_ff_lower_bound(&f, est_b, &multigrid_only()).unwrap();
    let l = laplacian_ff_lower_bound(&f, est_l, &multigrid_only()).unwrap();
    for x in [b, l] {
        assert!(!x.proven() && x.bound == 0.0 && x.attempts == 0, "{x:?}");
    }
}

#[test]
fn multigrid_path_refuses_singular_bff_and_names_the_free_motion() {
    // follower 2 slides along x (the coarsest level alone, factorised with a shift)
    let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
    let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
    let lp = [0.0, 0.0, 0.0, 1.0];
    let msg = target_followers(&f, &lp, &multigrid_only())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("Assumption 1") && msg.contains("follower 2"),
        "{msg}"
    );
    // along x (the sign of either coordinate is the vector's)
    assert!(
        (msg.contains("(1.000, ") || msg.contains("(-1.000, ")) && msg.contains("0.000) "),
        "{msg}"
    );
    // one leader on a lattice of several levels: the scaling about it is free
    let g = crate::generators::lattice_2d(50, 50, 1.0).unwrap();
    let f0 = g.formation().unwrap();
    let f = Formation::new(f0.n(), 2, f0.edges(), f0.bearings(), &[0]).unwrap();
    let (lambda, t, rep) = lambda_min_and_target(&f, &[0.3, -0.2], &multigrid_only()).unwrap();
    assert_eq!(rep.path, SolverPath::Multigrid);
    assert!(rep.levels.len() >= 2, "{:?}", rep.levels);
    assert!(lambda.abs() <= singular_threshold(&f), "{lambda}");
    let err = t.unwrap_err();
    assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
    assert!(err.to_string().contains("can move along"), "{err}");
    let err = target_followers(&f, &[0.3, -0.2], &multigrid_only()).unwrap_err();
    assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
    assert!(lambda_min_bearing_ff(&f, &multigrid_only()).unwrap().abs() < 1e-9);
}

#[test]
fn the_budget_chooses_the_factor_or_the_multigrid() {
    let g = crate::generators::lattice_2d(40, 30, 10.0).unwrap();
    let f = g.formation().unwrap();
    let lp: Vec<f64> = f
        .leaders()
        .iter()
        .flat_map(|&a| [g.positions[2 * a], g.positions[2 * a + 1]])
        .collect();
    let default = SolverOptions::with_dense_limit(0);
    let (_, _, rep) = lambda_min_and_target(&f, &lp, &default).unwrap();
    assert_eq!(rep.path, SolverPath::Factor);
    let entries = rep.predicted_factor_entries.unwrap();
    assert!(entries > 0 && entries * 8 < FACTOR_BUDGET_BYTES);
    // a budget just under the predicted factor
    let tight = SolverOptions {
        factor_budget_bytes: entries * 8 - 1,
        ..default
    };
    let (_, t, rep) = lambda_min_and_target(&f, &lp, &tight).unwrap();
    assert_eq!(rep.path, SolverPath::Multigrid);
    assert!(rep.lobpcg_iterations.is_some() && rep.pcg_iterations.len() == 2);
    t.unwrap();
    let exact = SolverOptions {
        factor_budget_bytes: entries * 8,
        ..default
    };
    let (_, _, rep) = lambda_min_and_target(&f, &lp, &exact).unwrap();
    assert_eq!(rep.path, SolverPath::Factor);
    let (_, rep) = lambda_min_laplacian_ff(&f, &default).unwrap();
    assert_eq!(rep.path, SolverPath::Factor);
    let (_, rep) = lambda_min_laplacian_ff(
        &f,
        &SolverOptions {
            factor_budget_bytes: 1,
            ..default
        },
    )
    .unwrap();
    assert_eq!(rep.path, SolverPath::Multigrid);
}

/// `lambda_min(L_ff)` by the dense eigen-solver, the reference for the cell bound.
fn dense_lambda_min_lff(f: &Formation) -> f64 {
    laplacian_dense(f, Block::Followers, Block::Followers)
        .symmetric_eigenvalues()
        .min()
}

#[test]
fn cell_bound_is_exact_when_no_edge_joins_two_cells() {
    // two paths, leader 0 - 1 - 2 and leader 3 - 4: L_ff is block diagonal by cell
    let p = [0.0, 0.0, 1.0, 0.0, 2.0, 0.5, 0.0, 3.0, 1.0, 3.5];
    let f = Formation::from_positions(&p, 2, &[(0, 1), (1, 2), (3, 4)], &[0, 3]).unwrap();
    let b = laplacian_ff_cell_bound(&f, MAX_CELL_FOLLOWERS).unwrap();
    let exact = dense_lambda_min_lff(&f);
    // the path's grounded Laplacian [[2, -1], [-1, 1]]: (3 - sqrt 5) / 2
    assert!((exact - (3.0 - 5f64.sqrt()) / 2.0).abs() < 1e-12);
    assert!(
        b.bound <= exact && b.bound > exact * (1.0 - 1e-6),
        "{b:?} vs {exact}"
    );
    assert_eq!((b.cells, b.distinct, b.largest), (2, 2, 2));
}

#[test]
fn cell_bound_is_below_lambda_min_of_lff() {
    use crate::generators::{
        lattice_2d, lattice_2d_with, lattice_3d_with, random_geometric, ring, LatticeLeaders,
    };
    for g in [
        lattice_2d_with(12, 10, 1.0, LatticeLeaders::Spaced(4)).unwrap(),
        lattice_2d_with(17, 9, 1.0, LatticeLeaders::Spaced(8)).unwrap(),
        lattice_3d_with(6, 5, 4, 1.0, LatticeLeaders::Spaced(3)).unwrap(),
        lattice_2d(6, 6, 1.0).unwrap(),
        random_geometric(150, 2, 0.2, 3).unwrap(),
        ring(40, 1.0, 2).unwrap(),
    ] {
        let f = g.formation().unwrap();
        let exact = dense_lambda_min_lff(&f);
        let b = laplacian_ff_cell_bound(&f, MAX_CELL_FOLLOWERS).unwrap();
        assert!(b.bound > 0.0 && b.bound <= exact, "{b:?} vs {exact}");
        assert_eq!(b.cells, f.leaders().len());
    }
}

#[test]
fn cell_bound_declines_cells_beyond_the_limit() {
    let f = crate::generators::lattice_2d(10, 10, 1.0)
        .unwrap()
        .formation()
        .unwrap();
    assert!(laplacian_ff_cell_bound(&f, 10).is_none());
    assert!(laplacian_ff_cell_bound(&f, 98).is_some());
}

#[test]
fn cell_bound_of_spaced_leaders_does_not_fall_with_the_size() {
    // cells are translates of a few shapes, so the bound is set by the spacing alone
    use crate::generators::{lattice_2d_with, LatticeLeaders};
    let bound = |side| {
        let g = lattice_2d_with(side, side, 1.0, LatticeLeaders::Spaced(8)).unwrap();
        laplacian_ff_cell_bound(&g.formation().unwrap(), MAX_CELL_FOLLOWERS).unwrap()
    };
    let (small, large) = (bound(32), bound(160));
    assert!(
        large.bound >= small.bound * (1.0 - 1e-9),
        "{small:?} {large:?}"
    );
    assert!(large.distinct < large.cells / 4, "{large:?}");
}
