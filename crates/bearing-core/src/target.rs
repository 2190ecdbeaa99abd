//! The target formation `q*_f = -B_ff^{-1} B_fl q_l` and the spectral quantities of
//! Assumption 1 and of the observer gain condition: dense for small formations, sparse
//! Cholesky and Lanczos (cholesky.rs, eigen.rs) above the dense limits.

use crate::cholesky::{norm, FactorError, SparseCholesky};
use crate::eigen::{basis_within, lambda_max, lambda_min_factored, lambda_min_psd, LanczosOptions};
use crate::error::{CoreError, Result};
use crate::formation::Formation;
use crate::laplacian::laplacian_sparse;
use crate::laplacian::{bearing_laplacian_dense, bearing_laplacian_sparse, laplacian_dense, Block};
use crate::testing::Rng;
use nalgebra::DMatrix;

/// Up to this size of `B_ff` or `L_ff` (rows) their eigenvalues come from the dense
/// symmetric eigen-solver; above it from Lanczos on the sparse matrix (at 2000 rows the dense
/// solver takes ~3 s, shift-invert Lanczos a few milliseconds).
pub const DENSE_LIMIT: usize = 600;
/// Up to this size the target is solved by dense Cholesky (where the null vector of a
/// singular `B_ff` is found by the dense eigen-solver); above it by sparse Cholesky.
pub const DENSE_SOLVE_LIMIT: usize = 800;
/// Memory the Lanczos basis may take (vectors of `n_f d` values): 256 MB keeps 16 vectors
/// at 10^6 planar followers.
pub const LANCZOS_BASIS_BYTES: usize = 256 << 20;

/// Relative threshold below which `lambda_min(B_ff) / |B_ff|` counts as singular.
const SINGULAR_RTOL: f64 = 1e-12;

fn lanczos_for(rows: usize) -> LanczosOptions {
    LanczosOptions {
        basis: basis_within(LANCZOS_BASIS_BYTES, rows),
        ..Default::default()
    }
}

/// Names a motion that `B_ff` does not see: the follower that moves most along `v`.
fn describe_motion(f: &Formation, lambda: f64, v: &[f64]) -> String {
    let d = f.dim();
    let (slot, _) = (0..f.n_followers())
        .map(|s| (s, (0..d).map(|p| v[s * d + p].powi(2)).sum::<f64>()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one follower");
    let scale = norm(&v[slot * d..(slot + 1) * d]).max(f64::MIN_POSITIVE);
    let dir: Vec<String> = (0..d)
        .map(|p| format!("{:.3}", v[slot * d + p] / scale))
        .collect();
    format!(
        "lambda_min(B_ff) = {lambda:.3e}: B_ff is singular, so the bearings do not fix the \
         followers; e.g. follower {} can move along ({}) without changing any bearing",
        f.followers()[slot],
        dir.join(", ")
    )
}

/// Explains a singular `B_ff` (dense): the least eigenpair.
fn unconstrained_motion(f: &Formation, bff: &DMatrix<f64>) -> String {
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
fn unconstrained_motion_sparse(f: &Formation, bff: &crate::sparse::CsrMatrix) -> String {
    match lambda_min_psd(bff, f.dim(), &lanczos_for(bff.nrows), "lambda_min(B_ff)") {
        Ok(pair) => describe_motion(f, pair.value, &pair.vector),
        Err(e) => format!(
            "B_ff is not positive definite (its sparse Cholesky factorisation met a \
             non-positive pivot), so the bearings do not fix the followers; the free motion \
             could not be named: {e}"
        ),
    }
}

fn assumption1(message: String) -> CoreError {
    CoreError::AssumptionViolated {
        assumption: "Assumption 1 (B_ff nonsingular)".into(),
        message,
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

/// `-B_fl q_l`, the right-hand side of the target equation.
fn target_rhs(f: &Formation, leader_positions: &[f64]) -> Vec<f64> {
    let bfl = bearing_laplacian_sparse(f, Block::Followers, Block::Leaders);
    let mut rhs = vec![0.0; bfl.nrows];
    bfl.mul_vec(leader_positions, &mut rhs);
    rhs.iter_mut().for_each(|x| *x = -*x);
    rhs
}

/// Sparse Cholesky of `B_ff`, or the Assumption 1 error naming the free motion.
fn factor_bff(f: &Formation, bff: &crate::sparse::CsrMatrix) -> Result<SparseCholesky> {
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
fn solve_target(
    f: &Formation,
    bff: &crate::sparse::CsrMatrix,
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

fn solve_accurately(
    bff: &crate::sparse::CsrMatrix,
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

/// Followers' target positions `q*_f = -B_ff^{-1} B_fl q_l`, in follower order, row-major.
pub fn target_followers(f: &Formation, leader_positions: &[f64]) -> Result<Vec<f64>> {
    target_followers_with(f, leader_positions, DENSE_SOLVE_LIMIT)
}

/// [`target_followers`] with the dense path used up to `dense_limit` rows of `B_ff`.
pub fn target_followers_with(
    f: &Formation,
    leader_positions: &[f64],
    dense_limit: usize,
) -> Result<Vec<f64>> {
    check_leader_positions(f, leader_positions)?;
    let rhs = target_rhs(f, leader_positions);
    let size = rhs.len();
    if size <= dense_limit {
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
        let bff = bearing_laplacian_sparse(f, Block::Followers, Block::Followers);
        let chol = factor_bff(f, &bff)?;
        solve_target(f, &bff, &chol, &rhs, None)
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
/// given positions, followers at `q*_f`.
pub fn target(f: &Formation, leader_positions: &[f64]) -> Result<Vec<f64>> {
    let qf = target_followers(f, leader_positions)?;
    Ok(assemble(f, leader_positions, &qf))
}

/// Least eigenvalue of `B_ff` (Assumption 1 holds iff it is positive).
pub fn lambda_min_bearing_ff(f: &Formation) -> Result<f64> {
    lambda_min_bearing_ff_with(f, DENSE_LIMIT)
}

/// [`lambda_min_bearing_ff`] with the dense path used up to `dense_limit` rows.
pub fn lambda_min_bearing_ff_with(f: &Formation, dense_limit: usize) -> Result<f64> {
    let rows = f.n_followers() * f.dim();
    if rows <= dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(bff.symmetric_eigenvalues().min());
    }
    let bff = bearing_laplacian_sparse(f, Block::Followers, Block::Followers);
    Ok(lambda_min_psd(&bff, f.dim(), &lanczos_for(rows), "lambda_min(B_ff)")?.value)
}

/// `lambda_min(B_ff)` and, when it is positive, the followers' target, from one sparse
/// factorisation above `dense_limit` rows (what the check and the certificate need). The
/// target is an error exactly when [`target_followers_with`] would give one.
pub fn lambda_min_and_target(
    f: &Formation,
    leader_positions: &[f64],
    dense_limit: usize,
) -> Result<(f64, Result<Vec<f64>>)> {
    check_leader_positions(f, leader_positions)?;
    let rows = f.n_followers() * f.dim();
    if rows <= dense_limit {
        let lambda = lambda_min_bearing_ff_with(f, dense_limit)?;
        return Ok((
            lambda,
            target_followers_with(f, leader_positions, dense_limit),
        ));
    }
    let bff = bearing_laplacian_sparse(f, Block::Followers, Block::Followers);
    let opts = lanczos_for(rows);
    match SparseCholesky::new(&bff, f.dim()) {
        Ok(chol) => {
            let pair = lambda_min_factored(&bff, &chol, &opts, "lambda_min(B_ff)")?;
            let rhs = target_rhs(f, leader_positions);
            let target = if pair.value > SINGULAR_RTOL * chol.norm1() {
                solve_target(f, &bff, &chol, &rhs, Some(pair.value))
            } else {
                Err(assumption1(describe_motion(f, pair.value, &pair.vector)))
            };
            Ok((pair.value, target))
        }
        Err(FactorError::NotPositiveDefinite) => {
            let pair = lambda_min_psd(&bff, f.dim(), &opts, "lambda_min(B_ff)")?;
            let err = assumption1(describe_motion(f, pair.value, &pair.vector));
            Ok((pair.value, Err(err)))
        }
        Err(FactorError::Other(m)) => Err(CoreError::numerical("lambda_min(B_ff)", m)),
    }
}

/// Least and largest eigenvalues of `L_ff` (positive definite iff every follower is connected
/// to a leader).
pub fn laplacian_ff_extremes(f: &Formation) -> Result<(f64, f64)> {
    laplacian_ff_extremes_with(f, DENSE_LIMIT)
}

/// [`laplacian_ff_extremes`] with the dense path used up to `dense_limit` rows.
pub fn laplacian_ff_extremes_with(f: &Formation, dense_limit: usize) -> Result<(f64, f64)> {
    let rows = f.n_followers();
    if rows <= dense_limit {
        let ev = laplacian_dense(f, Block::Followers, Block::Followers).symmetric_eigenvalues();
        return Ok((ev.min(), ev.max()));
    }
    let lff = laplacian_sparse(f, Block::Followers, Block::Followers);
    let opts = lanczos_for(rows);
    let lo = lambda_min_psd(&lff, 1, &opts, "lambda_min(L_ff)")?.value;
    let hi = lambda_max(&lff, &opts, "lambda_max(L_ff)")?.value;
    Ok((lo, hi))
}

/// `lambda_min(L_ff)` alone (the observer gain condition needs no more): dense up to
/// `dense_limit` rows, shift-invert Lanczos above.
pub fn lambda_min_laplacian_ff_with(f: &Formation, dense_limit: usize) -> Result<f64> {
    let rows = f.n_followers();
    if rows <= dense_limit {
        return Ok(laplacian_ff_extremes_with(f, dense_limit)?.0);
    }
    let lff = laplacian_sparse(f, Block::Followers, Block::Followers);
    Ok(lambda_min_psd(&lff, 1, &lanczos_for(rows), "lambda_min(L_ff)")?.value)
}

/// The level under which a computed `lambda_min(B_ff)` counts as zero: `1e-12` times
/// Gershgorin's bound `2 max_i deg_i >= |B_ff|` (each projection has norm 1). Eigenvalue
/// solvers are accurate to rounding relative to `|B_ff|`, which does not grow with the
/// number of agents, while `lambda_min(B_ff)` itself falls like `1/n` on a lattice (1.4e-7
/// at 10^6 agents): a threshold growing with the edge count would call it zero.
pub fn singular_threshold(f: &Formation) -> f64 {
    let mut degree = vec![0usize; f.n()];
    for &(i, j) in f.edges() {
        degree[i] += 1;
        degree[j] += 1;
    }
    1e-12 * 2.0 * degree.into_iter().max().unwrap_or(0) as f64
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_reproduces_the_nominal_configuration() {
        // A rigid square with a diagonal: given two leaders at their nominal positions the
        // unique target is the nominal configuration itself.
        let p = [0.0, 0.0, 2.0, 0.0, 2.0, 1.0, 0.0, 1.0];
        let e = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)];
        let f = Formation::from_positions(&p, 2, &e, &[0, 2]).unwrap();
        let t = target(&f, &[0.0, 0.0, 2.0, 1.0]).unwrap();
        for (a, b) in t.iter().zip(p) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        assert!(lambda_min_bearing_ff(&f).unwrap() > 0.0);
    }

    #[test]
    fn singular_bff_names_the_free_follower() {
        // Follower 2 only sees leader 0 along the x axis: it can slide along x.
        let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
        let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
        let err = target(&f, &[0.0, 0.0, 0.0, 1.0]).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("Assumption 1") && msg.contains("follower 2"),
            "{msg}"
        );
    }

    #[test]
    fn sparse_target_matches_dense_solve() {
        let g = crate::generators::lattice_2d(12, 9, 10.0).unwrap();
        let f = g.formation().unwrap();
        let lp: Vec<f64> = f
            .leaders()
            .iter()
            .flat_map(|&a| [g.positions[2 * a] + 0.3, g.positions[2 * a + 1] - 0.2])
            .collect();
        let dense = target_followers_with(&f, &lp, usize::MAX).unwrap();
        let sparse = target_followers_with(&f, &lp, 0).unwrap();
        for (a, b) in dense.iter().zip(&sparse) {
            assert!((a - b).abs() < 1e-10 * (1.0 + a.abs()), "{a} {b}");
        }
        let (lambda, t) = lambda_min_and_target(&f, &lp, 0).unwrap();
        let dense_lambda = lambda_min_bearing_ff_with(&f, usize::MAX).unwrap();
        assert!((lambda - dense_lambda).abs() < 1e-9 * dense_lambda);
        assert_eq!(t.unwrap(), sparse);
    }

    #[test]
    fn sparse_path_refuses_singular_bff_and_names_the_free_follower() {
        // As above, on the sparse path: follower 2 slides along x.
        let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
        let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
        for dense_limit in [0, usize::MAX] {
            let msg = target_followers_with(&f, &[0.0, 0.0, 0.0, 1.0], dense_limit)
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("Assumption 1") && msg.contains("follower 2"),
                "{msg}"
            );
            assert!(
                msg.contains("(1.000, 0.000)") || msg.contains("(-1.000, 0.000)"),
                "{msg}"
            );
        }
        let (lambda, t) = lambda_min_and_target(&f, &[0.0, 0.0, 0.0, 1.0], 0).unwrap();
        assert!(lambda.abs() < 1e-9 && t.is_err());
    }

    #[test]
    fn sparse_path_refuses_a_lattice_with_one_leader() {
        // One leader: B_ff misses the scaling about it (a whole-formation motion), singular
        // to rounding at a size where the dense null-vector search is not used.
        let g = crate::generators::lattice_2d(15, 15, 1.0).unwrap();
        let f0 = g.formation().unwrap();
        let f = Formation::new(f0.n(), 2, f0.edges(), f0.bearings(), &[0]).unwrap();
        let err = target_followers_with(&f, &[0.0, 0.0], 0).unwrap_err();
        assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
        assert!(lambda_min_bearing_ff_with(&f, 0).unwrap().abs() < 1e-9);
    }

    #[test]
    fn singular_threshold_follows_the_degree_not_the_size() {
        // Interior agents of the braced lattice have six neighbours at every size, so the
        // threshold is 1e-12 * 2 * 6 for 4 x 4 and 300 x 300 alike.
        for side in [4, 300] {
            let f = crate::generators::lattice_2d(side, side, 1.0)
                .unwrap()
                .formation()
                .unwrap();
            assert!((singular_threshold(&f) - 1.2e-11).abs() < 1e-25);
        }
    }

    #[test]
    fn gershgorin_bounds_lambda_max_of_lff() {
        let g = crate::generators::lattice_2d(9, 7, 1.0).unwrap();
        let f = g.formation().unwrap();
        let (_, hi) = laplacian_ff_extremes_with(&f, usize::MAX).unwrap();
        let (_, hi_sparse) = laplacian_ff_extremes_with(&f, 0).unwrap();
        assert!((hi - hi_sparse).abs() < 1e-8 * hi);
        assert!(laplacian_ff_upper_bound(&f) >= hi);
    }
}
