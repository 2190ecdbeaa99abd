//! The formation generators against closed-form counts, bearing rigidity (null space of `B`),
//! Assumption 1 (`lambda_min(B_ff) > 0`), the target they imply, determinism and scale.

// Inside a module so that `cargo test -p bearing-core generators` selects every test here.
mod generators {
    use bearing_core::analysis::realisability::realisability;
    use bearing_core::generators::{
        default_radius, lattice_2d, lattice_3d, random_geometric, ring, Generated, MIN_DEGREE,
    };
    use bearing_core::paper::target::{lambda_min_bearing_ff, target, SolverOptions};
    use bearing_core::CoreError;
    use std::collections::HashSet;
    use std::time::Instant;

    /// Edges are `(i, j)` with `i < j < n`, each at most once.
    fn assert_simple(g: &Generated) {
        let n = g.n();
        let mut seen = HashSet::new();
        for &(i, j) in &g.edges {
            assert!(i < j && j < n, "edge ({i}, {j}) of {n} agents");
            assert!(seen.insert((i, j)), "edge ({i}, {j}) repeated");
        }
        assert!(g.leaders.windows(2).all(|w| w[0] < w[1]));
        assert!(g.leaders.len() < n && *g.leaders.last().unwrap() < n);
    }

    /// Bearing rigid in `R^d`: the null space of `B` is translations and scaling only.
    fn assert_bearing_rigid(g: &Generated) {
        let r = realisability(&g.formation().unwrap()).unwrap();
        assert_eq!(r.null_space_dim, g.dim + 1, "null space of B");
        assert!(r.realisable);
    }

    /// `lambda_min(B_ff) > 0`, and the target given the leaders' nominal positions is the nominal
    /// configuration (the nominal positions solve `B q = 0`; with `B_ff` nonsingular they are the
    /// only solution with those leader positions).
    fn assert_assumption1_and_target(g: &Generated) {
        let f = g.formation().unwrap();
        let lambda = lambda_min_bearing_ff(&f, &SolverOptions::default()).unwrap();
        assert!(lambda > 1e-9, "lambda_min(B_ff) = {lambda:e}");
        let d = g.dim;
        let leader_positions: Vec<f64> = f
            .leaders()
            .iter()
            .flat_map(|&a| g.positions[a * d..(a + 1) * d].to_vec())
            .collect();
        let t = target(&f, &leader_positions, &SolverOptions::for_target()).unwrap();
        let scale = g.positions.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (a, (x, y)) in t.iter().zip(&g.positions).enumerate() {
            assert!((x - y).abs() <= 1e-9 * scale, "agent {}: {x} vs {y}", a / d);
        }
    }

    fn field_of(err: CoreError) -> String {
        match err {
            CoreError::InvalidInput { field, .. } => field,
            other => panic!("expected InvalidInput, got {other}"),
        }
    }

    #[test]
    fn lattice_2d_counts_and_geometry() {
        for (nx, ny) in [(2, 2), (3, 2), (2, 5), (6, 4), (30, 17)] {
            let g = lattice_2d(nx, ny, 2.5).unwrap();
            assert_eq!(g.n(), nx * ny);
            assert_eq!(
                g.edges.len(),
                (nx - 1) * ny + nx * (ny - 1) + (nx - 1) * (ny - 1)
            );
            assert_eq!(g.leaders, vec![0, nx * ny - 1]);
            assert_simple(&g);
            // every edge is an axis step or the (+1, +1) diagonal of a cell, of length 2.5 or
            // 2.5 sqrt(2)
            for &(i, j) in &g.edges {
                let dx = g.positions[2 * j] - g.positions[2 * i];
                let dy = g.positions[2 * j + 1] - g.positions[2 * i + 1];
                let step = [(2.5, 0.0), (0.0, 2.5), (2.5, 2.5)];
                assert!(step.contains(&(dx, dy)), "edge ({i}, {j}): ({dx}, {dy})");
            }
            // row-major order: agent y nx + x at spacing (x, y)
            let a = nx * (ny - 1) + 1;
            assert_eq!(
                &g.positions[2 * a..2 * a + 2],
                &[2.5, 2.5 * (ny - 1) as f64]
            );
        }
    }

    #[test]
    fn lattice_2d_is_rigid_and_two_corners_fix_it() {
        for (nx, ny) in [(2, 2), (3, 2), (4, 4), (7, 3)] {
            let g = lattice_2d(nx, ny, 1.0).unwrap();
            assert_bearing_rigid(&g);
            assert_assumption1_and_target(&g);
        }
        assert_assumption1_and_target(&lattice_2d(12, 9, 0.7).unwrap());
    }

    #[test]
    fn lattice_3d_counts() {
        for (nx, ny, nz) in [(2, 2, 2), (3, 2, 2), (2, 4, 3), (5, 4, 6)] {
            let g = lattice_3d(nx, ny, nz, 1.0).unwrap();
            assert_eq!(g.n(), nx * ny * nz);
            let axes = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1);
            let faces =
                (nx - 1) * (ny - 1) * nz + (nx - 1) * ny * (nz - 1) + nx * (ny - 1) * (nz - 1);
            assert_eq!(g.edges.len(), axes + faces);
            assert_eq!(g.leaders, vec![0, g.n() - 1]);
            assert_simple(&g);
        }
    }

    #[test]
    fn lattice_3d_is_rigid_and_two_opposite_corners_suffice() {
        for (nx, ny, nz) in [(2, 2, 2), (3, 2, 2), (3, 3, 3), (4, 2, 3)] {
            let g = lattice_3d(nx, ny, nz, 1.5).unwrap();
            assert_bearing_rigid(&g);
            assert_assumption1_and_target(&g);
        }
        assert_assumption1_and_target(&lattice_3d(5, 4, 4, 1.0).unwrap());
    }

    #[test]
    fn ring_counts_rigidity_and_leaders() {
        for (n, chords) in [(4, 2), (5, 2), (6, 3), (9, 3), (12, 2), (40, 4)] {
            let g = ring(n, 3.0, chords).unwrap();
            assert_eq!(g.n(), n);
            let expected = if 2 * chords == n {
                n * (chords - 1) + n / 2
            } else {
                n * chords
            };
            assert_eq!(g.edges.len(), expected, "n = {n}, chords = {chords}");
            assert_simple(&g);
            assert_eq!(g.leaders, vec![0, n / 2]);
            for a in 0..n {
                let r = g.positions[2 * a].hypot(g.positions[2 * a + 1]);
                assert!((r - 3.0).abs() < 1e-12);
            }
            assert_bearing_rigid(&g);
            assert_assumption1_and_target(&g);
        }
    }

    #[test]
    fn a_plain_cycle_is_flexible_but_alternate_leaders_fix_it() {
        for n in [3, 4, 7, 10] {
            let g = ring(n, 1.0, 1).unwrap();
            assert_eq!(g.edges.len(), n);
            assert_eq!(g.leaders, (0..n).step_by(2).collect::<Vec<_>>());
            let r = realisability(&g.formation().unwrap()).unwrap();
            if n > 3 {
                assert!(r.null_space_dim > 3, "a cycle of {n} is flexible");
            }
            assert_assumption1_and_target(&g);
        }
    }

    fn brute_force_pairs(g: &Generated, radius: f64) -> HashSet<(usize, usize)> {
        let (n, d) = (g.n(), g.dim);
        let mut out = HashSet::new();
        for i in 0..n {
            for j in i + 1..n {
                let d2: f64 = (0..d)
                    .map(|p| (g.positions[i * d + p] - g.positions[j * d + p]).powi(2))
                    .sum();
                if d2 < radius * radius {
                    out.insert((i, j));
                }
            }
        }
        out
    }

    fn connected(g: &Generated) -> bool {
        let n = g.n();
        let mut adj = vec![Vec::new(); n];
        for &(i, j) in &g.edges {
            adj[i].push(j);
            adj[j].push(i);
        }
        let mut seen = vec![false; n];
        let mut stack = vec![0];
        seen[0] = true;
        while let Some(a) = stack.pop() {
            for &b in &adj[a] {
                if !seen[b] {
                    seen[b] = true;
                    stack.push(b);
                }
            }
        }
        seen.iter().all(|&s| s)
    }

    #[test]
    fn random_geometric_edges_degrees_and_connectivity() {
        for (n, dim, radius, seed) in [
            (200, 2, 0.12, 1),
            (300, 2, 0.05, 2), // below the connectivity threshold: many components
            (150, 3, 0.25, 3),
            (3, 2, 0.01, 4),
            (60, 4, 0.5, 5),
        ] {
            let g = random_geometric(n, dim, radius, seed).unwrap();
            assert_eq!((g.n(), g.dim), (n, dim));
            assert_simple(&g);
            assert!(g.positions.iter().all(|&x| (0.0..1.0).contains(&x)));
            let edges: HashSet<_> = g.edges.iter().copied().collect();
            let close = brute_force_pairs(&g, radius);
            assert!(
                close.is_subset(&edges),
                "a pair closer than the radius is missing"
            );
            let mut degree = vec![0; n];
            for &(i, j) in &g.edges {
                degree[i] += 1;
                degree[j] += 1;
            }
            assert!(degree.iter().all(|&k| k >= MIN_DEGREE.min(n - 1)));
            assert!(connected(&g), "n = {n}, radius = {radius}");
        }
    }

    #[test]
    fn random_geometric_satisfies_assumption1() {
        for seed in 0..6 {
            for (n, dim) in [(40, 2), (150, 2), (60, 3)] {
                let g = random_geometric(n, dim, default_radius(n, dim), seed).unwrap();
                assert_simple(&g);
                assert_assumption1_and_target(&g);
            }
        }
        // sparse: below the rigidity threshold leaders are added where the graph is flexible
        let g = random_geometric(120, 2, 0.06, 9).unwrap();
        assert!(g.leaders.len() > 2);
        assert_assumption1_and_target(&g);
    }

    #[test]
    fn random_geometric_numbers_neighbours_nearby() {
        // beyond the size at which Assumption 1 is checked: the two corners are the leaders
        let n = 50_000;
        let g = random_geometric(n, 2, default_radius(n, 2), 7).unwrap();
        assert_eq!(g.leaders, vec![0, n - 1]);
        assert!(connected(&g));
        let mean_gap =
            g.edges.iter().map(|&(i, j)| (j - i) as f64).sum::<f64>() / g.edges.len() as f64;
        // random numbering would give n / 3 on average
        assert!(mean_gap < n as f64 / 100.0, "mean |i - j| = {mean_gap}");
    }

    #[test]
    fn generators_are_deterministic() {
        assert_eq!(
            random_geometric(500, 2, 0.08, 11).unwrap(),
            random_geometric(500, 2, 0.08, 11).unwrap()
        );
        assert_ne!(
            random_geometric(500, 2, 0.08, 11).unwrap().positions,
            random_geometric(500, 2, 0.08, 12).unwrap().positions
        );
        assert_eq!(
            lattice_3d(3, 4, 5, 1.0).unwrap(),
            lattice_3d(3, 4, 5, 1.0).unwrap()
        );
        assert_eq!(ring(30, 2.0, 3).unwrap(), ring(30, 2.0, 3).unwrap());
    }

    #[test]
    fn bad_arguments_name_the_argument() {
        assert_eq!(field_of(lattice_2d(1, 5, 1.0).unwrap_err()), "nx");
        assert_eq!(field_of(lattice_2d(5, 0, 1.0).unwrap_err()), "ny");
        assert_eq!(field_of(lattice_2d(5, 5, 0.0).unwrap_err()), "spacing");
        assert_eq!(field_of(lattice_2d(5, 5, f64::NAN).unwrap_err()), "spacing");
        assert_eq!(field_of(lattice_2d(5, 5, 1e-14).unwrap_err()), "spacing");
        assert_eq!(field_of(lattice_2d(5, 5, 1e308).unwrap_err()), "spacing");
        assert_eq!(
            field_of(lattice_2d(usize::MAX, 3, 1.0).unwrap_err()),
            "(nx, ny)"
        );
        assert_eq!(field_of(lattice_3d(2, 2, 1, 1.0).unwrap_err()), "nz");
        assert_eq!(
            field_of(lattice_3d(1000, 1000, 1000, 1.0).unwrap_err()),
            "(nx, ny, nz)"
        );
        assert_eq!(field_of(ring(2, 1.0, 1).unwrap_err()), "n");
        assert_eq!(field_of(ring(6, 1.0, 4).unwrap_err()), "chords");
        assert_eq!(field_of(ring(6, 1.0, 0).unwrap_err()), "chords");
        assert_eq!(field_of(ring(6, -1.0, 2).unwrap_err()), "radius");
        assert_eq!(field_of(random_geometric(2, 2, 0.1, 0).unwrap_err()), "n");
        assert_eq!(
            field_of(random_geometric(10, 1, 0.1, 0).unwrap_err()),
            "dim"
        );
        assert_eq!(
            field_of(random_geometric(10, 7, 0.1, 0).unwrap_err()),
            "dim"
        );
        assert_eq!(
            field_of(random_geometric(10, 2, 0.0, 0).unwrap_err()),
            "radius"
        );
        let err = random_geometric(1_000_000, 2, 0.5, 0).unwrap_err();
        assert!(err.to_string().contains("edges"), "{err}");
    }

    #[test]
    fn lattice_2d_of_100_thousand_agents() {
        let t = Instant::now();
        let g = lattice_2d(400, 250, 1.0).unwrap();
        assert_eq!(g.n(), 100_000);
        assert_eq!(g.edges.len(), 399 * 250 + 400 * 249 + 399 * 249);
        assert!(t.elapsed().as_secs_f64() < 2.0, "{:?}", t.elapsed());
    }

    #[test]
    #[ignore = "about a second in a debug build; run with --release --ignored"]
    fn a_million_agents() {
        let t = Instant::now();
        let g = lattice_2d(1000, 1000, 1.0).unwrap();
        assert_eq!(g.n(), 1_000_000);
        assert_eq!(g.edges.len(), 2 * 999 * 1000 + 999 * 999);
        let f = g.formation().unwrap();
        assert_eq!(f.n_followers(), 999_998);
        println!(
            "lattice_2d(1000, 1000) and its formation: {:?}",
            t.elapsed()
        );
        let t = Instant::now();
        let g = random_geometric(1_000_000, 2, default_radius(1_000_000, 2), 0).unwrap();
        assert_simple(&g);
        println!("random_geometric(10^6, 2): {:?}", t.elapsed());
    }
}
