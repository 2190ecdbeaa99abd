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
