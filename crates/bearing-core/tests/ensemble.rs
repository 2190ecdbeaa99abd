//! An ensemble's member `k` is the run of that member alone, bit for bit, whatever the
//! number of threads; a set-up prepared once gives the runs a fresh one gives; the metrics
//! folded along a run are those of its whole trajectory.

use bearing_core::engine::ensemble::{simulate_ensemble, Keep, Member, MemberRun};
use bearing_core::engine::prepared::Prepared;
use bearing_core::engine::run_metrics::RunMetrics;
use bearing_core::engine::simulate::{simulate_prepared, V2Along};
use bearing_core::engine::watch::Reporter;
use bearing_core::paper::models::FollowerModels;
use bearing_core::problems::{lattice_3d, planar_lattice, seed_example};
use bearing_core::testing::pool;
use bearing_core::{simulate, CoreError, Initial, Model, Scenario, SimOptions};
use bearing_linalg::Rng;

/// `count` members of `sc`: the followers moved by independent offsets of up to `spread`.
fn members(sc: &Scenario, count: usize, spread: f64, seed: u64) -> Vec<Member> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|_| {
            let mut initial: Initial = sc.initial.clone();
            for x in &mut initial.follower_positions {
                *x += spread * (2.0 * rng.uniform() - 1.0);
            }
            Member {
                initial,
                models: None,
            }
        })
        .collect()
}

fn alone(sc: &Scenario, m: &Member, opts: &SimOptions) -> bearing_core::Trajectory {
    let member = bearing_core::engine::ensemble::member_scenario(sc, m).expect("member");
    simulate(&member, opts, &mut |_| true).expect("member alone")
}

fn ensemble(
    sc: &Scenario,
    ms: &[Member],
    opts: &SimOptions,
    keep: Keep,
    threads: usize,
) -> Vec<MemberRun> {
    let prepared = Prepared::new(sc).expect("set-up");
    pool(threads).install(|| {
        simulate_ensemble(sc, &prepared, ms, opts, keep, &Reporter::default()).expect("ensemble")
    })
}

#[test]
fn members_equal_their_runs_alone_bit_for_bit_on_any_number_of_threads() {
    let sc = seed_example().expect("seed");
    let ms = members(&sc, 7, 0.5, 11);
    let opts = SimOptions::new(0.5, 1e-3, 7);
    let expected: Vec<_> = ms.iter().map(|m| alone(&sc, m, &opts)).collect();
    for threads in [1, 2, 4] {
        let runs = ensemble(&sc, &ms, &opts, Keep::Samples, threads);
        assert_eq!(runs.len(), ms.len());
        for (k, (run, want)) in runs.iter().zip(&expected).enumerate() {
            assert!(run.error.is_none(), "member {k}: {:?}", run.error);
            assert_eq!(&run.samples, want, "member {k} on {threads} threads");
        }
    }
}

#[test]
fn members_of_a_formation_stepped_over_threads_equal_their_runs_alone() {
    // 23 x 23: 527 followers, above PARALLEL_FOLLOWERS, so each member's steps are shared
    let sc = planar_lattice(23, 23, 3).expect("lattice");
    let ms = members(&sc, 3, 0.05, 5);
    let opts = SimOptions::new(5e-5, 1e-5, 2);
    let expected: Vec<_> = ms.iter().map(|m| alone(&sc, m, &opts)).collect();
    for threads in [1, 2] {
        let runs = ensemble(&sc, &ms, &opts, Keep::Samples, threads);
        for (k, (run, want)) in runs.iter().zip(&expected).enumerate() {
            assert_eq!(&run.samples, want, "member {k} on {threads} threads");
        }
    }
}

#[test]
fn members_with_their_own_models_and_in_3d_equal_their_runs_alone() {
    let sc = lattice_3d(3, 3, 2, 1).expect("3-D lattice");
    let mut ms = members(&sc, 4, 0.1, 3);
    let nf = sc.formation.n_followers();
    ms[1].models = Some(FollowerModels::shared(
        Model::PointMass(bearing_core::PointMass::new(3, 2.5, 0.25).expect("point mass")),
        nf,
    ));
    let opts = SimOptions::new(0.05, 1e-3, 5);
    let runs = ensemble(&sc, &ms, &opts, Keep::Samples, 2);
    for (k, (run, m)) in runs.iter().zip(&ms).enumerate() {
        assert_eq!(run.samples, alone(&sc, m, &opts), "member {k}");
    }
    // the member with its own models did move differently
    assert_ne!(runs[1].samples.q, alone(&sc, &ms[0], &opts).q);
}

#[test]
fn one_set_up_serves_every_later_run_as_a_fresh_one_does() {
    let sc = seed_example().expect("seed");
    let mut opts = SimOptions::new(0.2, 1e-3, 10);
    opts.v2 = V2Along::Always;
    let prepared = Prepared::new(&sc).expect("set-up");
    let first = simulate_prepared(&sc, &prepared, &opts, &mut |_| true).expect("first");
    let second = simulate_prepared(&sc, &prepared, &opts, &mut |_| true).expect("second");
    let fresh = simulate(&sc, &opts, &mut |_| true).expect("fresh");
    assert_eq!(first, fresh);
    assert_eq!(second, fresh);
    assert!(fresh.v2.iter().all(|v| v.is_finite()));
    // V2 left out: NaN, and nothing else moves
    opts.v2 = V2Along::Never;
    let without = simulate_prepared(&sc, &prepared, &opts, &mut |_| true).expect("without V2");
    assert!(without.v2.iter().all(|v| v.is_nan()));
    assert_eq!(without.q, fresh.q);
    assert_eq!(without.v1, fresh.v1);
}

#[test]
fn a_set_up_is_refused_for_another_scenario() {
    let sc = seed_example().expect("seed");
    let prepared = Prepared::new(&sc).expect("set-up");
    let other = planar_lattice(4, 4, 1).expect("lattice");
    let opts = SimOptions::new(0.01, 1e-3, 1);
    match simulate_prepared(&other, &prepared, &opts, &mut |_| true) {
        Err(CoreError::InvalidInput { field, .. }) => assert_eq!(field, "scenario"),
        other => panic!("expected InvalidInput, got {other:?}"),
    }
}

#[test]
fn metrics_only_equal_the_metrics_of_the_whole_trajectory() {
    let sc = seed_example().expect("seed");
    let ms = members(&sc, 5, 1.0, 2);
    let opts = SimOptions::new(2.0, 1e-3, 25);
    let full = ensemble(&sc, &ms, &opts, Keep::Samples, 2);
    let lean = ensemble(&sc, &ms, &opts, Keep::Metrics { tolerance: 0.5 }, 2);
    for (k, (f, l)) in full.iter().zip(&lean).enumerate() {
        let mut want = RunMetrics::new(0.5);
        want.fold(&f.samples);
        assert_eq!(l.metrics, Some(want), "member {k}");
        assert!(l.samples.is_empty(), "metrics only keep no sample");
        assert_eq!(want.samples, opts.n_samples());
        // the definitions, from the samples directly
        let least = f
            .samples
            .min_distance
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        assert_eq!(want.min_distance, least);
        let nf = sc.formation.n_followers();
        let last = &f.samples.position_error[(f.samples.len() - 1) * nf..];
        assert_eq!(
            want.final_position_error,
            last.iter().copied().fold(0.0, f64::max)
        );
    }
}

#[test]
fn a_diverging_member_keeps_its_samples_and_does_not_stop_the_others() {
    let sc = seed_example().expect("seed");
    let mut ms = members(&sc, 3, 0.1, 9);
    // member 1's followers a million times lighter: the sliding variable's rate k_s / m is
    // then far beyond what RK4 at this step can follow
    let theta: Vec<f64> = bearing_core::paper::models::SEED_THETA
        .iter()
        .map(|t| t * 1e-6)
        .collect();
    let light = Model::SeedPlanar(bearing_core::SeedPlanar::new(&theta).expect("light model"));
    ms[1].models = Some(FollowerModels::shared(light, sc.formation.n_followers()));
    let opts = SimOptions::new(0.5, 1e-3, 1);
    let runs = ensemble(&sc, &ms, &opts, Keep::Samples, 2);
    assert!(runs[0].error.is_none() && runs[2].error.is_none());
    match &runs[1].error {
        Some(CoreError::Diverged { time, .. }) => {
            assert!(*time <= 0.5);
            // the samples up to the step before, no further
            let kept = runs[1].samples.len();
            assert!(kept >= 1 && kept < opts.n_samples(), "{kept} samples");
            assert!(runs[1].samples.t[kept - 1] < *time);
        }
        other => panic!("expected the member to diverge, got {other:?}"),
    }
    assert_eq!(runs[0].samples, alone(&sc, &ms[0], &opts));
    assert_eq!(runs[2].samples, alone(&sc, &ms[2], &opts));
}

#[test]
fn a_bad_member_is_refused_before_any_runs_naming_it() {
    let sc = seed_example().expect("seed");
    let mut ms = members(&sc, 3, 0.1, 9);
    ms[2].initial.follower_positions.pop();
    let prepared = Prepared::new(&sc).expect("set-up");
    let opts = SimOptions::new(1.0, 1e-3, 1);
    match simulate_ensemble(
        &sc,
        &prepared,
        &ms,
        &opts,
        Keep::Samples,
        &Reporter::default(),
    ) {
        Err(CoreError::InvalidInput { field, .. }) => {
            assert_eq!(field, "members[2].initial.follower_positions")
        }
        other => panic!("expected InvalidInput, got {other:?}"),
    }
}
