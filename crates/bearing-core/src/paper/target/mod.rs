//! The target formation `q*_f = -B_ff^{-1} B_fl q_l` and the spectral quantities of
//! Assumption 1 and of the observer gain condition: dense for small formations; above the
//! dense limits sparse Cholesky and Lanczos (cholesky.rs, eigen.rs) while the predicted
//! Cholesky factor fits [`FACTOR_BUDGET_BYTES`], smoothed-aggregation multigrid with
//! conjugate gradients and LOBPCG (amg/) beyond.
//!
//! Rooms: `solve` (the target), `spectra` (Assumption 1 and the observer gain's
//! eigenvalues, their proven bounds), `cells` (a bound on `lambda_min(L_ff)` from small
//! eigenproblems, at any size), `strategy` (which path runs, chosen by one
//! [`SolverOptions`] value, and the [`SolverReport`] of what ran) and `assumption1` (the
//! singular threshold and the error naming a free motion).

mod assumption1;
mod cells;
mod solve;
mod spectra;
mod strategy;

pub use assumption1::singular_threshold;
pub use cells::{laplacian_ff_cell_bound, CellBound, MAX_CELL_FOLLOWERS};
pub use solve::{assemble, check_leader_positions, target, target_followers};
pub use spectra::{
    bearing_ff_lower_bound, lambda_min_and_target, lambda_min_bearing_ff, lambda_min_laplacian_ff,
    laplacian_ff_extremes, laplacian_ff_lower_bound, laplacian_ff_upper_bound, LAMBDA_MAX_TOL,
};
pub use strategy::{
    SolverOptions, SolverPath, SolverReport, DENSE_LIMIT, DENSE_SOLVE_LIMIT, FACTOR_BUDGET_BYTES,
    LANCZOS_BASIS_BYTES,
};

#[cfg(test)]
mod tests;
