//! Property tests of the builders: random graphs, bearings, indices, NaNs and gains fed to
//! `Formation`, `LeaderSystem`, `Controller`, `Model` and `Scenario`. None may panic; each
//! either succeeds with finite, consistent contents or refuses with
//! `CoreError::InvalidInput` naming a field (the Riccati solve and a short run may also end
//! in the other structured errors, never in a panic).
//!
//! Case counts are small and the sizes tiny so that `cargo test --workspace` stays fast.

use bearing_core::{
    simulate, Controller, CoreError, ElModel, Formation, Initial, InitialObserver,
    InitialParameters, InitialVelocity, LeaderSystem, Model, Scenario, SimOptions,
};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// A fixed seed, so that the suite is the same on every run (a random one found the
/// NaN-sorting panic of nalgebra's ordered SVD); set `PROPTEST_RNG_SEED` to explore others.
fn config(cases: u32) -> ProptestConfig {
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x6265_6172_696e_6773);
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

/// Mostly ordinary numbers, now and then one of the values that break things.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        40 => -3.0..3.0f64,
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
    ]
}

/// A unit vector (mostly), a slightly perturbed one, or any vector at all.
fn bearing(dim: usize) -> impl Strategy<Value = Vec<f64>> {
    let raw = proptest::collection::vec(number(), dim);
    (raw, 0..12u8, -2e-6..2e-6f64).prop_map(|(v, how, wiggle)| {
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        match how {
            0 => v,
            1 if norm.is_finite() && norm > 1e-3 => {
                v.iter().map(|x| x / norm * (1.0 + wiggle)).collect()
            }
            _ if norm.is_finite() && norm > 1e-3 => v.iter().map(|x| x / norm).collect(),
            _ => v,
        }
    })
}

/// `(n, edges, leaders)`: usually a simple graph on `n` agents with a proper subset of
/// leaders, sometimes with one defect spliced in (a self-loop, a repeated or reversed edge,
/// an index out of range, an agent on no edge, no leaders or only leaders).
fn graph() -> impl Strategy<Value = (usize, Vec<(usize, usize)>, Vec<usize>)> {
    (3usize..8).prop_flat_map(|n| {
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
        let m = pairs.len();
        (
            Just(n),
            proptest::sample::subsequence(pairs, 1..=m).prop_shuffle(),
            proptest::collection::vec(any::<bool>(), m),
            proptest::sample::subsequence((0..n).collect::<Vec<_>>(), 1..n),
            0..16u8,
            0..n + 2,
        )
            .prop_map(|(n, mut edges, flips, mut leaders, defect, a)| {
                for (e, flip) in edges.iter_mut().zip(flips) {
                    if flip {
                        *e = (e.1, e.0);
                    }
                }
                let mut n = n;
                match defect {
                    0 => edges.push((a % n, a % n)),
                    1 => edges.push(edges[0]),
                    2 => edges.push((edges[0].1, edges[0].0)),
                    3 => edges.push((0, n + a)),
                    4 => n += 1 + a % 2,
                    5 => leaders.clear(),
                    6 => leaders = (0..n).collect(),
                    7 => leaders.push(n + a),
                    8 => n = a % 3,
                    _ => {}
                }
                (n, edges, leaders)
            })
    })
}

fn field_of(err: &CoreError) -> Option<&str> {
    match err {
        CoreError::InvalidInput { field, .. } => Some(field),
        _ => None,
    }
}

/// The field names a refusal may start with, for the builders under test.
const FIELDS: &[&str] = &[
    "dim",
    "n",
    "edges",
    "bearings",
    "leaders",
    "positions",
    "S",
    "F",
    "eta0",
    "observer_gain",
    "k_s",
    "k_theta",
    "theta",
    "mass",
    "damping",
    "kind",
    "formation",
    "leader.F",
    "models",
    "controller.k_s",
    "controller.k_theta",
    "initial",
];

fn assert_names_a_field(err: &CoreError) {
    let field = field_of(err).unwrap_or_else(|| panic!("expected InvalidInput, got {err:?}"));
    assert!(
        FIELDS.iter().any(|f| field == *f
            || field.starts_with(&format!("{f}["))
            || field.starts_with(&format!("{f}."))),
        "unexpected field {field:?}: {err}"
    );
    assert!(err.to_string().starts_with(field), "{err}");
}

/// Everything a built formation promises.
fn assert_consistent(f: &Formation, n: usize, dim: usize) {
    assert_eq!((f.n(), f.dim()), (n, dim));
    assert!(n >= 3 && dim >= 2);
    let mut agents: Vec<usize> = f.leaders().iter().chain(f.followers()).copied().collect();
    agents.sort_unstable();
    assert_eq!(agents, (0..n).collect::<Vec<_>>());
    assert!(!f.leaders().is_empty() && !f.followers().is_empty());
    assert!(f.leaders().windows(2).all(|w| w[0] < w[1]));
    assert!(f.followers().windows(2).all(|w| w[0] < w[1]));
    let mut keys = std::collections::HashSet::new();
    let mut degree = vec![0; n];
    for (k, &(i, j)) in f.edges().iter().enumerate() {
        assert!(i < n && j < n && i != j);
        assert!(keys.insert((i.min(j), i.max(j))), "edge {k} repeated");
        degree[i] += 1;
        degree[j] += 1;
        let g = f.bearing(k);
        assert!(g.iter().all(|x| x.is_finite()));
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "bearing {k} has length {norm}");
    }
    assert!(degree.iter().all(|&d| d > 0));
    for (s, &a) in f.followers().iter().enumerate() {
        assert_eq!(f.follower_slot(a), Some(s));
        assert_eq!(f.leader_slot(a), None);
    }
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn formation_new_is_consistent_or_names_a_field(
        (n, edges, leaders) in graph(),
        dim in prop::sample::select(vec![2usize, 2, 3, 3, 1, 0]),
        seed_bearings in proptest::collection::vec(bearing(3), 32),
        short in 0usize..8,
        reverse_consistently in any::<bool>(),
    ) {
        // One bearing per edge in `dim` components (unit in 3-D; renormalised for 2-D),
        // and now and then one value too few.
        let mut bearings: Vec<f64> = seed_bearings
            .iter()
            .take(edges.len())
            .flat_map(|g| {
                let head: Vec<f64> = g.iter().copied().cycle().take(dim).collect();
                let norm = head.iter().map(|x| x * x).sum::<f64>().sqrt();
                let unit = dim == 3 || !(norm.is_finite() && norm > 1e-3);
                head.into_iter().map(move |x| if unit { x } else { x / norm })
            })
            .collect();
        // A reversed repeat of edge 0, given with -g*_ij (consistent) or +g*_ij.
        if dim > 0 && edges.len() > 1 && edges[edges.len() - 1] == (edges[0].1, edges[0].0) {
            let last = edges.len() - 1;
            for c in 0..dim {
                let g0 = bearings[c];
                bearings[last * dim + c] = if reverse_consistently { -g0 } else { g0 };
            }
        }
        if short == 0 {
            bearings.pop();
        }
        match Formation::new(n, dim, &edges, &bearings, &leaders) {
            Ok(f) => assert_consistent(&f, n, dim),
            Err(e) => assert_names_a_field(&e),
        }
    }

    #[test]
    fn formation_from_positions_is_consistent_or_names_a_field(
        (n, edges, leaders) in graph(),
        dim in prop::sample::select(vec![2usize, 2, 3, 1]),
        positions in proptest::collection::vec(number(), 32),
        coincide in 0usize..6,
    ) {
        let mut p: Vec<f64> = positions.iter().copied().cycle().take(n * dim).collect();
        if coincide == 0 && n >= 2 {
            // two agents at one place: their bearing, if they share an edge, is undefined
            let (head, tail) = p.split_at_mut(dim);
            tail[..dim].copy_from_slice(head);
        }
        match Formation::from_positions(&p, dim, &edges, &leaders) {
            Ok(f) => {
                assert_consistent(&f, n, dim);
                // the bearings are those of the positions
                for (k, &(i, j)) in f.edges().iter().enumerate() {
                    // the unit vector by division by the largest component first, so that
                    // positions near 1e300 do not overflow the reference itself
                    let diff: Vec<f64> = (0..dim).map(|c| p[i * dim + c] - p[j * dim + c]).collect();
                    let big = diff.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    let unit: Vec<f64> = diff.iter().map(|x| x / big).collect();
                    let norm = unit.iter().map(|x| x * x).sum::<f64>().sqrt();
                    for c in 0..dim {
                        prop_assert!((f.bearing(k)[c] - unit[c] / norm).abs() < 1e-9);
                    }
                }
            }
            Err(e) => assert_names_a_field(&e),
        }
    }
}

proptest! {
    #![proptest_config(config(96))]

    #[test]
    fn leader_system_and_riccati_never_panic(
        w in 0usize..4,
        d in 0usize..3,
        extra in 0usize..2,
        s in proptest::collection::vec(number(), 16),
        f in proptest::collection::vec(number(), 16),
        eta0 in proptest::collection::vec(number(), 4),
    ) {
        let sm = DMatrix::from_fn(w, w + extra % 2 * usize::from(w > 1), |r, c| s[(r * 4 + c) % 16]);
        let fm = DMatrix::from_fn(d, w, |r, c| f[(r * 4 + c) % 16]);
        let e = DVector::from_fn(w, |r, _| eta0[r]);
        match LeaderSystem::new(sm, fm, e) {
            Ok(ls) => {
                prop_assert_eq!(ls.s().nrows(), ls.w());
                prop_assert_eq!(ls.f().ncols(), ls.w());
                prop_assert!(ls.s().iter().chain(ls.f().iter()).all(|x| x.is_finite()));
                match ls.riccati() {
                    Ok(sol) => {
                        let p = &sol.p;
                        prop_assert!(p.iter().all(|x| x.is_finite()));
                        prop_assert!(p == &p.transpose());
                        prop_assert!(p.clone().cholesky().is_some());
                        prop_assert!(sol.residual < 1e-8 && sol.closed_loop_abscissa < 0.0);
                    }
                    Err(CoreError::Riccati { .. } | CoreError::Numerical { .. }) => {}
                    Err(other) => panic!("riccati: unexpected {other:?}"),
                }
            }
            Err(e) => assert_names_a_field(&e),
        }
    }

    #[test]
    fn controller_accepts_exactly_the_symmetric_positive_definite_gains(
        observer_gain in prop_oneof![4 => 0.1..5.0f64, 1 => number()],
        sizes in proptest::collection::vec(prop_oneof![8 => 1usize..4, 1 => Just(0usize)], 1..4),
        entries in proptest::collection::vec(number(), 16),
        symmetrise in prop::sample::select(vec![true, true, true, false]),
    ) {
        let gain = |k: usize, offset: usize| {
            let m = DMatrix::from_fn(k, k, |r, c| entries[(offset + r * 4 + c) % 16]);
            if symmetrise { &m * m.transpose() + DMatrix::identity(k, k) * 0.1 } else { m }
        };
        let k_s: Vec<DMatrix<f64>> = sizes.iter().enumerate().map(|(i, &k)| gain(k, i)).collect();
        let k_theta: Vec<DMatrix<f64>> =
            sizes.iter().enumerate().map(|(i, &k)| gain(k, 7 + i)).collect();
        match Controller::new(observer_gain, k_s.clone(), k_theta.clone()) {
            Ok(c) => {
                prop_assert!(c.observer_gain().is_finite() && c.observer_gain() > 0.0);
                // independently: every gain is symmetric and has a Cholesky factor
                for m in k_s.iter().chain(&k_theta) {
                    prop_assert!(m.nrows() > 0 && (m - m.transpose()).amax() <= 1e-12 * m.amax().max(1.0));
                    prop_assert!(m.clone().cholesky().is_some());
                }
            }
            Err(e) => assert_names_a_field(&e),
        }
    }

    #[test]
    fn models_refuse_non_physical_parameters(
        kind in prop::sample::select(vec!["seed_planar", "consistent_planar", "point_mass", "other"]),
        dim in prop::sample::select(vec![2usize, 2, 3, 0]),
        theta in proptest::collection::vec(number(), 10),
        length in prop::sample::select(vec![0usize, 1, 2, 5, 8, 9]),
        positive in any::<bool>(),
    ) {
        // Parameters of the kind's own length more often than not (as magnitudes when
        // `positive`, so that physical models turn up), otherwise of any length.
        let r = match kind {
            "seed_planar" => 8,
            "consistent_planar" => 5,
            "point_mass" => 2,
            _ => length,
        };
        let count = if length % 2 == 0 { r } else { length };
        let theta: Vec<f64> = theta
            .iter()
            .take(count)
            .enumerate()
            .map(|(k, x)| if positive { x.abs() + if k == 0 { 1.0 } else { 0.0 } } else { *x })
            .collect();
        match Model::from_kind(kind, dim, &theta) {
            Ok(m) => {
                prop_assert!(m.theta().iter().all(|x| x.is_finite()));
                // Property 2.1 over every configuration, as the models promise
                prop_assert!(m.inertia_lower_bound() > 0.0, "{m:?}");
                let q = vec![0.3; m.dim()];
                let mut out = vec![0.0; m.dim() * m.dim()];
                m.inertia(&q, &mut out);
                prop_assert!(out.iter().all(|x| x.is_finite()));
            }
            Err(e) => assert_names_a_field(&e),
        }
    }
}

/// A valid square formation with a diagonal brace, two leaders.
fn square() -> Formation {
    let p = [0.0, 0.0, 2.0, 0.0, 2.0, 2.0, 0.0, 2.0];
    Formation::from_positions(&p, 2, &[(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)], &[0, 1]).unwrap()
}

fn rotating_leader() -> LeaderSystem {
    let w = 0.5;
    LeaderSystem::new(
        DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, w, 0.0, -w, 0.0]),
        DMatrix::from_row_slice(2, 3, &[0.5, 0.0, 0.0, 0.0, 0.3, 0.0]),
        DVector::from_vec(vec![1.0, 1.0, 0.0]),
    )
    .unwrap()
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn scenario_and_a_short_run_are_finite_or_structured_errors(
        model_dim in prop::sample::select(vec![2usize, 2, 2, 2, 3]),
        n_models in prop::sample::select(vec![2usize, 2, 2, 2, 1, 3]),
        k_s_size in prop::sample::select(vec![2usize, 2, 2, 2, 3]),
        positions in proptest::collection::vec(number(), 8),
        velocities in proptest::collection::vec(number(), 5),
        theta_hat in proptest::collection::vec(number(), 5),
        observer_gain in prop::sample::select(vec![0.5, 2.0, 5.0]),
        dt in prop::sample::select(vec![1e-3, 1e-2, 0.3, 2.0]),
    ) {
        let fm = square();
        let models: Vec<Model> = (0..n_models)
            .map(|_| Model::from_kind("point_mass", model_dim, &[1.0, 0.1]).unwrap())
            .collect();
        let controller = Controller::new(
            observer_gain,
            vec![DMatrix::identity(k_s_size, k_s_size) * 2.0],
            vec![DMatrix::identity(2, 2)],
        )
        .unwrap();
        let initial = Initial {
            leader_positions: positions[..4].to_vec(),
            follower_positions: positions[4..].iter().map(|x| x + 1.0).collect(),
            velocity: InitialVelocity::Velocities(velocities[..4].to_vec()),
            observer: InitialObserver::EtaTilde(vec![0.1; 6]),
            parameters: InitialParameters::ThetaHat(
                (0..n_models).map(|i| theta_hat[i..i + 2].to_vec()).collect(),
            ),
        };
        let sc = match Scenario::new(fm, rotating_leader(), models, controller, initial) {
            Ok(sc) => sc,
            Err(e) => {
                assert_names_a_field(&e);
                return Ok(());
            }
        };
        let mut calls = 0;
        match simulate(&sc, &SimOptions::new(2.0, dt, 10), &mut |_| {
            calls += 1;
            true
        }) {
            Ok(tr) => {
                prop_assert!(tr.q.iter().chain(&tr.qdot).chain(&tr.tau).all(|x| x.is_finite()));
                prop_assert!(tr.v1.iter().all(|x| x.is_finite()));
                prop_assert_eq!(tr.len(), SimOptions::new(2.0, dt, 10).n_samples());
                // a completed run reports its last step
                prop_assert!(calls >= 1);
            }
            Err(CoreError::Diverged { time, follower, suggested_dt, partial }) => {
                prop_assert!(time > 0.0 && time <= 2.0 + dt);
                prop_assert!(sc.formation.followers().contains(&follower));
                prop_assert!(suggested_dt > 0.0 && suggested_dt < dt);
                prop_assert!(partial.q.iter().all(|x| x.is_finite()));
            }
            // initial magnitudes whose outputs (V1, tau) overflow are refused before a step
            Err(e @ CoreError::InvalidInput { .. }) => assert_names_a_field(&e),
            Err(other) => panic!("simulate: unexpected {other:?}"),
        }
    }
}
