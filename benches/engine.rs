//! Criterion benches of the closed loop: one RK4 step at formation sizes from the seed's six
//! agents to 10^6, in follower-steps per second, and the setup costs at the same sizes.
//! `BEARINGRS_BENCH_QUICK=1` keeps sizes <= 10^4 and shortens the measurements (for CI).
//! The lattices have a leader per `4 x 4` block (`BENCH_LEADER_SPACING`), so that their
//! observer gain meets the paper's condition at every size; the set-up group prints each
//! lattice's `lambda_min(B_ff)` and the time it took.

use bearing_core::engine::closed_loop::ClosedLoop;
use bearing_core::generators::LatticeLeaders;
use bearing_core::paper::laplacian::{bearing_laplacian_sparse, Block};
use bearing_core::paper::target::{
    lambda_min_and_target, lambda_min_bearing_ff, target_followers, SolverOptions, DENSE_LIMIT,
};
use bearing_core::problems::{planar_lattice_with, seed_example, BENCH_LEADER_SPACING};
use bearing_core::Scenario;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn quick() -> bool {
    std::env::var_os("BEARINGRS_BENCH_QUICK").is_some()
}

/// Lattice sides giving about 10^2 .. 10^6 agents.
fn sizes() -> Vec<(usize, usize)> {
    let all = [(10, 10), (32, 32), (100, 100), (317, 316), (1000, 1000)];
    all.into_iter()
        .filter(|(x, y)| !quick() || x * y <= 10_000)
        .collect()
}

/// The benchmark lattice: the seed's closed loop with a leader per block.
fn lattice(nx: usize, ny: usize) -> Scenario {
    planar_lattice_with(nx, ny, LatticeLeaders::Spaced(BENCH_LEADER_SPACING), 1).expect("lattice")
}

fn compiled(sc: &Scenario) -> (ClosedLoop, Vec<f64>) {
    let p = sc.leader.riccati().expect("detectable").p;
    let w = p.nrows();
    let flat: Vec<f64> = (0..w * w).map(|k| p[(k / w, k % w)]).collect();
    let mut sys = ClosedLoop::new(sc, &flat);
    let y = sys.initial_state(sc).expect("initial state");
    (sys, y)
}

fn rk4_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("rk4_step");
    if quick() {
        group
            .sample_size(10)
            .measurement_time(Duration::from_millis(500));
    }
    let seed = seed_example().expect("seed example");
    let mut cases = vec![("seed_example".to_string(), seed)];
    for (nx, ny) in sizes() {
        cases.push((format!("lattice_{}", nx * ny), lattice(nx, ny)));
    }
    for (name, sc) in cases {
        let nf = sc.formation.n_followers();
        let (mut sys, mut y) = compiled(&sc);
        let mut next = vec![0.0; y.len()];
        group.throughput(Throughput::Elements(nf as u64));
        if nf > 100_000 {
            group.sample_size(10);
        }
        group.bench_function(BenchmarkId::new("followers", &name), |b| {
            // The steps run on a pool thread, as `simulate` runs them: a split issued from
            // outside the pool pays two thread wake-ups per step. A small step keeps the
            // stiff planar model stable however long criterion runs.
            b.iter_custom(|iters| {
                let mut elapsed = Duration::ZERO;
                rayon::scope(|s| {
                    s.spawn(|_| {
                        let start = Instant::now();
                        for _ in 0..iters {
                            sys.step_into(black_box(&y), &mut next, 1e-5);
                            std::mem::swap(&mut y, &mut next);
                        }
                        elapsed = start.elapsed();
                    })
                });
                elapsed
            })
        });
    }
    group.finish();
}

/// The setup group's problems: the seed example (n = 6) and lattices of about 10^2 .. 10^6
/// agents (10^4 at most in quick mode).
fn setup_cases() -> Vec<(usize, Scenario)> {
    let mut cases = vec![(6, seed_example().expect("seed example"))];
    for (nx, ny) in [(10, 10), (32, 32), (100, 100), (317, 316), (1000, 1000)] {
        if !quick() || nx * ny <= 10_000 {
            cases.push((nx * ny, lattice(nx, ny)));
        }
    }
    cases
}

fn setup(c: &mut Criterion) {
    let mut group = c.benchmark_group("setup");
    group.sample_size(10);
    if quick() {
        group.measurement_time(Duration::from_millis(500));
    }
    for (n, sc) in setup_cases() {
        let f = &sc.formation;
        let leaders = &sc.initial.leader_positions;
        let t = Instant::now();
        let lambda = lambda_min_bearing_ff(f, &SolverOptions::default()).expect("lambda_min");
        eprintln!(
            "n = {n}: lambda_min(B_ff) = {lambda:.6e} ({:.2} s)",
            t.elapsed().as_secs_f64()
        );
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(BenchmarkId::new("bearing_laplacian_ff", n), |b| {
            b.iter(|| bearing_laplacian_sparse(f, Block::Followers, Block::Followers))
        });
        // Dense below DENSE_LIMIT rows, sparse Cholesky + Lanczos above, multigrid where the
        // factor would exceed FACTOR_BUDGET_BYTES (10^6): a sample there is a whole multigrid
        // set-up, so only the combined figure the SPEC names is measured at that size.
        if n < 1_000_000 {
            group.bench_function(BenchmarkId::new("target", n), |b| {
                b.iter(|| {
                    target_followers(f, leaders, &SolverOptions::for_target()).expect("target")
                })
            });
            let kind = if f.n_followers() * f.dim() <= DENSE_LIMIT {
                "lambda_min_bff_dense"
            } else {
                "lambda_min_bff_sparse"
            };
            group.bench_function(BenchmarkId::new(kind, n), |b| {
                b.iter(|| lambda_min_bearing_ff(f, &SolverOptions::default()).expect("lambda_min"))
            });
        }
        group.bench_function(BenchmarkId::new("target_and_lambda_min_bff", n), |b| {
            b.iter(|| {
                let (lambda, target, _) =
                    lambda_min_and_target(f, leaders, &SolverOptions::default()).expect("analysis");
                (lambda, target.expect("target"))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, rk4_step, setup);
criterion_main!(benches);
