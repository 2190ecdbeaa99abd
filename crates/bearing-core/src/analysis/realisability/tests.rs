//! Tests of `realisability`: against closed forms, independent computations and laws.

use super::*;
use crate::problems::{lattice_3d, seed_edges_and_bearings};

/// Bearings of `q` on the edges of `f`, as unit vectors.
fn bearings_of(f: &Formation, q: &[f64]) -> Vec<f64> {
    let d = f.dim();
    f.edges()
        .iter()
        .flat_map(|&(i, j)| {
            let v: Vec<f64> = (0..d).map(|p| q[i * d + p] - q[j * d + p]).collect();
            let s = norm(&v);
            v.into_iter().map(move |x| x / s)
        })
        .collect()
}

/// The witness meets every bearing to 1e-9, has centroid 0 and least pairwise distance 1.
fn assert_witness(f: &Formation, w: &[f64]) {
    let (n, d) = (f.n(), f.dim());
    assert_eq!(w.len(), n * d);
    let g = bearings_of(f, w);
    for (e, (got, want)) in g.chunks(d).zip(f.bearings().chunks(d)).enumerate() {
        let miss = got
            .iter()
            .zip(want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(miss < 1e-9, "edge {e}: {got:?} vs {want:?}");
    }
    for p in 0..d {
        assert!((0..n).map(|i| w[i * d + p]).sum::<f64>().abs() < 1e-9);
    }
    let closest = closest_pair(w, n, d);
    assert!((closest - 1.0).abs() < 1e-12, "least distance {closest}");
}

/// `p` with its centroid at 0 and least pairwise distance 1.
fn normalised(p: &[f64], d: usize) -> Vec<f64> {
    let n = p.len() / d;
    let mut q = p.to_vec();
    for c in 0..d {
        let mean = (0..n).map(|i| q[i * d + c]).sum::<f64>() / n as f64;
        (0..n).for_each(|i| q[i * d + c] -= mean);
    }
    let closest = closest_pair(&q, n, d);
    q.iter().map(|x| x / closest).collect()
}

#[test]
fn square_with_a_diagonal_is_realisable_and_rigid() {
    let p = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
    let e = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)];
    let f = Formation::from_positions(&p, 2, &e, &[0, 1]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(r.realisable);
    // Translations (2) and scaling (1): infinitesimally bearing rigid.
    assert_eq!(r.null_space_dim, 3);
    assert!(r.coincident_groups.is_empty() && r.unmet_edges.is_empty());
    assert!(r.margin > 0.1, "{}", r.margin);
    let w = r.witness.unwrap();
    assert_witness(&f, &w);
    // Rigid: the only configurations are translated, positively scaled copies of the
    // nominal one, so after the same normalisation they agree.
    for (a, b) in w.iter().zip(normalised(&p, 2)) {
        assert!((a - b).abs() < 1e-9, "{w:?}");
    }
}

#[test]
fn lattice_and_tetrahedron_in_three_dimensions() {
    let f = lattice_3d(2, 2, 2, 7).unwrap().formation;
    let r = realisability(&f).unwrap();
    assert!(r.realisable);
    assert_eq!(r.null_space_dim, 4);
    let w = r.witness.unwrap();
    assert_witness(&f, &w);
    // Nominal lattice positions, as lattice_3d lays them out: agent (z*2 + y)*2 + x.
    let p: Vec<f64> = (0..8)
        .flat_map(|a| [(a % 2) as f64, ((a / 2) % 2) as f64, (a / 4) as f64])
        .collect();
    for (a, b) in w.iter().zip(normalised(&p, 3)) {
        assert!((a - b).abs() < 1e-9);
    }

    let p = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.3, 0.9, 0.0, 0.4, 0.3, 0.8];
    let e = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let f = Formation::from_positions(&p, 3, &e, &[0, 1]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(r.realisable && r.null_space_dim == 4);
    let w = r.witness.unwrap();
    assert_witness(&f, &w);
    for (a, b) in w.iter().zip(normalised(&p, 3)) {
        assert!((a - b).abs() < 1e-9);
    }
}

/// The seed's printed bearings, solved by hand with q_0 = 0 (0-based agents):
/// (2,0) g = (1,0) puts q_2 = (a, 0); (3,0) g ~ (1,-1) puts q_3 = (b, -b) and (2,3)
/// g = (0,1) makes b = a; (3,1) g = (1,0) and (2,1) g ~ (1,1) give q_1 = (0, -a);
/// (2,4) g = (1,0) puts q_4 on the x-axis and (4,1) g = (0,1) makes its x zero: q_4 = 0 =
/// q_0. Then (3,5) and (2,5) give q_5 = (2a, -a), and (3,4), (4,5), (5,0) hold. Every
/// signed length is a positive multiple of a, so no orientation conflicts; the null
/// space is translations plus a: dimension 3.
fn seed_by_hand(a: f64) -> Vec<f64> {
    vec![0.0, 0.0, 0.0, -a, a, 0.0, a, -a, 0.0, 0.0, 2.0 * a, -a]
}

#[test]
fn seed_bearings_force_agent_four_onto_agent_zero() {
    let (edges, bearings) = seed_edges_and_bearings();
    let f = Formation::new(6, 2, &edges, &bearings, &[0, 1]).unwrap();
    // The hand solution is in the null space of B (an independent check of it).
    let b = bearing_laplacian_dense(&f, Block::All, Block::All);
    let q = DMatrix::from_column_slice(12, 1, &seed_by_hand(1.0));
    assert!((&b * q).amax() < 1e-12);
    let r = realisability(&f).unwrap();
    assert!(!r.realisable && r.witness.is_none());
    assert_eq!(r.null_space_dim, 3);
    assert_eq!(r.coincident_groups, vec![vec![0, 4]]);
    // No edge joins 0 and 4, and every signed length is a positive multiple of a.
    assert!(r.unmet_edges.is_empty(), "{:?}", r.unmet_edges);
    assert!(r.margin > MARGIN_TOLERANCE);
}

#[test]
fn seed_with_one_bearing_reversed_names_that_edge() {
    // Rigid, so every signed length is a fixed multiple of one scale: reversing g*_61
    // (edge 11) makes it the only edge that cannot be met, and the only minimal set.
    let (edges, mut bearings) = seed_edges_and_bearings();
    bearings[22..24].iter_mut().for_each(|x| *x = -*x);
    let f = Formation::new(6, 2, &edges, &bearings, &[0, 1]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(!r.realisable);
    assert_eq!(r.coincident_groups, vec![vec![0, 4]]);
    assert_eq!(r.unmet_edges, vec![11]);
    assert!(r.margin <= MARGIN_TOLERANCE);
}

#[test]
fn reversed_triangle_edge_is_the_one_reported() {
    // q_0 - q_1 = t_01 (1, 0), q_1 - q_2 = t_12 (0, 1), q_2 - q_0 = t_20 (1, 1)/sqrt 2.
    // Summing: t_01 = t_12 = -t_20 / sqrt 2, so t_20 > 0 forces the others negative.
    // Dropping edge 2 leaves a satisfiable pair; dropping 0 or 1 leaves t_20 against the
    // other, so {2} is the only minimal set.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let e = [(0, 1), (1, 2), (2, 0)];
    let g = [1.0, 0.0, 0.0, 1.0, s, s];
    let f = Formation::new(3, 2, &e, &g, &[0]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(!r.realisable && r.witness.is_none());
    assert_eq!(r.null_space_dim, 3);
    assert!(r.coincident_groups.is_empty());
    assert_eq!(r.unmet_edges, vec![2]);
    assert!(r.margin <= MARGIN_TOLERANCE, "{}", r.margin);
    // With the right sign the same triangle is realisable.
    let f = Formation::new(3, 2, &e, &[1.0, 0.0, 0.0, 1.0, -s, -s], &[0]).unwrap();
    assert!(realisability(&f).unwrap().realisable);
}

#[test]
fn edges_forced_to_zero_length() {
    // q_0 - q_1, q_0 - q_2 and q_0 - q_3 horizontal; q_1 - q_2 and q_2 - q_3 vertical.
    // q_1 - q_2 = (q_0 - q_2) - (q_0 - q_1) is then horizontal and vertical, so zero, and
    // likewise q_2 - q_3: agents 1, 2, 3 coincide, edges 1 = (1, 2) and 4 = (2, 3) cannot
    // be met; the horizontal ones can.
    let e = [(0, 1), (1, 2), (0, 2), (0, 3), (2, 3)];
    let g = [1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0];
    let f = Formation::new(4, 2, &e, &g, &[0]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(!r.realisable && r.witness.is_none());
    assert_eq!(r.coincident_groups, vec![vec![1, 2, 3]]);
    assert_eq!(r.unmet_edges, vec![1, 4]);
    // Translations (2) and the one horizontal length.
    assert_eq!(r.null_space_dim, 3);
    assert!(r.margin > MARGIN_TOLERANCE);
}

#[test]
fn four_cycle_without_diagonal_is_flexible_but_realisable() {
    // Horizontal sides and vertical sides, lengths free: translations (2), width and
    // height (2), so dimension 4 > d + 1.
    let p = [0.0, 0.0, 2.0, 0.0, 2.0, 1.0, 0.0, 1.0];
    let e = [(0, 1), (1, 2), (2, 3), (3, 0)];
    let f = Formation::from_positions(&p, 2, &e, &[0]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(r.realisable);
    assert_eq!(r.null_space_dim, 4);
    let w = r.witness.unwrap();
    assert_witness(&f, &w);
    // Meeting the bearings makes it an axis-aligned rectangle: opposite sides equal.
    let side = |i: usize, j: usize| distance(&w, 2, i, j);
    assert!((side(0, 1) - side(2, 3)).abs() < 1e-9);
    assert!((side(1, 2) - side(3, 0)).abs() < 1e-9);
}

#[test]
fn flexible_chain_separates_agents_the_bearings_do_not_tie() {
    // A path 0-1-2 with g*_01 = (1, 0), g*_12 = (-1, 0): q_0 - q_2 = (t_01 - t_12, 0), so
    // agents 0 and 2 coincide exactly when the two lengths are equal, which is what a
    // max-min program likes best; a generic witness must still separate them. Null
    // space: translations (2), t_01 and t_12 (2).
    let e = [(0, 1), (1, 2)];
    let g = [1.0, 0.0, -1.0, 0.0];
    let f = Formation::new(3, 2, &e, &g, &[0]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(r.realisable);
    assert_eq!(r.null_space_dim, 4);
    assert!(r.coincident_groups.is_empty());
    let w = r.witness.unwrap();
    assert_witness(&f, &w);
}

/// Random points and a random connected graph (a random spanning tree plus extra edges
/// with probability `density`).
fn random_formation(rng: &mut Rng, n: usize, d: usize, density: f64) -> (Vec<f64>, Formation) {
    let p = rng.vec(n * d, 1.0);
    let mut edges = Vec::new();
    for i in 1..n {
        edges.push(((rng.uniform() * i as f64) as usize, i));
    }
    for i in 0..n {
        for j in i + 1..n {
            if rng.uniform() < density && !edges.contains(&(i, j)) {
                edges.push((i, j));
            }
        }
    }
    let f = Formation::from_positions(&p, d, &edges, &[0]).unwrap();
    (p, f)
}

#[test]
fn bearings_of_any_distinct_configuration_are_realisable() {
    // The nominal positions themselves meet every bearing with distinct agents, so every
    // formation built from positions must come out realisable, rigid or not.
    let mut rng = Rng::new(11);
    for trial in 0..40 {
        let d = 2 + trial % 2;
        let n = 3 + trial % 9;
        let density = [0.0, 0.2, 0.5, 1.0][trial % 4];
        let (_, f) = random_formation(&mut rng, n, d, density);
        let r = realisability(&f).unwrap();
        assert!(r.realisable, "trial {trial}: {r:?}");
        assert!(r.coincident_groups.is_empty() && r.unmet_edges.is_empty());
        assert!(r.margin > MARGIN_TOLERANCE && r.margin <= 1.0);
        assert!(r.null_space_dim > d, "trial {trial}");
        assert_witness(&f, r.witness.as_ref().unwrap());
    }
    // Two separate triangles: each rigid on its own, so 2 (d + 1) = 6.
    let p = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 5.0, 5.0, 6.0, 5.0, 5.0, 7.0];
    let e = [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3)];
    let f = Formation::from_positions(&p, 2, &e, &[0]).unwrap();
    let r = realisability(&f).unwrap();
    assert!(r.realisable && r.null_space_dim == 6);
    assert_witness(&f, r.witness.as_ref().unwrap());
}

#[test]
fn one_reversed_bearing_of_a_rigid_formation_is_named() {
    // Complete graphs on random points are bearing rigid: every configuration meeting the
    // bearings up to sign is a p + translation, so t_e = a |p_i - p_j| for every edge but
    // the reversed one, whose sign is opposite. Only it can be left out with the rest
    // met, so it is the answer.
    let mut rng = Rng::new(5);
    for trial in 0..12 {
        let (d, n) = (2 + trial % 2, 4 + trial % 4);
        let p = rng.vec(n * d, 1.0);
        let edges: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
        let rigid = Formation::from_positions(&p, d, &edges, &[0]).unwrap();
        let flipped = (rng.uniform() * edges.len() as f64) as usize;
        let mut g = rigid.bearings().to_vec();
        g[flipped * d..(flipped + 1) * d]
            .iter_mut()
            .for_each(|x| *x = -*x);
        let f = Formation::new(n, d, &edges, &g, &[0]).unwrap();
        let r = realisability(&f).unwrap();
        assert_eq!(r.null_space_dim, d + 1, "trial {trial}");
        assert!(!r.realisable && r.coincident_groups.is_empty());
        assert_eq!(r.unmet_edges, vec![flipped], "trial {trial}");
        assert_eq!(r.margin, 0.0);
    }
}

#[test]
fn flipping_the_unmet_edges_repairs_random_conflicts() {
    // Flip random bearings of random (often flexible) formations. In the best
    // configuration found, every edge outside unmet_edges is met and those in it are
    // reversed (or, non-generically, of zero length), so flipping exactly them must give
    // bearings that can all be met with the right direction.
    let mut rng = Rng::new(23);
    let mut conflicts = 0;
    for trial in 0..40 {
        let d = 2 + trial % 2;
        let (_, nominal) = random_formation(&mut rng, 5 + trial % 6, d, 0.3);
        let mut g = nominal.bearings().to_vec();
        for e in 0..nominal.edges().len() {
            if rng.uniform() < 0.25 {
                g[e * d..(e + 1) * d].iter_mut().for_each(|x| *x = -*x);
            }
        }
        let f = Formation::new(nominal.n(), d, nominal.edges(), &g, &[0]).unwrap();
        let r = realisability(&f).unwrap();
        assert!(r.coincident_groups.is_empty(), "trial {trial}");
        assert_eq!(r.realisable, r.unmet_edges.is_empty(), "trial {trial}");
        if r.realisable {
            continue;
        }
        conflicts += 1;
        for &e in &r.unmet_edges {
            g[e * d..(e + 1) * d].iter_mut().for_each(|x| *x = -*x);
        }
        let repaired = Formation::new(nominal.n(), d, nominal.edges(), &g, &[0]).unwrap();
        let r = realisability(&repaired).unwrap();
        assert!(r.margin > MARGIN_TOLERANCE, "trial {trial}: {r:?}");
    }
    assert!(conflicts > 10, "only {conflicts} conflicting trials");
}

#[test]
fn refuses_formations_beyond_the_dense_limit() {
    let n = DENSE_LIMIT / 2 + 1;
    let edges: Vec<(usize, usize)> = (0..n - 1).map(|i| (i, i + 1)).collect();
    let bearings = [1.0, 0.0].repeat(n - 1);
    let f = Formation::new(n, 2, &edges, &bearings, &[0]).unwrap();
    let err = realisability(&f).unwrap_err();
    assert!(matches!(err, CoreError::InvalidInput { .. }));
    assert!(err.to_string().contains("3000"), "{err}");
}
