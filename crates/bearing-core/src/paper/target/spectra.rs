//! The spectral quantities of Assumption 1 and of the observer gain condition:
//! `lambda_min(B_ff)`, the extremes of `L_ff`, their proven lower bounds and thresholds.

use super::assumption1::{assumption1, describe_motion};
use super::solve::{check_leader_positions, solve_target, target_followers};
use super::strategy::{
    bff_multigrid, factor_fits, lanczos_for, SolverOptions, SolverPath, SolverReport, SINGULAR_RTOL,
};
use crate::error::{CoreError, Result};
use crate::paper::formation::Formation;
use crate::paper::laplacian::{
    bearing_laplacian_dense, bearing_laplacian_ff, bearing_target_rhs, laplacian_dense,
    laplacian_ff, Block,
};
use bearing_linalg::amg::{lobpcg_smallest, Hierarchy};
use bearing_linalg::cholesky::{FactorError, SparseCholesky};
use bearing_linalg::eigen::{
    lambda_max, lambda_min_factored, lambda_min_psd, proven_lower_bound, proven_lower_bound_dense,
    LanczosOptions, LowerBound,
};
use bearing_linalg::sparse::CsrMatrix;
use std::time::Instant;

/// Relative Ritz residual at which `lambda_max(L_ff)` is accepted: the top of a large
/// lattice's spectrum is as clustered as its bottom (eigenvalues `1e-7` apart, relative, at
/// 600 x 600 agents) and, without a shift to invert near it, Lanczos resolves it to `1e-10`
/// only in thousands of products. The Ritz value is a Rayleigh quotient, so at or below
/// `lambda_max`, and within this of an eigenvalue; nothing in a verdict uses it (bounds on
/// `lambda_max(L_ff)` come from [`laplacian_ff_upper_bound`]).
pub const LAMBDA_MAX_TOL: f64 = 1e-8;

/// Least eigenvalue of `B_ff` (Assumption 1 holds iff it is positive), on the path `opts`
/// chooses (on the multigrid path the scaling candidate is the harmonic extension of a
/// pseudo-random leader vector, see [`bff_multigrid`]).
pub fn lambda_min_bearing_ff(f: &Formation, opts: &SolverOptions) -> Result<f64> {
    let rows = f.n_followers() * f.dim();
    if rows <= opts.dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(bff.symmetric_eigenvalues().min());
    }
    let mut report = SolverReport::new();
    let bff = bearing_laplacian_ff(f);
    if factor_fits(&bff, f.dim(), opts.factor_budget_bytes, &mut report)? {
        let bff = bff.to_csr();
        Ok(lambda_min_psd(&bff, f.dim(), &lanczos_for(rows), "lambda_min(B_ff)")?.value)
    } else {
        Ok(
            bff_multigrid(f, bff, None, &opts.amg, &opts.lobpcg, &mut report)?
                .0
                .value,
        )
    }
}

/// `lambda_min(B_ff)` and, when it is positive, the followers' target (what the check and the
/// certificate need), above `opts.dense_limit` rows from one sparse factorisation when its
/// predicted size fits the factor budget, from one multigrid hierarchy otherwise; and what
/// it did. The target is an error exactly when [`target_followers`] with the same `opts`
/// would give one.
pub fn lambda_min_and_target(
    f: &Formation,
    leader_positions: &[f64],
    opts: &SolverOptions,
) -> Result<(f64, Result<Vec<f64>>, SolverReport)> {
    check_leader_positions(f, leader_positions)?;
    let mut report = SolverReport::new();
    let rows = f.n_followers() * f.dim();
    if rows <= opts.dense_limit {
        let lambda = lambda_min_bearing_ff(f, opts)?;
        let target = target_followers(f, leader_positions, opts);
        return Ok((lambda, target, report));
    }
    let t = Instant::now();
    let bff = bearing_laplacian_ff(f);
    let rhs = bearing_target_rhs(f, leader_positions);
    report.phase("assembly of B_ff", t);
    if !factor_fits(&bff, f.dim(), opts.factor_budget_bytes, &mut report)? {
        let (pair, target) =
            bff_multigrid(f, bff, Some(&rhs), &opts.amg, &opts.lobpcg, &mut report)?;
        return Ok((pair.value, target.expect("a target was asked for"), report));
    }
    report.path = SolverPath::Factor;
    let bff = bff.to_csr();
    let lanczos = lanczos_for(rows);
    let t = Instant::now();
    let result = match SparseCholesky::new(&bff, f.dim()) {
        Ok(chol) => {
            report.phase("sparse Cholesky", t);
            let t = Instant::now();
            let pair = lambda_min_factored(&bff, &chol, &lanczos, "lambda_min(B_ff)")?;
            report.phase("Lanczos lambda_min(B_ff)", t);
            let t = Instant::now();
            let target = if pair.value > SINGULAR_RTOL * chol.norm1() {
                solve_target(f, &bff, &chol, &rhs, Some(pair.value))
            } else {
                Err(assumption1(describe_motion(f, pair.value, &pair.vector)))
            };
            report.phase("solve (target)", t);
            (pair.value, target)
        }
        Err(FactorError::NotPositiveDefinite) => {
            let pair = lambda_min_psd(&bff, f.dim(), &lanczos, "lambda_min(B_ff)")?;
            let err = assumption1(describe_motion(f, pair.value, &pair.vector));
            (pair.value, Err(err))
        }
        Err(FactorError::Other(m)) => return Err(CoreError::numerical("lambda_min(B_ff)", m)),
    };
    Ok((result.0, result.1, report))
}

/// Least and largest eigenvalues of `L_ff` (positive definite iff every follower is connected
/// to a leader), on the path `opts` chooses (`lambda_max` by plain Lanczos on every sparse
/// path: it needs no factor).
pub fn laplacian_ff_extremes(f: &Formation, opts: &SolverOptions) -> Result<(f64, f64)> {
    let rows = f.n_followers();
    if rows <= opts.dense_limit {
        let ev = laplacian_dense(f, Block::Followers, Block::Followers).symmetric_eigenvalues();
        return Ok((ev.min(), ev.max()));
    }
    let (lo, lff) = lff_lambda_min(f, opts, &mut SolverReport::new())?;
    let opts_max = LanczosOptions {
        tol: LAMBDA_MAX_TOL,
        ..lanczos_for(rows)
    };
    let hi = lambda_max(&lff, &opts_max, "lambda_max(L_ff)")?.value;
    Ok((lo, hi))
}

/// `lambda_min(L_ff)` above the dense limit (shift-invert Lanczos on the factor, or LOBPCG
/// with the multigrid on the constant candidate), and `L_ff`.
pub(super) fn lff_lambda_min(
    f: &Formation,
    opts: &SolverOptions,
    report: &mut SolverReport,
) -> Result<(f64, CsrMatrix)> {
    let rows = f.n_followers();
    let t = Instant::now();
    let lff = laplacian_ff(f);
    report.phase("assembly of L_ff", t);
    if factor_fits(&lff, 1, opts.factor_budget_bytes, report)? {
        report.path = SolverPath::Factor;
        let t = Instant::now();
        let lff = lff.to_csr();
        let lo = lambda_min_psd(&lff, 1, &lanczos_for(rows), "lambda_min(L_ff)")?.value;
        report.phase("Cholesky + Lanczos lambda_min(L_ff)", t);
        return Ok((lo, lff));
    }
    report.path = SolverPath::Multigrid;
    let t = Instant::now();
    let h = Hierarchy::new(lff, 1, &[vec![1.0; rows]], &opts.amg)?;
    report.phase("hierarchy (constants)", t);
    report.hierarchy(&h);
    let t = Instant::now();
    let pair = lobpcg_smallest(&h, &opts.lobpcg, "lambda_min(L_ff)")?;
    report.lobpcg_iterations = Some(pair.iterations);
    report.phase("LOBPCG lambda_min(L_ff)", t);
    Ok((pair.value, h.into_matrix().to_csr()))
}

/// `lambda_min(L_ff)` alone (the observer gain condition needs no more): dense up to
/// `opts.dense_limit` rows, shift-invert Lanczos or multigrid LOBPCG above; and what it did.
pub fn lambda_min_laplacian_ff(f: &Formation, opts: &SolverOptions) -> Result<(f64, SolverReport)> {
    let mut report = SolverReport::new();
    if f.n_followers() <= opts.dense_limit {
        return Ok((laplacian_ff_extremes(f, opts)?.0, report));
    }
    let (lo, _) = lff_lambda_min(f, opts, &mut report)?;
    Ok((lo, report))
}

/// `lambda_min(B_ff)` proven from below, given its `estimate` (see
/// [`bearing_linalg::eigen::proven_lower_bound`]): the Cholesky factorisation of
/// `B_ff - sigma I` on the dense path and on the sparse-factor path; on the multigrid path
/// (a factor beyond the budget) no factorisation is affordable and the bound is the 0 of
/// positive semidefiniteness ([`LowerBound::unproven`]).
pub fn bearing_ff_lower_bound(
    f: &Formation,
    estimate: f64,
    opts: &SolverOptions,
) -> Result<LowerBound> {
    let rows = f.n_followers() * f.dim();
    if rows <= opts.dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(proven_lower_bound_dense(&bff, estimate));
    }
    let bff = crate::paper::laplacian::try_bearing_laplacian_ff(f)?;
    if !factor_fits(
        &bff,
        f.dim(),
        opts.factor_budget_bytes,
        &mut SolverReport::new(),
    )? {
        return Ok(LowerBound::unproven(estimate));
    }
    Ok(proven_lower_bound(&bff.to_csr(), f.dim(), estimate)?)
}

/// `lambda_min(L_ff)` proven from below, given its `estimate`, as
/// [`bearing_ff_lower_bound`] does for `B_ff`.
pub fn laplacian_ff_lower_bound(
    f: &Formation,
    estimate: f64,
    opts: &SolverOptions,
) -> Result<LowerBound> {
    if f.n_followers() <= opts.dense_limit {
        let lff = laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(proven_lower_bound_dense(&lff, estimate));
    }
    let lff = crate::paper::laplacian::try_laplacian_ff(f)?;
    if !factor_fits(&lff, 1, opts.factor_budget_bytes, &mut SolverReport::new())? {
        return Ok(LowerBound::unproven(estimate));
    }
    Ok(proven_lower_bound(&lff.to_csr(), 1, estimate)?)
}

/// Gershgorin's bound on `lambda_max(L_ff)`: `max_i (deg_i + follower neighbours of i)`, a
/// guaranteed upper bound (Lanczos' estimate approaches the true value from below).
pub fn laplacian_ff_upper_bound(f: &Formation) -> f64 {
    let mut row = vec![0usize; f.n()];
    for &(i, j) in f.edges() {
        for (a, b) in [(i, j), (j, i)] {
            if f.follower_slot(a).is_some() {
                row[a] += if f.follower_slot(b).is_some() { 2 } else { 1 };
            }
        }
    }
    row.into_iter().max().unwrap_or(0) as f64
}
