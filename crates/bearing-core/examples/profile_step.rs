//! RK4 steps of the benchmark lattice, for profilers (`cargo build --profile profiling
//! --example profile_step`, then e.g. `valgrind --tool=callgrind`).
//! Usage: `profile_step [SIDE] [STEPS]` (default a 100 x 100 lattice, 20 steps).

use bearing_core::engine::closed_loop::ClosedLoop;
use bearing_core::problems::planar_lattice;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20);
    let sc = planar_lattice(side, side, 1).expect("lattice");
    let p = sc.leader.riccati().expect("detectable").p;
    let w = p.nrows();
    let flat: Vec<f64> = (0..w * w).map(|k| p[(k / w, k % w)]).collect();
    let mut sys = ClosedLoop::new(&sc, &flat);
    let mut y = sys.initial_state(&sc).expect("initial state");
    let mut next = vec![0.0; y.len()];
    // on a pool thread, as `simulate` runs its time loop
    let per = rayon::scope(|_| {
        let start = Instant::now();
        for _ in 0..steps {
            sys.step_into(&y, &mut next, 1e-5);
            std::mem::swap(&mut y, &mut next);
        }
        start.elapsed().as_secs_f64() / steps as f64
    });
    let nf = sc.formation.n_followers();
    println!(
        "{nf} followers: {:.3} ms per RK4 step, {:.3e} follower-steps/s",
        per * 1e3,
        nf as f64 / per
    );
}
