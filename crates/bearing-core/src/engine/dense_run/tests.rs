use super::*;
use crate::engine::events::EventKind;
use crate::engine::simulate::simulate;
use crate::problems::{heterogeneous_planar, lattice_3d, planar_lattice, seed_example};
use crate::testing::pool;

fn run(sc: &Scenario, opts: &SimOptions, dense: &DenseOptions) -> DenseRun {
    let prepared = Prepared::new(sc).expect("set-up");
    simulate_dense(sc, &prepared, opts, dense, &mut |_| true).expect("run")
}

fn dopri5(rtol: f64, atol: f64) -> DenseOptions {
    DenseOptions {
        method: Method::Dopri5(Tolerances { rtol, atol }),
        t_eval: None,
        events: Vec::new(),
    }
}

/// Largest distance between two runs' follower positions at their last sample.
fn final_gap(a: &Trajectory, b: &Trajectory) -> f64 {
    let n = a.n * a.dim;
    let (qa, qb) = (&a.q[a.q.len() - n..], &b.q[b.q.len() - n..]);
    qa.iter()
        .zip(qb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_through_the_dense_driver_at_its_own_sample_times_is_the_plain_run() {
    let sc = seed_example().expect("seed");
    let opts = SimOptions::new(0.5, 1e-3, 7);
    let plain = simulate(&sc, &opts, &mut |_| true).expect("plain");
    let at_grid = DenseOptions {
        method: Method::Rk4,
        t_eval: Some(plain.t.clone()),
        events: Vec::new(),
    };
    assert_eq!(run(&sc, &opts, &at_grid).trajectory, plain);
    // an event that never fires changes nothing either
    let watched = DenseOptions {
        method: Method::Rk4,
        t_eval: None,
        events: vec![Event {
            kind: EventKind::MinDistanceBelow { distance: 1e-6 },
            terminal: false,
        }],
    };
    let out = run(&sc, &opts, &watched);
    assert_eq!(out.trajectory, plain);
    assert!(out.events.is_empty());
    assert_eq!(out.counts.rhs_evaluations, 4 * opts.n_steps());
}

#[test]
fn the_hermite_output_of_rk4_between_steps_is_of_fourth_order() {
    let sc = seed_example().expect("seed");
    let t_eval: Vec<f64> = (0..20).map(|k| 0.0137 + 0.05 * k as f64).collect();
    let mut tight = dopri5(1e-13, 1e-15);
    tight.t_eval = Some(t_eval.clone());
    let reference = run(&sc, &SimOptions::new(1.0, 1e-3, 1), &tight).trajectory;
    let err = |dt: f64| {
        let dense = DenseOptions {
            method: Method::Rk4,
            t_eval: Some(t_eval.clone()),
            events: Vec::new(),
        };
        let out = run(&sc, &SimOptions::new(1.0, dt, 1), &dense).trajectory;
        out.q
            .iter()
            .zip(&reference.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let ratio = err(1e-3) / err(5e-4);
    assert!((ratio - 16.0).abs() < 4.0, "error ratio {ratio}");
}

#[test]
fn dopri5_agrees_with_a_tight_reference_within_a_small_multiple_of_the_tolerance() {
    for (name, sc, t) in [
        ("seed", seed_example().expect("seed"), 5.0),
        ("3-D", lattice_3d(2, 2, 2, 3).expect("3-D"), 1.0),
        ("heterogeneous", heterogeneous_planar().expect("mixed"), 3.0),
    ] {
        let opts = SimOptions::new(t, 0.05, 1_000_000);
        let reference = run(&sc, &opts, &dopri5(1e-13, 1e-15)).trajectory;
        for rtol in [1e-5, 1e-7, 1e-9] {
            let out = run(&sc, &opts, &dopri5(rtol, 1e-3 * rtol));
            let gap = final_gap(&out.trajectory, &reference);
            let scale = reference.q.iter().map(|v| v.abs()).fold(1.0, f64::max);
            assert!(gap < 50.0 * rtol * scale, "{name} rtol {rtol}: {gap:.3e}");
            assert_eq!(
                out.trajectory.t, reference.t,
                "{name}: the same sample times"
            );
        }
    }
}

#[test]
fn a_tolerance_that_forces_rejections_is_counted_exactly() {
    let sc = seed_example().expect("seed");
    // dt = 0.1 is far above RK-type stability on the seed example: the controller meets
    // the stability boundary and rejects
    let out = run(&sc, &SimOptions::new(5.0, 0.1, 1000), &dopri5(1e-4, 1e-7));
    let c = out.counts;
    assert!(c.rejected > 0, "{c:?}");
    // f(y0), the first-step guess's second evaluation, six per attempt (FSAL)
    assert_eq!(
        c.rhs_evaluations,
        2 + 6 * (c.accepted + c.rejected),
        "{c:?}"
    );
}

#[test]
fn dopri5_and_its_events_are_the_same_on_one_two_and_four_threads() {
    // 24 x 24: above PARALLEL_FOLLOWERS, so the rates are split over the pool
    let sc = planar_lattice(24, 24, 5).expect("lattice");
    let opts = SimOptions::new(2e-3, 1e-3, 1);
    let mut dense = dopri5(1e-6, 1e-9);
    dense.t_eval = Some(vec![3e-4, 1e-3, 1.7e-3]);
    dense.events.push(Event {
        kind: EventKind::PositionErrorBelow { error: 1e3 },
        terminal: false,
    });
    let runs: Vec<DenseRun> = [1, 2, 4]
        .iter()
        .map(|&t| pool(t).install(|| run(&sc, &opts, &dense)))
        .collect();
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0], runs[2]);
}

#[test]
fn a_terminal_event_ends_the_run_where_the_distance_equals_the_threshold() {
    let sc = seed_example().expect("seed");
    let opts = SimOptions::new(10.0, 2e-3, 50);
    let plain = simulate(&sc, &opts, &mut |_| true).expect("plain");
    // a threshold the run crosses: halfway between the initial least distance and its
    // least along the run
    let least = plain
        .min_distance
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let r = 0.5 * (least + plain.min_distance[0]);
    for method in [Method::Rk4, Method::Dopri5(Tolerances::default())] {
        let dense = DenseOptions {
            method,
            t_eval: None,
            events: vec![Event {
                kind: EventKind::MinDistanceBelow { distance: r },
                terminal: true,
            }],
        };
        let out = run(&sc, &opts, &dense);
        assert_eq!(out.terminated_by, Some(0));
        let hit = &out.events[0];
        let tr = &out.trajectory;
        assert_eq!(tr.t.last(), Some(&hit.time), "{method:?}");
        // the last sample is the state at the event: its least distance is the threshold
        let at = *tr.min_distance.last().expect("a sample");
        assert!((at - r).abs() < 1e-6 * r, "{method:?}: {at} against {r}");
        // and no earlier sample is below it
        assert!(tr.min_distance[..tr.len() - 1].iter().all(|&d| d >= r));
        // the pair is the one whose distance it is
        let (d, n) = (tr.dim, tr.n);
        let q = &tr.q[(tr.len() - 1) * n * d..];
        let (i, j) = (hit.agents[0], hit.agents[1]);
        let dist =
            crate::distance::difference_norm(&q[i * d..(i + 1) * d], &q[j * d..(j + 1) * d]).0;
        assert!((dist - at).abs() < 1e-12, "{method:?}");
    }
}

#[test]
fn bad_output_times_and_tolerances_are_refused_naming_the_field() {
    let sc = seed_example().expect("seed");
    let opts = SimOptions::new(1.0, 1e-3, 1);
    let prepared = Prepared::new(&sc).expect("set-up");
    let field =
        |dense: DenseOptions| match simulate_dense(&sc, &prepared, &opts, &dense, &mut |_| true) {
            Err(CoreError::InvalidInput { field, .. }) => field,
            other => panic!("expected InvalidInput, got {other:?}"),
        };
    let mut dense = dopri5(1e-6, 1e-9);
    dense.t_eval = Some(vec![0.5, 0.2]);
    assert_eq!(field(dense.clone()), "t_eval[1]");
    dense.t_eval = Some(vec![2.0]);
    assert_eq!(field(dense.clone()), "t_eval[0]");
    dense.t_eval = Some(vec![]);
    assert_eq!(field(dense), "t_eval");
    assert_eq!(field(dopri5(1e-16, 1e-9)), "rtol");
    assert_eq!(field(dopri5(1e-6, -1.0)), "atol");
    assert_eq!(field(dopri5(0.0, 0.0)), "atol");
    let mut pair = dopri5(1e-6, 1e-9);
    pair.events.push(Event {
        kind: EventKind::DistanceBelow {
            agents: (0, 99),
            distance: 1.0,
        },
        terminal: false,
    });
    assert_eq!(field(pair), "events[0]");
}
