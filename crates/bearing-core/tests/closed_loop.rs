//! Laws the simulated closed loop must obey: RK4's fourth order, Lyapunov functions that
//! cannot increase, convergence to the target, divergence reported with what was computed.

use bearing_core::problems::{heterogeneous_planar, lattice_3d, seed_example};
use bearing_core::{simulate, CoreError, Model, Scenario, SimOptions, Trajectory};

fn run(sc: &Scenario, t_final: f64, dt: f64, every: usize) -> Trajectory {
    simulate(sc, &SimOptions::new(t_final, dt, every), &mut |_| true).expect("simulation runs")
}

fn final_state(tr: &Trajectory) -> Vec<f64> {
    let k = tr.len() - 1;
    let nd = tr.n * tr.dim;
    let mut v = tr.q[k * nd..(k + 1) * nd].to_vec();
    v.extend_from_slice(&tr.qdot[k * nd..(k + 1) * nd]);
    let r: usize = tr.n_params.iter().sum();
    v.extend_from_slice(&tr.theta_hat[k * r..(k + 1) * r]);
    let ew = tr.n_followers * tr.w;
    v.extend_from_slice(&tr.eta_hat[k * ew..(k + 1) * ew]);
    v
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn rk4_global_error_falls_sixteenfold_when_dt_halves() {
    for sc in [seed_example().unwrap(), heterogeneous_planar().unwrap()] {
        let t = 0.25;
        let sols: Vec<Vec<f64>> = [0.0005, 0.00025, 0.000125, 0.0000625]
            .iter()
            .map(|&dt| final_state(&run(&sc, t, dt, 1_000_000)))
            .collect();
        // Richardson: successive differences shrink by 2^4 for a fourth-order method.
        let e1 = distance(&sols[0], &sols[1]);
        let e2 = distance(&sols[1], &sols[2]);
        let e3 = distance(&sols[2], &sols[3]);
        let (r1, r2) = (e1 / e2, e2 / e3);
        assert!((r2 - 16.0).abs() < 1.5, "ratios {r1} {r2}");
    }
}

/// Largest increase of a sampled function between consecutive samples, relative to its scale.
fn worst_increase(v: &[f64]) -> f64 {
    let scale = v.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    v.windows(2)
        .map(|w| (w[1] - w[0]) / scale)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn lyapunov_functions_do_not_increase_for_consistent_models() {
    // Every follower of the lattice is a point mass (Property 2.3 holds exactly).
    let sc = lattice_3d(3, 3, 2, 4).unwrap();
    let tr = run(&sc, 10.0, 0.005, 10);
    assert!(
        worst_increase(&tr.v1) < 1e-9,
        "V1 rose by {}",
        worst_increase(&tr.v1)
    );
    assert!(tr.v2.iter().all(|v| v.is_finite()));
    assert!(
        worst_increase(&tr.v2) < 1e-9,
        "V2 rose by {}",
        worst_increase(&tr.v2)
    );
    // Heterogeneous planar followers without the printed model: replace it.
    let mut sc = heterogeneous_planar().unwrap();
    let mut models: Vec<Model> = sc.models.iter().cloned().collect();
    models[0] = Model::ConsistentPlanar(Default::default());
    sc.models = models.into();
    sc.controller = bearing_core::Controller::new(
        1.5,
        sc.controller.k_s().to_vec(),
        vec![
            nalgebra::DMatrix::identity(5, 5),
            sc.controller.k_theta()[1].clone(),
            sc.controller.k_theta()[2].clone(),
            sc.controller.k_theta()[3].clone(),
        ],
    )
    .unwrap();
    if let bearing_core::InitialParameters::ThetaHat(th) = &mut sc.initial.parameters {
        th[0] = vec![2.0, 0.1, 0.2, 0.2, 0.4];
    }
    let sc = Scenario::new(
        sc.formation,
        sc.leader,
        sc.models,
        sc.controller,
        sc.initial,
    )
    .unwrap();
    let tr = run(&sc, 20.0, 0.002, 5);
    assert!(
        worst_increase(&tr.v1) < 1e-8,
        "V1 rose by {}",
        worst_increase(&tr.v1)
    );
    assert!(worst_increase(&tr.v2) < 1e-9);
}

#[test]
fn followers_converge_to_the_target_on_a_consistent_formation() {
    let sc = lattice_3d(3, 2, 2, 8).unwrap();
    // Adaptive control converges asymptotically (Barbalat), not exponentially: the
    // parameter error keeps s alive for a while, so give it time.
    let tr = run(&sc, 200.0, 0.02, 500);
    let nf = tr.n_followers;
    let first = tr.position_error[..nf].iter().cloned().fold(0.0, f64::max);
    let last = tr.position_error[(tr.len() - 1) * nf..]
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    assert!(first > 0.1, "the run should start away from the target");
    assert!(last < 0.02 * first, "error {first} -> {last}");
    // and the observer error vanishes exponentially
    assert!(tr.v2[tr.len() - 1] < 1e-12 * tr.v2[0]);
}

#[test]
fn divergence_stops_with_time_follower_and_partial_result() {
    let sc = seed_example().unwrap();
    let err = simulate(&sc, &SimOptions::new(50.0, 0.8, 1), &mut |_| true).unwrap_err();
    match err {
        CoreError::Diverged {
            time,
            follower,
            suggested_dt,
            partial,
        } => {
            assert!(time > 0.0 && time <= 50.0);
            assert!(sc.formation.followers().contains(&follower));
            assert!(suggested_dt < 0.8);
            assert!(!partial.is_empty() && partial.t.last().unwrap() < &time);
            // The suggested step really is stable over the same horizon.
            let ok = simulate(&sc, &SimOptions::new(5.0, suggested_dt, 100), &mut |_| true);
            assert!(ok.is_ok(), "suggested dt {suggested_dt} diverged too");
        }
        other => panic!("expected Diverged, got {other}"),
    }
}

#[test]
fn interruption_keeps_the_samples() {
    let sc = seed_example().unwrap();
    let mut calls = 0;
    let err = simulate(&sc, &SimOptions::new(100.0, 0.001, 10), &mut |_| {
        calls += 1;
        calls < 3
    })
    .unwrap_err();
    match err {
        CoreError::Interrupted { partial, .. } => assert!(partial.len() > 1),
        other => panic!("expected Interrupted, got {other}"),
    }
}

#[test]
fn sample_count_and_times_follow_the_grid() {
    let sc = seed_example().unwrap();
    let tr = run(&sc, 0.1, 0.003, 7);
    // ceil(0.1/0.003) = 34 steps; samples at 0, 7, 14, 21, 28 and the final 34.
    assert_eq!(tr.len(), 6);
    assert!((tr.t[5] - 34.0 * 0.003).abs() < 1e-15);
    assert!((tr.t[1] - 7.0 * 0.003).abs() < 1e-15);
}

#[test]
fn a_shared_gain_equals_per_follower_copies() {
    let sc = seed_example().unwrap();
    let shared = bearing_core::Controller::new(
        sc.controller.observer_gain(),
        vec![sc.controller.k_s_of(0).clone()],
        vec![sc.controller.k_theta_of(0).clone()],
    )
    .unwrap();
    let one = Scenario::new(
        sc.formation.clone(),
        sc.leader.clone(),
        sc.models.clone(),
        shared,
        sc.initial.clone(),
    )
    .unwrap();
    let a = run(&sc, 0.2, 1e-3, 10);
    let b = run(&one, 0.2, 1e-3, 10);
    assert_eq!(a.q, b.q);
    assert_eq!(a.v1, b.v1);
    // a gain count that is neither 1 nor n_f is refused, naming the field
    let bad = bearing_core::Controller::new(
        1.0,
        vec![sc.controller.k_s_of(0).clone(); 2],
        vec![sc.controller.k_theta_of(0).clone()],
    )
    .unwrap();
    let err = Scenario::new(sc.formation, sc.leader, sc.models, bad, sc.initial).unwrap_err();
    assert!(err.to_string().contains("controller.k_s"), "{err}");
}
