//! The closed loop as one autonomous ODE: leader system, distributed observer, adaptive
//! controller and Euler-Lagrange dynamics of every follower.
//!
//! State layout (one flat vector): `eta (w) | delta (d) | q_f (n_f d) | qd_f (n_f d) |
//! eta_hat_f (n_f w) | theta_hat_f (sum r_i)`, where `delta(t) = q_l(t) - q_l(0)` is the
//! common displacement of the leaders (they share one velocity `v_c = F eta`).

use crate::error::Result;
use crate::integrate::OdeSystem;
use crate::laplacian::project;
use crate::models::{ElModel, Model};
use crate::scenario::{InitialVelocity, Scenario};

/// Offsets of the parts of the state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Leader-system state dimension `w`.
    pub w: usize,
    /// Space dimension `d`.
    pub d: usize,
    /// Number of followers.
    pub nf: usize,
    /// Start of `eta`.
    pub eta: usize,
    /// Start of `delta`.
    pub delta: usize,
    /// Start of `q_f`.
    pub q: usize,
    /// Start of `qd_f`.
    pub qd: usize,
    /// Start of `eta_hat_f`.
    pub eta_hat: usize,
    /// Start of `theta_hat_f`.
    pub theta_hat: usize,
    /// Total length.
    pub len: usize,
}

/// Per-follower outputs of one evaluation that are not state derivatives.
#[derive(Debug, Clone, Default)]
pub struct Diagnostics {
    /// `zeta_f`, row-major `n_f x d`.
    pub zeta: Vec<f64>,
    /// `s_f`, row-major `n_f x d`.
    pub s: Vec<f64>,
    /// `tau_f`, row-major `n_f x d`.
    pub tau: Vec<f64>,
}

/// The compiled closed loop: everything the right-hand side needs, in flat arrays, plus the
/// scratch space it writes into (allocated once).
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    layout: Layout,
    nl: usize,
    /// `S`, row-major `w x w`.
    s: Vec<f64>,
    /// `F`, row-major `d x w`.
    f: Vec<f64>,
    /// `mu P F^T`, row-major `w x d`.
    observer_injection: Vec<f64>,
    /// Leaders' initial positions, row-major `n_l x d`.
    leader_pos0: Vec<f64>,
    /// CSR neighbour lists of the followers over the internal numbering
    /// (followers `0..n_f`, then leaders `n_f..n`).
    nbr_ptr: Vec<usize>,
    nbr_idx: Vec<usize>,
    /// The bearing `g*_ij` of every neighbour entry (`d` values each).
    nbr_bearing: Vec<f64>,
    models: Vec<Model>,
    /// `Lambda_s` of every follower, row-major `d x d` each.
    k_s: Vec<f64>,
    /// `Lambda_theta` of every follower, row-major `r_i x r_i`, at `k_theta_ptr[i]`.
    k_theta: Vec<f64>,
    k_theta_ptr: Vec<usize>,
    /// Start of follower `i`'s parameters within `theta_hat_f`.
    theta_ptr: Vec<usize>,
    scratch: Scratch,
}

#[derive(Debug, Clone)]
struct Scratch {
    /// Positions, velocities and `v_hat` of every agent in the internal numbering.
    pos: Vec<f64>,
    vel: Vec<f64>,
    vhat: Vec<f64>,
    /// Per-follower temporaries (sized for the largest model).
    y: Vec<f64>,
    tmp: Vec<f64>,
    diag: Diagnostics,
}

impl ClosedLoop {
    /// Compiles a scenario; `p` is the Riccati solution (row-major `w x w`).
    pub fn new(sc: &Scenario, p: &[f64]) -> Self {
        let fm = &sc.formation;
        let (d, w, nf, nl) = (fm.dim(), sc.leader.w(), fm.n_followers(), fm.n_leaders());
        let r_total: usize = sc.models.iter().map(|m| m.n_params()).sum();
        let eta = 0;
        let delta = w;
        let q = delta + d;
        let qd = q + nf * d;
        let eta_hat = qd + nf * d;
        let theta_hat = eta_hat + nf * w;
        let layout = Layout {
            w,
            d,
            nf,
            eta,
            delta,
            q,
            qd,
            eta_hat,
            theta_hat,
            len: theta_hat + r_total,
        };
        let s: Vec<f64> = (0..w * w).map(|k| sc.leader.s()[(k / w, k % w)]).collect();
        let f: Vec<f64> = (0..d * w).map(|k| sc.leader.f()[(k / w, k % w)]).collect();
        let mu = sc.controller.observer_gain();
        // L = P F^T (w x d), scaled by mu once here rather than every evaluation.
        let mut observer_injection = vec![0.0; w * d];
        for a in 0..w {
            for b in 0..d {
                observer_injection[a * d + b] =
                    mu * (0..w).map(|c| p[a * w + c] * f[b * w + c]).sum::<f64>();
            }
        }
        let internal = |agent: usize| match fm.follower_slot(agent) {
            Some(k) => k,
            None => nf + fm.leader_slot(agent).expect("agent is a leader"),
        };
        let adjacency = fm.adjacency();
        let mut nbr_ptr = vec![0];
        let mut nbr_idx = Vec::new();
        let mut nbr_bearing = Vec::new();
        for &agent in fm.followers() {
            for &(j, k) in &adjacency[agent] {
                nbr_idx.push(internal(j));
                // P(g) = P(-g): the orientation of the stored bearing does not matter.
                nbr_bearing.extend_from_slice(fm.bearing(k));
            }
            nbr_ptr.push(nbr_idx.len());
        }
        let mut k_s = Vec::with_capacity(nf * d * d);
        let mut k_theta = Vec::new();
        let mut k_theta_ptr = Vec::with_capacity(nf + 1);
        let mut theta_ptr = Vec::with_capacity(nf + 1);
        let mut off = 0;
        for i in 0..nf {
            let ks = &sc.controller.k_s()[i];
            k_s.extend((0..d * d).map(|k| ks[(k / d, k % d)]));
            let kt = &sc.controller.k_theta()[i];
            let r = kt.nrows();
            k_theta_ptr.push(k_theta.len());
            k_theta.extend((0..r * r).map(|k| kt[(k / r, k % r)]));
            theta_ptr.push(off);
            off += sc.models[i].n_params();
        }
        k_theta_ptr.push(k_theta.len());
        theta_ptr.push(off);
        let r_max = sc.models.iter().map(|m| m.n_params()).max().unwrap_or(1);
        let n = nf + nl;
        ClosedLoop {
            layout,
            nl,
            s,
            f,
            observer_injection,
            leader_pos0: sc.initial.leader_positions.clone(),
            nbr_ptr,
            nbr_idx,
            nbr_bearing,
            models: sc.models.clone(),
            k_s,
            k_theta,
            k_theta_ptr,
            theta_ptr,
            scratch: Scratch {
                pos: vec![0.0; n * d],
                vel: vec![0.0; n * d],
                vhat: vec![0.0; n * d],
                y: vec![0.0; d * r_max],
                tmp: vec![0.0; (6 * d).max(w + r_max)],
                diag: Diagnostics {
                    zeta: vec![0.0; nf * d],
                    s: vec![0.0; nf * d],
                    tau: vec![0.0; nf * d],
                },
            },
        }
    }

    /// The state layout.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The follower models.
    pub fn models(&self) -> &[Model] {
        &self.models
    }

    /// Start of follower `i`'s parameters within `theta_hat_f` (and `theta_ptr[n_f]` the total).
    pub fn theta_ptr(&self) -> &[usize] {
        &self.theta_ptr
    }

    /// `Lambda_theta` of follower `i`, row-major.
    pub fn k_theta(&self, i: usize) -> &[f64] {
        &self.k_theta[self.k_theta_ptr[i]..self.k_theta_ptr[i + 1]]
    }

    /// Leaders' positions at state `y`, row-major `n_l x d`.
    pub fn leader_positions(&self, y: &[f64], out: &mut [f64]) {
        let d = self.layout.d;
        let delta = &y[self.layout.delta..self.layout.delta + d];
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.leader_pos0[k] + delta[k % d];
        }
    }

    /// The initial state vector of a scenario.
    pub fn initial_state(&mut self, sc: &Scenario) -> Result<Vec<f64>> {
        let l = self.layout;
        let mut y = vec![0.0; l.len];
        y[l.eta..l.eta + l.w].copy_from_slice(sc.leader.eta0().as_slice());
        y[l.q..l.q + l.nf * l.d].copy_from_slice(&sc.initial.follower_positions);
        y[l.eta_hat..l.eta_hat + l.nf * l.w].copy_from_slice(&sc.eta_hat0());
        let th: Vec<f64> = sc.theta_hat0().concat();
        y[l.theta_hat..].copy_from_slice(&th);
        match &sc.initial.velocity {
            InitialVelocity::Velocities(v) => y[l.qd..l.qd + l.nf * l.d].copy_from_slice(v),
            InitialVelocity::Sliding(s0) => {
                // zeta(0) does not depend on qd, so one evaluation with qd = 0 gives it.
                self.diagnostics(&y);
                for k in 0..l.nf * l.d {
                    y[l.qd + k] = s0[k] + self.scratch.diag.zeta[k];
                }
            }
        }
        Ok(y)
    }

    /// Evaluates `zeta`, `s` and `tau` of every follower at state `y`.
    pub fn diagnostics(&mut self, y: &[f64]) -> &Diagnostics {
        let mut dy = vec![0.0; self.layout.len];
        self.evaluate(y, &mut dy, true);
        &self.scratch.diag
    }

    /// Fills the per-agent arrays of the internal numbering for one evaluation.
    fn prepare(&mut self, y: &[f64]) {
        let l = self.layout;
        let (d, w, nf) = (l.d, l.w, l.nf);
        let eta = &y[l.eta..l.eta + w];
        let sc = &mut self.scratch;
        let mut vc = [0.0; 16];
        let vc = if d <= 16 {
            &mut vc[..d]
        } else {
            unreachable_dim()
        };
        matvec(&self.f, eta, vc);
        sc.pos[..nf * d].copy_from_slice(&y[l.q..l.q + nf * d]);
        sc.vel[..nf * d].copy_from_slice(&y[l.qd..l.qd + nf * d]);
        for i in 0..nf {
            let eh = &y[l.eta_hat + i * w..l.eta_hat + (i + 1) * w];
            matvec(&self.f, eh, &mut sc.vhat[i * d..(i + 1) * d]);
        }
        let delta = &y[l.delta..l.delta + d];
        for k in 0..self.nl {
            for p in 0..d {
                let at = (nf + k) * d + p;
                sc.pos[at] = self.leader_pos0[k * d + p] + delta[p];
                sc.vel[at] = vc[p];
                sc.vhat[at] = vc[p];
            }
        }
    }

    fn evaluate(&mut self, y: &[f64], dy: &mut [f64], keep: bool) {
        let l = self.layout;
        let (d, w, nf) = (l.d, l.w, l.nf);
        self.prepare(y);
        // Leader system and leaders' common displacement.
        let (eta, rest) = dy.split_at_mut(l.delta);
        matvec(&self.s, &y[l.eta..l.eta + w], eta);
        matvec(&self.f, &y[l.eta..l.eta + w], &mut rest[..d]);
        dy[l.q..l.q + nf * d].copy_from_slice(&y[l.qd..l.qd + nf * d]);
        let sc = &mut self.scratch;
        for i in 0..nf {
            let qi = &sc.pos[i * d..(i + 1) * d];
            let qdi = &sc.vel[i * d..(i + 1) * d];
            let vhi = &sc.vhat[i * d..(i + 1) * d];
            // tmp: [sum (vhat_i - vhat_j) | sum P q_ij | sum P qd_ij | zeta | zeta_dot | s]
            let (acc, rest) = sc.tmp.split_at_mut(3 * d);
            acc.fill(0.0);
            let (zeta, rest) = rest.split_at_mut(d);
            let (zeta_dot, rest) = rest.split_at_mut(d);
            let s = &mut rest[..d];
            let mut diff = [0.0; 16];
            let mut proj = [0.0; 16];
            for e in self.nbr_ptr[i]..self.nbr_ptr[i + 1] {
                let j = self.nbr_idx[e];
                let g = &self.nbr_bearing[e * d..(e + 1) * d];
                for p in 0..d {
                    acc[p] += vhi[p] - sc.vhat[j * d + p];
                    diff[p] = qi[p] - sc.pos[j * d + p];
                }
                project(g, &diff[..d], &mut proj[..d]);
                for p in 0..d {
                    acc[d + p] += proj[p];
                    diff[p] = qdi[p] - sc.vel[j * d + p];
                }
                project(g, &diff[..d], &mut proj[..d]);
                for p in 0..d {
                    acc[2 * d + p] += proj[p];
                }
            }
            // Observer: eta_hat_dot_i = S eta_hat_i - mu L sum_j (vhat_i - vhat_j).
            let eh = &y[l.eta_hat + i * w..l.eta_hat + (i + 1) * w];
            let ehd = &mut dy[l.eta_hat + i * w..l.eta_hat + (i + 1) * w];
            for a in 0..w {
                let mut v = 0.0;
                for c in 0..w {
                    v += self.s[a * w + c] * eh[c];
                }
                for b in 0..d {
                    v -= self.observer_injection[a * d + b] * acc[b];
                }
                ehd[a] = v;
            }
            // zeta_i = F eta_hat_i - sum P q_ij, zeta_dot_i = F eta_hat_dot_i - sum P qd_ij.
            for p in 0..d {
                let mut fe = 0.0;
                for c in 0..w {
                    fe += self.f[p * w + c] * ehd[c];
                }
                zeta[p] = vhi[p] - acc[d + p];
                zeta_dot[p] = fe - acc[2 * d + p];
                s[p] = qdi[p] - zeta[p];
            }
            let model = &self.models[i];
            let r = model.n_params();
            let yreg = &mut sc.y[..d * r];
            model.regressor(qi, qdi, zeta, zeta_dot, yreg);
            let th = &y[l.theta_hat + self.theta_ptr[i]..l.theta_hat + self.theta_ptr[i + 1]];
            // tau = Y theta_hat - Lambda_s s
            let ks = &self.k_s[i * d * d..(i + 1) * d * d];
            let mut tau = [0.0; 16];
            for p in 0..d {
                let mut v = 0.0;
                for c in 0..r {
                    v += yreg[p * r + c] * th[c];
                }
                for c in 0..d {
                    v -= ks[p * d + c] * s[c];
                }
                tau[p] = v;
            }
            model.acceleration(
                qi,
                qdi,
                &tau[..d],
                &mut dy[l.qd + i * d..l.qd + (i + 1) * d],
            );
            // theta_hat_dot = -Lambda_theta Y^T s
            let kt = &self.k_theta[self.k_theta_ptr[i]..self.k_theta_ptr[i + 1]];
            let mut yts = [0.0; 64];
            let yts = if r <= 64 {
                &mut yts[..r]
            } else {
                unreachable_params()
            };
            for c in 0..r {
                let mut v = 0.0;
                for p in 0..d {
                    v += yreg[p * r + c] * s[p];
                }
                yts[c] = v;
            }
            let thd = &mut dy[l.theta_hat + self.theta_ptr[i]..l.theta_hat + self.theta_ptr[i + 1]];
            for a in 0..r {
                let mut v = 0.0;
                for c in 0..r {
                    v += kt[a * r + c] * yts[c];
                }
                thd[a] = -v;
            }
            if keep {
                sc.diag.zeta[i * d..(i + 1) * d].copy_from_slice(zeta);
                sc.diag.s[i * d..(i + 1) * d].copy_from_slice(s);
                sc.diag.tau[i * d..(i + 1) * d].copy_from_slice(&tau[..d]);
            }
        }
    }
}

impl OdeSystem for ClosedLoop {
    fn len(&self) -> usize {
        self.layout.len
    }
    fn rhs(&mut self, y: &[f64], dy: &mut [f64]) {
        self.evaluate(y, dy, false);
    }
}

/// Largest space dimension the fixed-size stack buffers of the right-hand side hold.
pub const MAX_DIM: usize = 16;
/// Largest number of parameters of one model the stack buffers hold.
pub const MAX_PARAMS: usize = 64;

fn unreachable_dim() -> ! {
    unreachable!("the scenario builder refuses d > MAX_DIM")
}
fn unreachable_params() -> ! {
    unreachable!("the scenario builder refuses r > MAX_PARAMS")
}

#[inline]
fn matvec(m: &[f64], x: &[f64], out: &mut [f64]) {
    let cols = x.len();
    for (r, o) in out.iter_mut().enumerate() {
        let mut v = 0.0;
        for c in 0..cols {
            v += m[r * cols + c] * x[c];
        }
        *o = v;
    }
}
