//! The Lyapunov functions of the paper: `V1` (sliding variable and parameter error) and `V2`
//! (observer error), evaluated along trajectories.

use crate::error::Result;
use crate::limits::MAX_LEADER_STATE;
use crate::paper::laplacian::{laplacian_dense, Block};
use crate::paper::models::{ElModel, FollowerModels};
use crate::paper::scenario::Scenario;
use bearing_linalg::lyapunov::{is_hurwitz, solve_continuous_lyapunov};
use nalgebra::DMatrix;

/// Above this many followers `V2` is not evaluated (NaN): it needs the eigenvectors of
/// `L_ff` (`n_f^2` memory) and `n_f^2 w` work per sample; without them `P_f = P(L_ff)` is a
/// rational function of `L_ff` needing up to `w^2` complex sparse solves per sample. The
/// certificate bounds `V2(0)` instead (observer_bounds.rs).
pub const V2_FOLLOWER_LIMIT: usize = 2000;

/// `V1 = sum_i s_i^T M_i(q_i) s_i + theta_tilde_i^T Lambda_theta_i^{-1} theta_tilde_i`.
///
/// Holds only the inverted gains; the models (and their true parameters) are the
/// scenario's, passed to [`V1::evaluate`], so that a large formation's models are not
/// copied.
#[derive(Debug, Clone)]
pub struct V1 {
    k_theta_inv: Vec<DMatrix<f64>>,
    mass: Vec<f64>,
}

impl V1 {
    /// Prepares `V1` for a scenario.
    pub fn new(sc: &Scenario) -> Self {
        // The inverses come from the factors the gains' check accepted.
        let k_theta_inv = sc.controller.k_theta_inverse().to_vec();
        let d = sc.formation.dim();
        V1 {
            k_theta_inv,
            mass: vec![0.0; d * d],
        }
    }

    /// `V1` of the followers with `models` (the scenario's) from their positions `q_f`,
    /// sliding variables `s_f` (row-major `n_f x d`) and the concatenated parameter
    /// estimates.
    pub fn evaluate(
        &mut self,
        models: &FollowerModels,
        q: &[f64],
        s: &[f64],
        theta_hat: &[f64],
    ) -> f64 {
        let d = self.mass.len().isqrt();
        let mut total = 0.0;
        let mut off = 0;
        for (i, m) in models.iter().enumerate() {
            let theta = m.theta();
            m.inertia(&q[i * d..(i + 1) * d], &mut self.mass);
            let si = &s[i * d..(i + 1) * d];
            for a in 0..d {
                for b in 0..d {
                    total += si[a] * self.mass[a * d + b] * si[b];
                }
            }
            let r = m.n_params();
            let kinv = &self.k_theta_inv[i.min(self.k_theta_inv.len() - 1)];
            for a in 0..r {
                let ta = theta_hat[off + a] - theta[a];
                for b in 0..r {
                    let tb = theta_hat[off + b] - theta[b];
                    total += ta * kinv[(a, b)] * tb;
                }
            }
            off += r;
        }
        total
    }
}

/// `V2 = eta_tilde_f^T P_f eta_tilde_f` with `S_f^T P_f + P_f S_f = -I`, computed in the
/// eigenbasis of `L_ff` where `S_f` is block diagonal with blocks
/// `A_k = S - mu lambda_k(L_ff) P F^T F`, so no `(w n_f)`-sized Lyapunov equation is solved.
#[derive(Debug, Clone)]
pub struct V2 {
    w: usize,
    /// Orthonormal eigenvectors of `L_ff` (columns).
    basis: DMatrix<f64>,
    /// `P_k` of every eigenvalue.
    blocks: Vec<DMatrix<f64>>,
}

impl V2 {
    /// Prepares `V2`, or `None` when it is not defined (`S_f` not Hurwitz) or too large.
    pub fn new(sc: &Scenario, p: &DMatrix<f64>) -> Result<Option<Self>> {
        let nf = sc.formation.n_followers();
        if nf > V2_FOLLOWER_LIMIT {
            return Ok(None);
        }
        let lff = laplacian_dense(&sc.formation, Block::Followers, Block::Followers);
        let eig = bearing_linalg::spectral::symmetric_eigen_bounded(
            "V2 (eigenbasis of L_ff)",
            lff,
            None,
        )?;
        let f = sc.leader.f();
        let lf = p * f.transpose() * f;
        let w = sc.leader.w();
        let mut blocks = Vec::with_capacity(nf);
        for &lambda in eig.eigenvalues.iter() {
            let a = sc.leader.s() - &lf * (sc.controller.observer_gain() * lambda);
            if !is_hurwitz(&a) {
                return Ok(None);
            }
            blocks.push(solve_continuous_lyapunov(&a, &DMatrix::identity(w, w))?);
        }
        Ok(Some(V2 {
            w,
            basis: eig.eigenvectors,
            blocks,
        }))
    }

    /// Least eigenvalue of `P_f` (the least over the blocks).
    pub fn lambda_min_pf(&self) -> Result<f64> {
        self.blocks.iter().try_fold(f64::INFINITY, |m, b| {
            Ok(m.min(
                bearing_linalg::spectral::symmetric_eigenvalues("lambda_min(P_f)", b.clone())?
                    .min(),
            ))
        })
    }

    /// `V2` from `eta_tilde_f`, row-major `n_f x w`.
    ///
    /// Takes `&self` so that the members of an ensemble share one basis.
    pub fn evaluate(&self, eta_tilde: &[f64]) -> f64 {
        let w = self.w;
        let nf = self.blocks.len();
        let mut total = 0.0;
        // the scenario bounds w by MAX_LEADER_STATE: the coordinates fit on the stack
        let mut xi = [0.0; MAX_LEADER_STATE];
        let xi = &mut xi[..w];
        for k in 0..nf {
            xi.fill(0.0);
            for i in 0..nf {
                let t = self.basis[(i, k)];
                for a in 0..w {
                    xi[a] += t * eta_tilde[i * w + a];
                }
            }
            let pk = &self.blocks[k];
            for a in 0..w {
                for b in 0..w {
                    total += xi[a] * pk[(a, b)] * xi[b];
                }
            }
        }
        total
    }
}
