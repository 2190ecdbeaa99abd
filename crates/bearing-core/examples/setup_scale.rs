//! Set-up costs of a large braced lattice, each timed once: the formation, then the target
//! with `lambda_min(B_ff)` and `lambda_min(L_ff)` as the check and the certificate compute
//! them, with the path each took (sparse Cholesky or multigrid, decided by the predicted
//! factor size), the multigrid hierarchy, the iterations and the time of every phase.
//!
//! Usage: `setup_scale [SIDE] [auto|factor|multigrid] [DEGREE] [BLOCK]` (default 1000, i.e.
//! 10^6 agents, the path by the factor budget, Chebyshev degree 1, LOBPCG block 1); run it under `/usr/bin/time -v` for
//! the peak memory.

use bearing_core::generators::lattice_2d;
use bearing_core::paper::target::{
    lambda_min_and_target, lambda_min_laplacian_ff, SolverOptions, SolverReport, DENSE_LIMIT,
};
use std::time::Instant;

mod support;

fn print_report(r: &SolverReport) {
    print!("  path: {:?}", r.path);
    if let Some(e) = r.predicted_factor_entries {
        print!(
            " (predicted factor: {e} entries, {:.0} MB)",
            e as f64 * 8e-6
        );
    }
    println!();
    if !r.levels.is_empty() {
        println!(
            "  hierarchy: {} levels, operator complexity {:.3}, {:.0} MB",
            r.levels.len(),
            r.operator_complexity,
            r.hierarchy_bytes as f64 * 1e-6
        );
        for l in &r.levels {
            println!(
                "    {:>8} rows {:>8} nodes {:>9} entries  P {:>9} entries  rho {:.3}",
                l.rows, l.nodes, l.nnz, l.p_nnz, l.rho
            );
        }
    }
    if !r.pcg_iterations.is_empty() {
        println!("  conjugate-gradient iterations: {:?}", r.pcg_iterations);
    }
    if let Some(it) = r.lobpcg_iterations {
        println!("  LOBPCG iterations: {it}");
    }
    for (name, secs) in &r.phases {
        println!("    {name}: {secs:.2} s");
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let mut opts = SolverOptions::with_dense_limit(DENSE_LIMIT);
    match args.next().as_deref() {
        Some("factor") => opts.factor_budget_bytes = usize::MAX,
        Some("multigrid") => opts.factor_budget_bytes = 0,
        _ => {}
    }
    if let Some(deg) = args.next().and_then(|a| a.parse().ok()) {
        opts.amg.degree = deg;
    }
    if let Some(block) = args.next().and_then(|a| a.parse().ok()) {
        opts.lobpcg.block = block;
    }
    let t = Instant::now();
    let g = lattice_2d(side, side, 10.0).expect("lattice");
    let f = g.formation().expect("formation");
    println!(
        "formation of {} agents: {:.2} s, peak {:.0} MB",
        f.n(),
        t.elapsed().as_secs_f64(),
        support::status_mb("VmHWM")
    );
    let leaders: Vec<f64> = f
        .leaders()
        .iter()
        .flat_map(|&a| [g.positions[2 * a], g.positions[2 * a + 1]])
        .collect();
    let t = Instant::now();
    let (lambda, target, report) = lambda_min_and_target(&f, &leaders, &opts).expect("analysis");
    let secs = t.elapsed().as_secs_f64();
    let target = target.expect("target");
    let err = target
        .iter()
        .zip(f.followers().iter().flat_map(|&a| [2 * a, 2 * a + 1]))
        .map(|(x, k)| (x - g.positions[k]).abs())
        .fold(0.0, f64::max);
    println!(
        "target + lambda_min(B_ff) = {lambda:.9e}: {secs:.2} s (max |q* - nominal| = \
         {err:.2e}), peak {:.0} MB",
        support::status_mb("VmHWM")
    );
    print_report(&report);
    drop(target);
    let t = Instant::now();
    let (l, report) = lambda_min_laplacian_ff(&f, &opts).expect("lambda_min(L_ff)");
    println!(
        "lambda_min(L_ff) = {l:.9e}: {:.2} s, peak {:.0} MB",
        t.elapsed().as_secs_f64(),
        support::status_mb("VmHWM")
    );
    print_report(&report);
}
