//! The target formation `q*_f = -B_ff^{-1} B_fl q_l`: the solve on each path, and the
//! Assumption 1 error that names the motion the bearings leave free.

use super::assumption1::{assumption1, describe_motion};
use super::strategy::{
    bff_multigrid, factor_fits, lanczos_for, SolverOptions, SolverReport, SINGULAR_RTOL,
};
use crate::error::{CoreError, Result};
use crate::paper::formation::Formation;
use crate::paper::laplacian::{
    bearing_laplacian_dense, bearing_laplacian_ff, bearing_target_rhs, Block,
};
use bearing_linalg::cholesky::{norm, FactorError, SparseCholesky};
use bearing_linalg::eigen::lambda_min_psd;
use bearing_linalg::Rng;
use nalgebra::DMatrix;

/// Explains a singular `B_ff` (dense): the least eigenpair.
pub(super) fn unconstrained_motion(f: &Formation, bff: &DMatrix<f64>) -> String {
    let eig = bff.clone().symmetric_eigen();
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("B_ff is not empty");
    let v: Vec<f64> = eig.eigenvectors.column(k).iter().copied().collect();
    describe_motion(f, eig.eigenvalues[k], &v)
}

/// Explains a singular `B_ff` (sparse): shift-invert Lanczos on `B_ff + sigma I`.
pub(super) fn unconstrained_motion_sparse(
    f: &Formation,
    bff: &bearing_linalg::sparse::CsrMatrix,
) -> String {
    match lambda_min_psd(bff, f.dim(), &lanczos_for(bff.nrows), "lambda_min(B_ff)") {
        Ok(pair) => describe_motion(f, pair.value, &pair.vector),
        Err(e) => format!(
            "B_ff is not positive definite (its sparse Cholesky factorisation met a \
             non-positive pivot), so the bearings do not fix the followers; the free motion \
             could not be named: {e}"
        ),
    }
}

/// Checks the shape and finiteness of a `n_l x d` row-major array of leader positions.
pub fn check_leader_positions(f: &Formation, leader_positions: &[f64]) -> Result<()> {
    let d = f.dim();
    if leader_positions.len() != f.n_leaders() * d {
        return Err(CoreError::invalid(
            "leader_positions",
            format!(
                "{} values; expected shape ({}, {d}) for the leaders {:?}",
                leader_positions.len(),
                f.n_leaders(),
                f.leaders()
            ),
        ));
    }
    if let Some(k) = leader_positions.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::invalid(
            format!("leader_positions[{}]", k / d),
            "position is not finite",
        ));
    }
    Ok(())
}

/// Sparse Cholesky of `B_ff`, or the Assumption 1 error naming the free motion.
pub(super) fn factor_bff(
    f: &Formation,
    bff: &bearing_linalg::sparse::CsrMatrix,
) -> Result<SparseCholesky> {
    match SparseCholesky::new(bff, f.dim()) {
        Ok(c) => Ok(c),
        Err(FactorError::NotPositiveDefinite) => {
            Err(assumption1(unconstrained_motion_sparse(f, bff)))
        }
        Err(FactorError::Other(m)) => {
            Err(CoreError::numerical("target (sparse Cholesky of B_ff)", m))
        }
    }
}

/// Solves the target equation with the factor of `B_ff` and refuses a nearly singular one.
///
/// A factorisation that succeeds may still belong to a matrix singular to rounding (a tiny
/// positive pivot); its solution is then dominated by the null direction. Two steps of
/// inverse iteration from a fixed vector give a Rayleigh quotient, an upper bound on
/// `lambda_min(B_ff)` that is already within a small factor of it; a quotient under
/// `1e-12 |B_ff|` means a singular `B_ff` and no unique target.
pub(super) fn solve_target(
    f: &Formation,
    bff: &bearing_linalg::sparse::CsrMatrix,
    chol: &SparseCholesky,
    rhs: &[f64],
    lambda_min: Option<f64>,
) -> Result<Vec<f64>> {
    if let Some(lambda) = lambda_min {
        // Known from Lanczos on the same factor: no need for the two-step estimate.
        if lambda.is_nan() || lambda <= SINGULAR_RTOL * chol.norm1() {
            return Err(assumption1(format!(
                "lambda_min(B_ff) = {lambda:.3e}: B_ff is singular or nearly so, so the \
                 bearings do not fix the followers"
            )));
        }
        return solve_accurately(bff, chol, rhs);
    }
    let mut rng = Rng::new(0x7a29);
    let z = rng.vec(chol.size(), 1.0);
    let mut v1 = z.clone();
    chol.solve_in_place(&mut v1);
    let mut v2 = v1.clone();
    chol.solve_in_place(&mut v2);
    // v2^T B v2 / |v2|^2 = v2.v1 / |v2|^2 since B v2 = v1.
    let v2n = norm(&v2);
    let rayleigh = v2.iter().zip(&v1).map(|(a, b)| a * b).sum::<f64>() / (v2n * v2n);
    if !(rayleigh.is_finite() && rayleigh > SINGULAR_RTOL * chol.norm1()) {
        let v: Vec<f64> = v2.iter().map(|x| x / v2n).collect();
        return Err(assumption1(describe_motion(f, rayleigh, &v)));
    }
    solve_accurately(bff, chol, rhs)
}

pub(super) fn solve_accurately(
    bff: &bearing_linalg::sparse::CsrMatrix,
    chol: &SparseCholesky,
    rhs: &[f64],
) -> Result<Vec<f64>> {
    chol.solve_checked(bff, rhs, "target").map_err(|e| {
        assumption1(format!(
            "the sparse solve for the target is inaccurate ({e}); B_ff is singular or \
             nearly so"
        ))
    })
}

/// Followers' target positions `q*_f = -B_ff^{-1} B_fl q_l`, in follower order, row-major,
/// on the path `opts` chooses ([`SolverOptions::for_target`] is the usual choice). On the
/// multigrid path `lambda_min(B_ff)` is computed too (by LOBPCG, as the check of
/// Assumption 1 that the factor gives for free).
pub fn target_followers(
    f: &Formation,
    leader_positions: &[f64],
    opts: &SolverOptions,
) -> Result<Vec<f64>> {
    check_leader_positions(f, leader_positions)?;
    let rhs = bearing_target_rhs(f, leader_positions);
    let size = rhs.len();
    if size <= opts.dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        let scale = bff.amax().max(f64::MIN_POSITIVE);
        let chol = (bff.clone() / scale).cholesky();
        match chol {
            Some(c) if c.l_dirty().diagonal().min() > SINGULAR_RTOL.sqrt() => {
                let x = c.solve(&DMatrix::from_column_slice(size, 1, &rhs)) / scale;
                Ok(x.as_slice().to_vec())
            }
            _ => Err(assumption1(unconstrained_motion(f, &bff))),
        }
    } else {
        let mut report = SolverReport::new();
        let bff = bearing_laplacian_ff(f);
        if factor_fits(&bff, f.dim(), opts.factor_budget_bytes, &mut report)? {
            let bff = bff.to_csr();
            let chol = factor_bff(f, &bff)?;
            solve_target(f, &bff, &chol, &rhs, None)
        } else {
            let (_, target) =
                bff_multigrid(f, bff, Some(&rhs), &opts.amg, &opts.lobpcg, &mut report)?;
            target.expect("a target was asked for")
        }
    }
}

/// Places leaders and followers' targets in the user's numbering, row-major `n x d`.
pub fn assemble(f: &Formation, leader_positions: &[f64], followers: &[f64]) -> Vec<f64> {
    let d = f.dim();
    let mut out = vec![0.0; f.n() * d];
    for (k, &a) in f.leaders().iter().enumerate() {
        out[a * d..(a + 1) * d].copy_from_slice(&leader_positions[k * d..(k + 1) * d]);
    }
    for (k, &a) in f.followers().iter().enumerate() {
        out[a * d..(a + 1) * d].copy_from_slice(&followers[k * d..(k + 1) * d]);
    }
    out
}

/// Target positions of all agents in the user's numbering, row-major `n x d`: leaders at the
/// given positions, followers at `q*_f` ([`target_followers`] with `opts`).
pub fn target(f: &Formation, leader_positions: &[f64], opts: &SolverOptions) -> Result<Vec<f64>> {
    let qf = target_followers(f, leader_positions, opts)?;
    Ok(assemble(f, leader_positions, &qf))
}
