//! Resident memory of a large braced-lattice run, phase by phase (core only): the scenario,
//! the compiled closed loop, the target, one RK4 step, the samples of `simulate`.
//! Usage: `memory_scale [SIDE] [STEPS]` (default 1000, i.e. 10^6 agents, 4 steps); run it
//! under `/usr/bin/time -v` for the peak.

use bearing_core::problems::planar_lattice;
use bearing_core::simulate::{simulate, SimOptions};
use std::time::Instant;

fn rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1e3)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(4);
    println!("start: {:.0} MB", rss_mb());
    let t = Instant::now();
    let sc = planar_lattice(side, side, 1).expect("lattice");
    println!(
        "scenario ({} agents): {:.2} s, RSS {:.0} MB",
        sc.formation.n(),
        t.elapsed().as_secs_f64(),
        rss_mb()
    );
    let dt = 1e-5;
    let opts = SimOptions::new(steps as f64 * dt, dt, steps);
    phases(&sc);
    let t = Instant::now();
    let mut peak_seen = 0.0f64;
    let traj = simulate(&sc, &opts, &mut |_| {
        peak_seen = peak_seen.max(rss_mb());
        true
    })
    .expect("simulate");
    println!(
        "simulate ({steps} steps, {} samples): {:.2} s, RSS at progress reports {:.0} MB, after {:.0} MB",
        traj.t.len(),
        t.elapsed().as_secs_f64(),
        peak_seen,
        rss_mb()
    );
}

/// The parts `simulate` builds, one after the other, with the memory each adds.
fn phases(sc: &bearing_core::scenario::Scenario) {
    use bearing_core::closed_loop::ClosedLoop;
    let base = rss_mb();
    let t = Instant::now();
    let target =
        bearing_core::target::target_followers(&sc.formation, &sc.initial.leader_positions)
            .expect("target");
    println!(
        "  target: {:.2} s, +{:.0} MB kept",
        t.elapsed().as_secs_f64(),
        rss_mb() - base
    );
    let p = sc.leader.riccati().expect("detectable").p;
    let w = p.nrows();
    let flat: Vec<f64> = (0..w * w).map(|k| p[(k / w, k % w)]).collect();
    let m0 = rss_mb();
    let mut sys = ClosedLoop::new(sc, &flat);
    println!("  ClosedLoop::new: +{:.0} MB", rss_mb() - m0);
    let m0 = rss_mb();
    let y = sys.initial_state(sc).expect("initial state");
    println!(
        "  initial state ({} values): +{:.0} MB",
        y.len(),
        rss_mb() - m0
    );
    let m0 = rss_mb();
    let v1 = bearing_core::energy::V1::new(sc);
    println!("  V1::new: +{:.0} MB", rss_mb() - m0);
    let mut next = vec![0.0; y.len()];
    let m0 = rss_mb();
    sys.step_into(&y, &mut next, 1e-5);
    println!("  first step (RK4 buffers, next): +{:.0} MB", rss_mb() - m0);
    let m0 = rss_mb();
    sys.diagnostics(&next);
    println!("  diagnostics: +{:.0} MB", rss_mb() - m0);
    println!("  total over the scenario: {:.0} MB", rss_mb() - base);
    drop((target, v1, sys, y, next));
}
