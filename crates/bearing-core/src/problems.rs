//! Canonical problems shared by tests, benches and the Python package: the seed paper's
//! example, a 3-D lattice of point masses and a heterogeneous planar mix.

use crate::error::Result;
use crate::generators::LatticeLeaders;
use crate::paper::control::Controller;
use crate::paper::formation::Formation;
use crate::paper::leader::LeaderSystem;
use crate::paper::models::{ConsistentPlanar, Model, PointMass, SeedPlanar};
use crate::paper::scenario::{
    Initial, InitialObserver, InitialParameters, InitialVelocity, Scenario,
};
use crate::paper::target::{target_followers, SolverOptions};
use bearing_linalg::Rng;
use nalgebra::{DMatrix, DVector};

/// The seed's edges (0-based: the paper's agent `k` is `k - 1`), with the printed bearings.
pub fn seed_edges_and_bearings() -> (Vec<(usize, usize)>, Vec<f64>) {
    let r2 = std::f64::consts::FRAC_1_SQRT_2;
    let r5 = 1.0 / 5f64.sqrt();
    let printed: [((usize, usize), [f64; 2]); 12] = [
        ((3, 1), [1.0, 0.0]),
        ((3, 2), [r2, r2]),
        ((3, 4), [0.0, 1.0]),
        ((4, 2), [1.0, 0.0]),
        ((4, 5), [r2, -r2]),
        ((4, 6), [-1.0, 0.0]),
        ((3, 5), [1.0, 0.0]),
        ((3, 6), [-r2, r2]),
        ((4, 1), [r2, -r2]),
        ((5, 2), [0.0, 1.0]),
        ((5, 6), [-2.0 * r5, r5]),
        ((6, 1), [2.0 * r5, -r5]),
    ];
    let edges = printed.iter().map(|((i, j), _)| (i - 1, j - 1)).collect();
    let bearings = printed.iter().flat_map(|(_, g)| *g).collect();
    (edges, bearings)
}

/// The seed's leader system: `S = [[0,0,0],[0,0,w],[0,-w,0]]` with `w = pi/2`,
/// `F = [[0.6,0,0],[0.3,0.3,0]]`, `eta(0) = (10, 1, 0)`.
pub fn seed_leader() -> LeaderSystem {
    let w = std::f64::consts::FRAC_PI_2;
    LeaderSystem::new(
        DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, w, 0.0, -w, 0.0]),
        DMatrix::from_row_slice(2, 3, &[0.6, 0.0, 0.0, 0.3, 0.3, 0.0]),
        DVector::from_vec(vec![10.0, 1.0, 0.0]),
    )
    .expect("the seed's leader system is well formed")
}

/// Values the seed leaves out, chosen here (documented in the Python `seed_example`).
pub mod seed_choices {
    /// Leaders 1 and 2 at `(0, 0)` and `(0, -100)`: the only relative placement the printed
    /// bearings allow (they force `q_2 - q_1` to be vertical), scaled so that the rectangle's
    /// side is the 100 the seed quotes.
    pub const LEADER_POSITIONS: [f64; 4] = [0.0, 0.0, 0.0, -100.0];
    /// Observer gain: `2 lambda_min(L_ff) mu = 2.88 > 1`.
    pub const OBSERVER_GAIN: f64 = 1.0;
    /// `Lambda_s = K_S I`.
    pub const K_S: f64 = 2.0;
    /// `Lambda_theta = K_THETA I`.
    pub const K_THETA: f64 = 1.0;
    /// Followers start at the target plus a uniform offset in `[-5, 5)^2`.
    pub const POSITION_SPREAD: f64 = 5.0;
    /// Seed of the deterministic generator for the random initial conditions.
    pub const SEED: u64 = 2024;
}

/// The seed paper's example with its printed data (bearings, leader system, model) and the
/// values it leaves out chosen as in [`seed_choices`]. The random initial conditions follow
/// the seed's recipe: `eta_tilde(0) ~ U(-5, 5)`, `s(0) ~ U(-1, 1)`, `theta_tilde(0) ~
/// U(-0.5, 0.5)`, drawn from a fixed-seed generator.
pub fn seed_example() -> Result<Scenario> {
    use seed_choices::*;
    let (edges, bearings) = seed_edges_and_bearings();
    let formation = Formation::new(6, 2, &edges, &bearings, &[0, 1])?;
    let leader = seed_leader();
    let nf = formation.n_followers();
    let models = vec![Model::SeedPlanar(SeedPlanar::default()); nf];
    let controller = Controller::new(
        OBSERVER_GAIN,
        vec![DMatrix::identity(2, 2) * K_S],
        vec![DMatrix::identity(8, 8) * K_THETA],
    )?;
    let mut rng = Rng::new(SEED);
    let target = target_followers(&formation, &LEADER_POSITIONS, &SolverOptions::for_target())?;
    let follower_positions = target
        .iter()
        .map(|x| x + rng.symmetric(POSITION_SPREAD))
        .collect();
    let eta_tilde = rng.vec(nf * 3, 5.0);
    let s0 = rng.vec(nf * 2, 1.0);
    let theta_tilde = (0..nf).map(|_| rng.vec(8, 0.5)).collect();
    Scenario::new(
        formation,
        leader,
        models,
        controller,
        Initial {
            leader_positions: LEADER_POSITIONS.to_vec(),
            follower_positions,
            velocity: InitialVelocity::Sliding(s0),
            observer: InitialObserver::EtaTilde(eta_tilde),
            parameters: InitialParameters::ThetaTilde(theta_tilde),
        },
    )
}

/// A bearing-rigid 3-D lattice of `nx x ny x nz` point masses with unit spacing, edges along
/// the axes and the face diagonals, four leaders at corners not all coplanar, and random
/// initial offsets from the target.
pub fn lattice_3d(nx: usize, ny: usize, nz: usize, seed: u64) -> Result<Scenario> {
    let id = |x: usize, y: usize, z: usize| (z * ny + y) * nx + x;
    let mut pos = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                pos.extend([x as f64, y as f64, z as f64]);
            }
        }
    }
    let mut edges = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let a = id(x, y, z);
                if x + 1 < nx {
                    edges.push((a, id(x + 1, y, z)));
                }
                if y + 1 < ny {
                    edges.push((a, id(x, y + 1, z)));
                }
                if z + 1 < nz {
                    edges.push((a, id(x, y, z + 1)));
                }
                if x + 1 < nx && y + 1 < ny {
                    edges.push((a, id(x + 1, y + 1, z)));
                }
                if x + 1 < nx && z + 1 < nz {
                    edges.push((a, id(x + 1, y, z + 1)));
                }
                if y + 1 < ny && z + 1 < nz {
                    edges.push((a, id(x, y + 1, z + 1)));
                }
            }
        }
    }
    let leaders = vec![
        id(0, 0, 0),
        id(nx - 1, 0, 0),
        id(0, ny - 1, 0),
        id(0, 0, nz - 1),
    ];
    let formation = Formation::from_positions(&pos, 3, &edges, &leaders)?;
    let nf = formation.n_followers();
    let s = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0, 0.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, -1.0, 0.0, 0.0, //
            0.0, 0.0, 0.0, 0.0,
        ],
    );
    let f = DMatrix::from_row_slice(
        3,
        4,
        &[0.5, 0.0, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.3, 0.2],
    );
    let leader = LeaderSystem::new(s, f, DVector::from_vec(vec![1.0, 0.5, 0.0, 0.2]))?;
    let mut rng = Rng::new(seed);
    let models = (0..nf)
        .map(|_| {
            let m = 0.5 + rng.uniform();
            let c = 0.5 * rng.uniform();
            PointMass::new(3, m, c).map(Model::PointMass)
        })
        .collect::<Result<Vec<_>>>()?;
    let controller = Controller::new(
        2.0,
        vec![DMatrix::identity(3, 3) * 3.0],
        vec![DMatrix::identity(2, 2)],
    )?;
    let leader_positions: Vec<f64> = formation
        .leaders()
        .iter()
        .flat_map(|&a| pos[a * 3..a * 3 + 3].to_vec())
        .collect();
    let follower_positions = formation
        .followers()
        .iter()
        .flat_map(|&a| pos[a * 3..a * 3 + 3].to_vec())
        .map(|x| x + rng.symmetric(0.3))
        .collect();
    let eta_tilde = rng.vec(nf * 4, 1.0);
    let velocities = rng.vec(nf * 3, 0.5);
    let theta_hat = (0..nf).map(|_| vec![0.0; 2]).collect();
    Scenario::new(
        formation,
        leader,
        models,
        controller,
        Initial {
            leader_positions,
            follower_positions,
            velocity: InitialVelocity::Velocities(velocities),
            observer: InitialObserver::EtaTilde(eta_tilde),
            parameters: InitialParameters::ThetaHat(theta_hat),
        },
    )
}

/// The seed's formation with heterogeneous followers: seed, consistent and point-mass
/// models with different parameters, and per-follower gains.
pub fn heterogeneous_planar() -> Result<Scenario> {
    let base = seed_example()?;
    let models = vec![
        Model::SeedPlanar(SeedPlanar::default()),
        Model::ConsistentPlanar(ConsistentPlanar::default()),
        Model::ConsistentPlanar(ConsistentPlanar::new(&[1.5, -0.4, 0.2, 0.3, 0.1])?),
        Model::PointMass(PointMass::new(2, 0.8, 0.25)?),
    ];
    let k_s = vec![
        DMatrix::identity(2, 2) * 2.0,
        DMatrix::from_row_slice(2, 2, &[3.0, 0.5, 0.5, 1.0]),
        DMatrix::identity(2, 2) * 1.5,
        DMatrix::identity(2, 2) * 4.0,
    ];
    let k_theta = models
        .iter()
        .enumerate()
        .map(|(i, m)| {
            use crate::paper::models::ElModel;
            DMatrix::identity(m.n_params(), m.n_params()) * (0.5 + 0.25 * i as f64)
        })
        .collect();
    let controller = Controller::new(1.5, k_s, k_theta)?;
    let mut rng = Rng::new(99);
    let theta_hat = models
        .iter()
        .map(|m| {
            use crate::paper::models::ElModel;
            m.theta().iter().map(|t| t + rng.symmetric(0.2)).collect()
        })
        .collect();
    let mut initial = base.initial.clone();
    initial.parameters = InitialParameters::ThetaHat(theta_hat);
    Scenario::new(base.formation, base.leader, models, controller, initial)
}

/// Leaders of the benchmark lattices: one per `4 x 4` block. Then `lambda_min(L_ff)` is at
/// least the leaders' cell bound 0.28 at every size (`laplacian_ff_cell_bound`), so the
/// observer gain 2 of [`planar_lattice_with`] meets `2 lambda_min(L_ff) mu > 1` provably,
/// and `lambda_min(B_ff)` stays near 0.06 instead of falling like `1 / n`.
pub const BENCH_LEADER_SPACING: usize = 4;

/// [`planar_lattice_with`] with the lattice's two corner leaders.
pub fn planar_lattice(nx: usize, ny: usize, seed: u64) -> Result<Scenario> {
    planar_lattice_with(nx, ny, LatticeLeaders::Corners, seed)
}

/// The benchmark problem: the seed's leader system and printed model on an `nx x ny`
/// braced lattice (spacing 10) with leaders placed by `leaders`, followers at their nominal
/// positions plus uniform offsets in `[-1, 1)`, observer gain 2, `k_s = 2 I`, `k_theta = I`.
/// The benches use `LatticeLeaders::Spaced(BENCH_LEADER_SPACING)`; with the two corners the
/// gain 2 does not meet the observer gain condition beyond a few agents (`lambda_min(L_ff)`
/// falls like `1 / n`), which a per-step timing does not need.
pub fn planar_lattice_with(
    nx: usize,
    ny: usize,
    leaders: LatticeLeaders,
    seed: u64,
) -> Result<Scenario> {
    let g = crate::generators::lattice_2d_with(nx, ny, 10.0, leaders)?;
    let formation = g.formation()?;
    let nf = formation.n_followers();
    let models = vec![Model::SeedPlanar(SeedPlanar::default()); nf];
    let controller = Controller::new(
        2.0,
        vec![DMatrix::identity(2, 2) * 2.0],
        vec![DMatrix::identity(8, 8)],
    )?;
    let mut rng = Rng::new(seed);
    let at = |a: usize| g.positions[2 * a..2 * a + 2].to_vec();
    let leader_positions = formation.leaders().iter().flat_map(|&a| at(a)).collect();
    let follower_positions = formation
        .followers()
        .iter()
        .flat_map(|&a| at(a))
        .map(|x| x + rng.symmetric(1.0))
        .collect();
    let s0 = rng.vec(nf * 2, 0.5);
    let eta_tilde = rng.vec(nf * 3, 1.0);
    Scenario::new(
        formation,
        seed_leader(),
        models,
        controller,
        Initial {
            leader_positions,
            follower_positions,
            velocity: InitialVelocity::Sliding(s0),
            observer: InitialObserver::EtaTilde(eta_tilde),
            parameters: InitialParameters::ThetaTilde(vec![vec![0.0; 8]; nf]),
        },
    )
}
