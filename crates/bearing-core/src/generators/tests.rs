//! Tests of `generators`: against closed forms, independent computations and laws.

use super::leaders::complete_leaders;
use super::random::{unit_ball_volume, CellGrid};
use super::*;
use crate::paper::target::{lambda_min_bearing_ff, SolverOptions};

#[test]
fn completion_makes_a_dangling_follower_a_leader() {
    // A rigid square with a diagonal plus agent 4 hanging from agent 2 by one edge.
    let p = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 2.0, 1.5];
    let e = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (2, 4)];
    let f = Formation::from_positions(&p, 2, &e, &[0, 1]).unwrap();
    assert!(lambda_min_bearing_ff(&f, &SolverOptions::default()).unwrap() < 1e-12);
    let leaders = complete_leaders(&f);
    assert_eq!(leaders, vec![0, 1, 4]);
    let g = Formation::from_positions(&p, 2, &e, &leaders).unwrap();
    assert!(lambda_min_bearing_ff(&g, &SolverOptions::default()).unwrap() > 0.1);
}

#[test]
fn completion_keeps_leaders_of_a_rigid_formation() {
    let g = lattice_2d(4, 3, 1.0).unwrap();
    assert_eq!(complete_leaders(&g.formation().unwrap()), g.leaders);
}

#[test]
fn unit_ball_volumes() {
    let pi = std::f64::consts::PI;
    for (d, v) in [(2, pi), (3, 4.0 * pi / 3.0), (4, pi * pi / 2.0)] {
        assert!((unit_ball_volume(d) - v).abs() < 1e-12);
    }
}

#[test]
fn nearest_matches_brute_force() {
    let mut rng = Rng::new(5);
    let raw: Vec<f64> = (0..400).map(|_| rng.uniform()).collect();
    let grid = CellGrid::new(raw, 2, 0.07);
    for i in [0, 17, 199] {
        let got = grid.nearest(i, 4, |j| j % 3 != 0);
        let mut all: Vec<(f64, usize)> = (0..200)
            .filter(|&j| j != i && j % 3 != 0)
            .map(|j| (grid.distance2(i, j), j))
            .collect();
        all.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(got, all[..4].to_vec());
    }
}

/// The lattice coordinates of agent `a` (row-major, `x` fastest).
fn coordinates(a: usize, sides: &[usize]) -> Vec<usize> {
    let mut rest = a;
    sides
        .iter()
        .map(|&m| {
            let c = rest % m;
            rest /= m;
            c
        })
        .collect()
}

/// Spaced leaders: one in each block of `k` along every axis (blocks found by integer
/// division), at the block's centre, and nowhere else.
fn assert_one_leader_per_block(g: &Generated, sides: &[usize], k: usize) {
    let blocks: Vec<usize> = sides.iter().map(|&m| m.div_ceil(k)).collect();
    assert_eq!(g.leaders.len(), blocks.iter().product::<usize>());
    let mut seen = std::collections::HashSet::new();
    for &l in &g.leaders {
        let c = coordinates(l, sides);
        let block: Vec<usize> = c.iter().map(|x| x / k).collect();
        assert!(seen.insert(block.clone()), "two leaders in block {block:?}");
        for ((&x, &b), &m) in c.iter().zip(&block).zip(sides) {
            let (start, end) = (b * k, ((b + 1) * k).min(m));
            // twice the offset from the block's middle, (start + end - 1) / 2, is 0 or -1
            let twice = 2 * x as i64 - (start + end - 1) as i64;
            assert!(twice == 0 || twice == -1, "leader {l} at {c:?}");
        }
    }
}

#[test]
fn spaced_leaders_sit_one_per_block() {
    for (nx, ny, k) in [(16, 16, 8), (17, 9, 8), (20, 13, 3), (5, 4, 2)] {
        let g = lattice_2d_with(nx, ny, 1.0, LatticeLeaders::Spaced(k)).unwrap();
        assert_one_leader_per_block(&g, &[nx, ny], k);
    }
    let g = lattice_3d_with(9, 8, 5, 1.0, LatticeLeaders::Spaced(4)).unwrap();
    assert_one_leader_per_block(&g, &[9, 8, 5], 4);
}

#[test]
fn spaced_leaders_need_no_completion() {
    // the completion's Cholesky of B_ff finds no follower free to move: Assumption 1 holds
    for g in [
        lattice_2d_with(17, 9, 1.0, LatticeLeaders::Spaced(4)).unwrap(),
        lattice_2d_with(3, 2, 1.0, LatticeLeaders::Spaced(5)).unwrap(),
        lattice_3d_with(6, 5, 4, 1.0, LatticeLeaders::Spaced(3)).unwrap(),
    ] {
        assert_eq!(complete_leaders(&g.formation().unwrap()), g.leaders);
    }
}

#[test]
fn one_block_adds_the_far_corner() {
    let g = lattice_2d_with(5, 4, 1.0, LatticeLeaders::Spaced(8)).unwrap();
    // the centre (2, 1) and the corner (4, 3)
    assert_eq!(g.leaders, vec![5 + 2, 19]);
    let g = lattice_3d_with(2, 2, 2, 1.0, LatticeLeaders::Spaced(2)).unwrap();
    assert_eq!(g.leaders, vec![0, 7]);
}

#[test]
fn corners_are_the_default() {
    assert_eq!(
        lattice_2d(6, 5, 1.0).unwrap(),
        lattice_2d_with(6, 5, 1.0, LatticeLeaders::default()).unwrap()
    );
    assert_eq!(lattice_3d(3, 3, 2, 1.0).unwrap().leaders, vec![0, 17]);
}

#[test]
fn leader_spacing_below_two_is_refused() {
    for k in [0, 1] {
        match lattice_2d_with(4, 4, 1.0, LatticeLeaders::Spaced(k)) {
            Err(CoreError::InvalidInput { field, .. }) => assert_eq!(field, "leader_spacing"),
            other => panic!("expected InvalidInput, got {other:?}"),
        }
        assert!(lattice_3d_with(4, 4, 4, 1.0, LatticeLeaders::Spaced(k)).is_err());
    }
}

#[test]
fn spaced_leaders_keep_lambda_min_bff_from_falling() {
    // with corner leaders lambda_min(B_ff) falls like 1 / n; with a leader per block it is
    // set by the block, so it must not fall as the lattice grows
    let opts = SolverOptions::default();
    let lambda = |side: usize, leaders| {
        let f = lattice_2d_with(side, side, 1.0, leaders)
            .unwrap()
            .formation()
            .unwrap();
        lambda_min_bearing_ff(&f, &opts).unwrap()
    };
    let spaced: Vec<f64> = [16, 32, 48]
        .iter()
        .map(|&s| lambda(s, LatticeLeaders::Spaced(8)))
        .collect();
    for w in spaced.windows(2) {
        assert!(w[1] >= w[0] * (1.0 - 1e-9), "{spaced:?}");
    }
    let corners = lambda(48, LatticeLeaders::Corners);
    assert!(spaced[2] > 10.0 * corners, "{spaced:?} against {corners:e}");
}
