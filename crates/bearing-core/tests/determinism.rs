//! Same inputs give bit-identical outputs whatever the number of threads, on formations
//! large enough to take the parallel path (uniform and heterogeneous parameter counts).

use bearing_core::engine::closed_loop::PARALLEL_FOLLOWERS;
use bearing_core::{
    simulate, ConsistentPlanar, Controller, Formation, Initial, InitialObserver, InitialParameters,
    InitialVelocity, LeaderSystem, Model, PointMass, Scenario, SeedPlanar, SimOptions, Trajectory,
};
use bearing_linalg::Rng;
use nalgebra::{DMatrix, DVector};

fn lattice(nx: usize, ny: usize, mixed: bool) -> Scenario {
    let id = |x: usize, y: usize| y * nx + x;
    let mut pos = Vec::new();
    let mut edges = Vec::new();
    for y in 0..ny {
        for x in 0..nx {
            pos.extend([x as f64, y as f64]);
            if x + 1 < nx {
                edges.push((id(x, y), id(x + 1, y)));
            }
            if y + 1 < ny {
                edges.push((id(x, y), id(x, y + 1)));
            }
            if x + 1 < nx && y + 1 < ny {
                edges.push((id(x, y), id(x + 1, y + 1)));
            }
        }
    }
    let leaders = [id(0, 0), id(nx - 1, ny - 1)];
    let f = Formation::from_positions(&pos, 2, &edges, &leaders).unwrap();
    let nf = f.n_followers();
    let w = 0.5;
    let leader = LeaderSystem::new(
        DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, w, 0.0, -w, 0.0]),
        DMatrix::from_row_slice(2, 3, &[0.6, 0.0, 0.0, 0.3, 0.3, 0.0]),
        DVector::from_vec(vec![1.0, 1.0, 0.0]),
    )
    .unwrap();
    let models: Vec<Model> = (0..nf)
        .map(|i| match (mixed, i % 3) {
            (true, 0) => Model::SeedPlanar(SeedPlanar::default()),
            (true, 1) => Model::ConsistentPlanar(ConsistentPlanar::default()),
            _ => Model::PointMass(PointMass::new(2, 1.0 + 0.01 * (i % 7) as f64, 0.2).unwrap()),
        })
        .collect();
    let controller = Controller::new(
        2.0,
        vec![DMatrix::identity(2, 2) * 2.0; nf],
        models
            .iter()
            .map(|m| {
                let r = bearing_core::ElModel::n_params(m);
                DMatrix::identity(r, r)
            })
            .collect(),
    )
    .unwrap();
    let mut rng = Rng::new(3);
    let lp: Vec<f64> = leaders
        .iter()
        .flat_map(|&a| pos[2 * a..2 * a + 2].to_vec())
        .collect();
    let fp: Vec<f64> = f
        .followers()
        .iter()
        .flat_map(|&a| pos[2 * a..2 * a + 2].to_vec())
        .map(|x| x + rng.symmetric(0.1))
        .collect();
    let initial = Initial {
        leader_positions: lp,
        follower_positions: fp,
        velocity: InitialVelocity::Sliding(rng.vec(nf * 2, 0.1)),
        observer: InitialObserver::EtaTilde(rng.vec(nf * 3, 0.5)),
        parameters: InitialParameters::ThetaTilde(
            models
                .iter()
                .map(|m| rng.vec(bearing_core::ElModel::n_params(m), 0.1))
                .collect(),
        ),
    };
    Scenario::new(f, leader, models, controller, initial).unwrap()
}

fn run_with(threads: usize, sc: &Scenario) -> Trajectory {
    bearing_core::testing::pool(threads)
        .install(|| simulate(sc, &SimOptions::new(0.02, 1e-3, 5), &mut |_| true).unwrap())
}

#[test]
fn bit_identical_for_one_two_and_four_threads() {
    for mixed in [false, true] {
        let sc = lattice(48, 48, mixed);
        assert!(sc.formation.n_followers() >= PARALLEL_FOLLOWERS);
        let one = run_with(1, &sc);
        for threads in [2, 4] {
            let other = run_with(threads, &sc);
            // bitwise, so that NaN (V2 is not evaluated at this size) compares equal to NaN
            let bits = |t: &Trajectory| {
                [
                    &t.t, &t.q, &t.qdot, &t.target, &t.eta, &t.eta_hat, &t.s, &t.tau,
                ]
                .into_iter()
                .chain([
                    &t.theta_hat,
                    &t.position_error,
                    &t.min_distance,
                    &t.v1,
                    &t.v2,
                ])
                .flat_map(|v| v.iter().map(|x| x.to_bits()))
                .collect::<Vec<u64>>()
            };
            assert!(
                bits(&one) == bits(&other),
                "{threads} threads, mixed = {mixed}"
            );
        }
        // and the run is not trivial
        assert!(one
            .q
            .iter()
            .zip(&one.q[one.q.len() / 2..])
            .any(|(a, b)| a != b));
    }
}
