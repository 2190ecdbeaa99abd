//! Set-up costs of a large braced lattice, each timed once: formation, `B_ff` assembly, the
//! target (sparse Cholesky), `lambda_min(B_ff)` (shift-invert Lanczos), `lambda_min(L_ff)`.
//! Usage: `setup_scale [SIDE]` (default 1000, i.e. 10^6 agents); run it under
//! `/usr/bin/time -v` for the peak memory.

use bearing_core::generators::lattice_2d;
use bearing_core::laplacian::{bearing_laplacian_sparse, Block};
use bearing_core::target::{lambda_min_and_target, lambda_min_laplacian_ff_with, DENSE_LIMIT};
use std::time::Instant;

fn main() {
    let side: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let t = Instant::now();
    let g = lattice_2d(side, side, 10.0).expect("lattice");
    let f = g.formation().expect("formation");
    println!(
        "formation of {} agents: {:.2} s",
        f.n(),
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let bff = bearing_laplacian_sparse(&f, Block::Followers, Block::Followers);
    println!(
        "B_ff assembly ({} rows, {} entries): {:.2} s",
        bff.nrows,
        bff.nnz(),
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let chol = bearing_core::cholesky::SparseCholesky::new(&bff, 2).expect("factor");
    println!(
        "  sparse Cholesky alone: {:.2} s, {} factor entries ({:.0} MB)",
        t.elapsed().as_secs_f64(),
        chol.factor_entries(),
        chol.factor_entries() as f64 * 8e-6
    );
    let mut x = vec![1.0; bff.nrows];
    let t = Instant::now();
    chol.solve_in_place(&mut x);
    println!("  one solve: {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let opts = bearing_core::eigen::LanczosOptions {
        basis: bearing_core::eigen::basis_within(
            bearing_core::target::LANCZOS_BASIS_BYTES,
            bff.nrows,
        ),
        ..Default::default()
    };
    let pair = bearing_core::eigen::lambda_min_factored(&bff, &chol, &opts, "lambda_min(B_ff)")
        .expect("lambda_min");
    println!(
        "  Lanczos alone: {:.2} s, {} solves, lambda_min {:.9e}, residual {:.1e}",
        t.elapsed().as_secs_f64(),
        pair.iterations,
        pair.value,
        pair.residual
    );
    drop(chol);
    drop(bff);
    let leaders: Vec<f64> = f
        .leaders()
        .iter()
        .flat_map(|&a| [g.positions[2 * a], g.positions[2 * a + 1]])
        .collect();
    let t = Instant::now();
    let (lambda, target) = lambda_min_and_target(&f, &leaders, DENSE_LIMIT).expect("analysis");
    let target = target.expect("target");
    let err = target
        .iter()
        .zip(f.followers().iter().flat_map(|&a| [2 * a, 2 * a + 1]))
        .map(|(x, k)| (x - g.positions[k]).abs())
        .fold(0.0, f64::max);
    println!(
        "target + lambda_min(B_ff) = {lambda:.6e}: {:.2} s (max |q* - nominal| = {err:.2e})",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let l = lambda_min_laplacian_ff_with(&f, DENSE_LIMIT).expect("lambda_min(L_ff)");
    println!(
        "lambda_min(L_ff) = {l:.6e}: {:.2} s",
        t.elapsed().as_secs_f64()
    );
}
