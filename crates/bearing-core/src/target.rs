//! The target formation `q*_f = -B_ff^{-1} B_fl q_l` and the spectral quantities of
//! Assumption 1 and of the observer gain condition.

use crate::error::{CoreError, Result};
use crate::formation::Formation;
use crate::laplacian::{bearing_laplacian_dense, bearing_laplacian_sparse, laplacian_dense, Block};
use crate::sparse::CsrMatrix;
use nalgebra::DMatrix;

/// Up to this size of `B_ff` (rows) the dense path is used: Cholesky for the target and a
/// symmetric eigen-solver for `lambda_min`. Larger formations use sparse iterative methods.
pub const DENSE_LIMIT: usize = 3000;
/// Up to this size the target is solved by dense Cholesky; above it by block-Jacobi CG
/// (dense factorisation without BLAS costs ~0.7 s at 2000 rows).
pub const DENSE_SOLVE_LIMIT: usize = 800;

/// Relative threshold below which `lambda_min(B_ff) / lambda_max(B_ff)` counts as singular.
const SINGULAR_RTOL: f64 = 1e-12;

/// Explains a singular `B_ff`: the follower that moves most along the null vector.
fn unconstrained_motion(f: &Formation, bff: &DMatrix<f64>) -> String {
    let eig = bff.clone().symmetric_eigen();
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("B_ff is not empty");
    let v = eig.eigenvectors.column(k);
    let d = f.dim();
    let (slot, _) = (0..f.n_followers())
        .map(|s| (s, (0..d).map(|p| v[s * d + p].powi(2)).sum::<f64>()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one follower");
    let dir: Vec<String> = (0..d).map(|p| format!("{:.3}", v[slot * d + p])).collect();
    format!(
        "lambda_min(B_ff) = {:.3e}: B_ff is singular, so the bearings do not fix the \
         followers; e.g. follower {} can move along ({}) without changing any bearing",
        eig.eigenvalues[k],
        f.followers()[slot],
        dir.join(", ")
    )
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

/// Followers' target positions `q*_f = -B_ff^{-1} B_fl q_l`, in follower order, row-major.
pub fn target_followers(f: &Formation, leader_positions: &[f64]) -> Result<Vec<f64>> {
    check_leader_positions(f, leader_positions)?;
    let bfl = bearing_laplacian_sparse(f, Block::Followers, Block::Leaders);
    let mut rhs = vec![0.0; bfl.nrows];
    bfl.mul_vec(leader_positions, &mut rhs);
    rhs.iter_mut().for_each(|x| *x = -*x);
    let size = rhs.len();
    if size <= DENSE_SOLVE_LIMIT {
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
        block_jacobi_cg(&bff, f.dim(), &rhs, 1e-14, 20 * size.max(1000)).map_err(|e| match e {
            CoreError::Numerical { message, .. } => assumption1(format!(
                "the sparse solve for the target did not converge ({message}); B_ff is \
                     singular or nearly so"
            )),
            other => other,
        })
    }
}

/// Target positions of all agents in the user's numbering, row-major `n x d`: leaders at the
/// given positions, followers at `q*_f`.
pub fn target(f: &Formation, leader_positions: &[f64]) -> Result<Vec<f64>> {
    let qf = target_followers(f, leader_positions)?;
    let d = f.dim();
    let mut out = vec![0.0; f.n() * d];
    for (k, &a) in f.leaders().iter().enumerate() {
        out[a * d..(a + 1) * d].copy_from_slice(&leader_positions[k * d..(k + 1) * d]);
    }
    for (k, &a) in f.followers().iter().enumerate() {
        out[a * d..(a + 1) * d].copy_from_slice(&qf[k * d..(k + 1) * d]);
    }
    Ok(out)
}

/// Least eigenvalue of `B_ff` (Assumption 1 holds iff it is positive).
pub fn lambda_min_bearing_ff(f: &Formation) -> Result<f64> {
    let rows = f.n_followers() * f.dim();
    if rows > DENSE_LIMIT {
        return Err(CoreError::invalid(
            "formation",
            format!(
                "lambda_min(B_ff) of size {rows} exceeds the dense limit {DENSE_LIMIT}; the \
                 sparse eigen-solver is not available yet"
            ),
        ));
    }
    let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
    Ok(bff.symmetric_eigenvalues().min())
}

/// Least and largest eigenvalues of `L_ff` (positive definite iff every follower is connected
/// to a leader).
pub fn laplacian_ff_extremes(f: &Formation) -> Result<(f64, f64)> {
    let rows = f.n_followers();
    if rows > DENSE_LIMIT {
        return Err(CoreError::invalid(
            "formation",
            format!(
                "lambda_min(L_ff) of size {rows} exceeds the dense limit {DENSE_LIMIT}; the \
                 sparse eigen-solver is not available yet"
            ),
        ));
    }
    let ev = laplacian_dense(f, Block::Followers, Block::Followers).symmetric_eigenvalues();
    Ok((ev.min(), ev.max()))
}

/// Conjugate gradients preconditioned by the inverses of the `d x d` diagonal blocks.
/// Stops at `|r| <= rtol |b|` or after `max_iter` iterations (then a Numerical error).
pub fn block_jacobi_cg(
    a: &CsrMatrix,
    d: usize,
    b: &[f64],
    rtol: f64,
    max_iter: usize,
) -> Result<Vec<f64>> {
    let n = b.len();
    let nb = n / d;
    let mut inv_blocks = Vec::with_capacity(nb * d * d);
    for blk in 0..nb {
        let mut m = DMatrix::zeros(d, d);
        for p in 0..d {
            let r = blk * d + p;
            for k in a.indptr[r]..a.indptr[r + 1] {
                let c = a.indices[k];
                if c >= blk * d && c < (blk + 1) * d {
                    m[(p, c - blk * d)] = a.values[k];
                }
            }
        }
        let inv = m.clone().try_inverse().ok_or_else(|| {
            CoreError::numerical(
                "block_jacobi_cg",
                format!("diagonal block {blk} is singular"),
            )
        })?;
        inv_blocks.extend(inv.transpose().iter().copied());
    }
    let precond = |r: &[f64], z: &mut [f64]| {
        for blk in 0..nb {
            let m = &inv_blocks[blk * d * d..(blk + 1) * d * d];
            for p in 0..d {
                z[blk * d + p] = (0..d).map(|q| m[p * d + q] * r[blk * d + q]).sum();
            }
        }
    };
    let bnorm = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut x = vec![0.0; n];
    if bnorm == 0.0 {
        return Ok(x);
    }
    let mut r = b.to_vec();
    let mut z = vec![0.0; n];
    precond(&r, &mut z);
    let mut p = z.clone();
    let mut ap = vec![0.0; n];
    let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
    for _ in 0..max_iter {
        a.mul_vec(&p, &mut ap);
        let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
        if pap <= 0.0 {
            return Err(CoreError::numerical(
                "block_jacobi_cg",
                "the matrix is not positive definite",
            ));
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rnorm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        if rnorm <= rtol * bnorm {
            return Ok(x);
        }
        precond(&r, &mut z);
        let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    Err(CoreError::numerical(
        "block_jacobi_cg",
        format!("no convergence to {rtol:e} within {max_iter} iterations"),
    ))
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
    fn cg_matches_dense_solve() {
        let p: Vec<f64> = (0..12)
            .flat_map(|k| {
                let a = k as f64 * 0.7;
                [a.cos() * (1.0 + 0.1 * k as f64), a.sin()]
            })
            .collect();
        let mut e = Vec::new();
        for i in 0..12 {
            e.push((i, (i + 1) % 12));
            e.push((i, (i + 3) % 12));
        }
        let f = Formation::from_positions(&p, 2, &e, &[0, 5]).unwrap();
        let lp = [p[0], p[1], p[10], p[11]];
        let dense = target_followers(&f, &lp).unwrap();
        let bff = bearing_laplacian_sparse(&f, Block::Followers, Block::Followers);
        let bfl = bearing_laplacian_sparse(&f, Block::Followers, Block::Leaders);
        let mut rhs = vec![0.0; bfl.nrows];
        bfl.mul_vec(&lp, &mut rhs);
        rhs.iter_mut().for_each(|x| *x = -*x);
        let cg = block_jacobi_cg(&bff, 2, &rhs, 1e-14, 10_000).unwrap();
        for (a, b) in dense.iter().zip(&cg) {
            assert!((a - b).abs() < 1e-10 * (1.0 + a.abs()));
        }
    }
}
