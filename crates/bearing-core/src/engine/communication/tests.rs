//! Laws of the communicating run. Its agreement with the NumPy reference, mode by mode, is
//! tested in Python (`tests/test_communication.py`).

use super::*;
use crate::engine::prepared::Prepared;
use crate::engine::simulate::{simulate, SimOptions};
use crate::paper::scenario::{InitialObserver, Scenario};
use crate::problems::{planar_lattice, seed_example};
use crate::testing::pool;
use crate::trajectory::Trajectory;

fn run(sc: &Scenario, opts: &SimOptions, comm: &Communication) -> crate::Result<Trajectory> {
    let prepared = Prepared::new(sc)?;
    simulate_communicating(sc, &prepared, opts, comm, &[], None, &mut |_| true)
        .map(|r| r.trajectory)
}

/// A schedule that switches nothing: the communicating path with every value exact.
fn exact() -> Communication {
    Communication {
        schedule: vec![Switch {
            time: 0.0,
            remove: Vec::new(),
            add: Vec::new(),
        }],
        ..Communication::default()
    }
}

#[test]
fn exact_values_through_the_communicating_path_are_the_plain_run() {
    let sc = seed_example().expect("seed");
    let opts = SimOptions::new(2.0, 1e-3, 50);
    let plain = simulate(&sc, &opts, &mut |_| true).expect("plain");
    let linked = run(&sc, &opts, &exact()).expect("exact links");
    let scale = plain.q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, b) in plain.q.iter().zip(&linked.q) {
        assert!((a - b).abs() <= 1e-12 * scale, "{a} vs {b}");
    }
    for (a, b) in plain.tau.iter().zip(&linked.tau) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "tau {a} vs {b}");
    }
}

#[test]
fn a_follower_cut_off_from_every_link_runs_its_observer_open_loop() {
    // With no link, follower i's observer is eta_hat_i' = S eta_hat_i, the exosystem's own
    // equation: started at 2 eta(0), it stays at 2 eta(t), whatever S is. RK4 is linear, so
    // the law holds for the discrete runs to rounding. A follower with links does not.
    let mut sc = seed_example().expect("seed");
    let (nf, w) = (sc.formation.n_followers(), sc.leader.w());
    let eta0 = sc.leader.eta0().as_slice().to_vec();
    let eta_hat: Vec<f64> = (0..nf * w).map(|k| 2.0 * eta0[k % w]).collect();
    sc.initial.observer = InitialObserver::EtaHat(eta_hat);
    let cut = sc.formation.followers()[1];
    let links: Vec<(usize, usize)> = sc
        .formation
        .edges()
        .iter()
        .copied()
        .filter(|&(a, b)| a == cut || b == cut)
        .collect();
    assert!(!links.is_empty());
    let comm = Communication {
        schedule: vec![Switch {
            time: 0.0,
            remove: links,
            add: Vec::new(),
        }],
        ..Communication::default()
    };
    let traj = run(&sc, &SimOptions::new(3.0, 1e-3, 100), &comm).expect("run");
    let gap = |i: usize| {
        (0..traj.t.len())
            .flat_map(|k| {
                let eh = &traj.eta_hat[(k * nf + i) * w..][..w];
                let eta = &traj.eta[k * w..][..w];
                (0..w).map(move |a| (eh[a] - 2.0 * eta[a]).abs())
            })
            .fold(0.0, f64::max)
    };
    let slot = sc.formation.follower_slot(cut).expect("a follower");
    assert!(gap(slot) < 1e-10, "cut-off follower: {}", gap(slot));
    let other = (slot + 1) % nf;
    assert!(
        gap(other) > 1e-3,
        "a connected follower follows its neighbours"
    );
}

#[test]
fn a_sampled_lossy_noisy_run_is_the_same_on_one_two_and_four_threads_and_follows_its_seed() {
    // 64 x 64: the rates, the state's passes and the received records are all long enough
    // to be split over threads
    let sc = planar_lattice(64, 64, 5).expect("lattice");
    let opts = SimOptions::new(0.02, 1e-3, 5);
    let comm = |seed| Communication {
        period: Some(3e-3),
        offsets: Offsets::Random,
        delay: Delay::Uniform(2e-3),
        loss: 0.3,
        position_noise: 0.01,
        velocity_noise: 0.02,
        seed,
        ..Communication::default()
    };
    let one = pool(1)
        .install(|| run(&sc, &opts, &comm(9)))
        .expect("1 thread");
    for threads in [2, 4] {
        let many = pool(threads)
            .install(|| run(&sc, &opts, &comm(9)))
            .expect("threads");
        assert_eq!(many, one, "{threads} threads");
    }
    let other = pool(2)
        .install(|| run(&sc, &opts, &comm(10)))
        .expect("seed 10");
    assert_ne!(other.q, one.q, "another seed, other draws");
}

#[test]
fn a_continuous_delay_is_read_off_the_history_the_same_on_any_thread_count() {
    let sc = planar_lattice(64, 64, 5).expect("lattice");
    let opts = SimOptions::new(0.01, 1e-3, 5);
    let comm = Communication {
        delay: Delay::Uniform(2.5e-3),
        ..Communication::default()
    };
    let one = pool(1)
        .install(|| run(&sc, &opts, &comm))
        .expect("1 thread");
    let two = pool(2)
        .install(|| run(&sc, &opts, &comm))
        .expect("2 threads");
    assert_eq!(one, two);
}

#[test]
fn options_that_do_not_fit_the_step_or_the_graph_are_refused_naming_the_field() {
    let sc = seed_example().expect("seed");
    let opts = SimOptions::new(0.1, 1e-3, 10);
    let refused = |comm: Communication, field: &str| match run(&sc, &opts, &comm) {
        Err(crate::CoreError::InvalidInput { field: f, .. }) => assert_eq!(f, field),
        other => panic!("expected InvalidInput({field}), got {other:?}"),
    };
    let base = Communication::default;
    refused(
        Communication {
            period: Some(1.5e-3),
            ..base()
        },
        "communication.period",
    );
    refused(
        Communication {
            delay: Delay::Uniform(5e-4),
            ..base()
        },
        "communication.delay",
    );
    refused(
        Communication {
            period: Some(2e-3),
            delay: Delay::Uniform(1.5e-3),
            ..base()
        },
        "communication.delay",
    );
    refused(
        Communication {
            loss: 0.1,
            ..base()
        },
        "communication.loss",
    );
    refused(
        Communication {
            delay: Delay::PerLink(vec![(0, 1, 0.01)]),
            ..base()
        },
        "communication.delay[0]",
    );
    refused(
        Communication {
            schedule: vec![Switch {
                time: 0.0,
                remove: vec![(0, 1)],
                add: Vec::new(),
            }],
            ..base()
        },
        "communication.schedule[0].remove[0]",
    );
    refused(
        Communication {
            schedule: vec![Switch {
                time: 1.5e-3 / 2.0,
                remove: Vec::new(),
                add: Vec::new(),
            }],
            ..base()
        },
        "communication.schedule[0].time",
    );
}

#[test]
fn a_history_that_cannot_fit_in_memory_is_refused_before_the_run() {
    // 10^7 s of delay at dt = 1e-3 is 10^10 step ends of the whole state
    let sc = seed_example().expect("seed");
    let opts = SimOptions::new(0.01, 1e-3, 1);
    for delay in [1e7, 1e300] {
        let comm = Communication {
            delay: Delay::Uniform(delay),
            ..Communication::default()
        };
        match run(&sc, &opts, &comm) {
            Err(crate::CoreError::OutOfMemory { field, .. }) => {
                assert_eq!(field, "communication.delay")
            }
            other => panic!("expected OutOfMemory, got {other:?}"),
        }
    }
}
