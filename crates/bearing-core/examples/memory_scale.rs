//! Resident memory of a large braced-lattice run, phase by phase (core only): the scenario,
//! the compiled closed loop, the target, one RK4 step, the samples of `simulate`.
//! Usage: `memory_scale [SIDE] [STEPS]` (default 1000, i.e. 10^6 agents, 4 steps); run it
//! under `/usr/bin/time -v` for the peak.

use bearing_core::engine::simulate::{simulate, SimOptions};
use bearing_core::problems::planar_lattice;
use std::time::Instant;

mod support;

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(4);
    println!("start: {:.0} MB", support::status_mb("VmRSS"));
    let t = Instant::now();
    let sc = planar_lattice(side, side, 1).expect("lattice");
    println!(
        "scenario ({} agents): {:.2} s, RSS {:.0} MB",
        sc.formation.n(),
        t.elapsed().as_secs_f64(),
        support::status_mb("VmRSS")
    );
    let dt = 1e-5;
    let opts = SimOptions::new(steps as f64 * dt, dt, steps);
    phases(&sc);
    let t = Instant::now();
    let mut peak_seen = 0.0f64;
    let traj = simulate(&sc, &opts, &mut |_| {
        peak_seen = peak_seen.max(support::status_mb("VmRSS"));
        true
    })
    .expect("simulate");
    println!(
        "simulate ({steps} steps, {} samples): {:.2} s, RSS at progress reports {:.0} MB, after {:.0} MB",
        traj.t.len(),
        t.elapsed().as_secs_f64(),
        peak_seen,
        support::status_mb("VmRSS")
    );
}

/// The parts `simulate` builds, one after the other, with the memory each adds.
fn phases(sc: &bearing_core::paper::scenario::Scenario) {
    use bearing_core::engine::closed_loop::ClosedLoop;
    let base = support::status_mb("VmRSS");
    let t = Instant::now();
    let target = bearing_core::paper::target::target_followers(
        &sc.formation,
        &sc.initial.leader_positions,
        &bearing_core::paper::target::SolverOptions::for_target(),
    )
    .expect("target");
    println!(
        "  target: {:.2} s, +{:.0} MB kept",
        t.elapsed().as_secs_f64(),
        support::status_mb("VmRSS") - base
    );
    let p = sc.leader.riccati().expect("detectable").p;
    let w = p.nrows();
    let flat: Vec<f64> = (0..w * w).map(|k| p[(k / w, k % w)]).collect();
    let m0 = support::status_mb("VmRSS");
    let mut sys = ClosedLoop::new(sc, &flat);
    println!(
        "  ClosedLoop::new: +{:.0} MB",
        support::status_mb("VmRSS") - m0
    );
    let m0 = support::status_mb("VmRSS");
    let y = sys.initial_state(sc).expect("initial state");
    println!(
        "  initial state ({} values): +{:.0} MB",
        y.len(),
        support::status_mb("VmRSS") - m0
    );
    let m0 = support::status_mb("VmRSS");
    let v1 = bearing_core::analysis::energy::V1::new(sc);
    println!("  V1::new: +{:.0} MB", support::status_mb("VmRSS") - m0);
    let mut next = vec![0.0; y.len()];
    let m0 = support::status_mb("VmRSS");
    sys.step_into(&y, &mut next, 1e-5);
    println!(
        "  first step (RK4 buffers, next): +{:.0} MB",
        support::status_mb("VmRSS") - m0
    );
    let m0 = support::status_mb("VmRSS");
    sys.diagnostics(&next);
    println!("  diagnostics: +{:.0} MB", support::status_mb("VmRSS") - m0);
    println!(
        "  total over the scenario: {:.0} MB",
        support::status_mb("VmRSS") - base
    );
    drop((target, v1, sys, y, next));
}
