//! The closed loop as one autonomous ODE: leader system, distributed observer, adaptive
//! controller and Euler-Lagrange dynamics of every follower.
//!
//! State layout (one flat vector): `eta (w) | delta (d) | q_f (n_f d) | qd_f (n_f d) |
//! eta_hat_f (n_f w) | theta_hat_f (sum r_i)`, where `delta(t) = q_l(t) - q_l(0)` is the
//! common displacement of the leaders (they share one velocity `v_c = F eta`).

use crate::error::Result;
use crate::integrate::OdeSystem;
use crate::models::{ElModel, Model};
use crate::scenario::{InitialVelocity, Scenario};
use rayon::prelude::*;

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
    /// `Some(r)` when every follower has `r` parameters.
    uniform_params: Option<usize>,
    /// `Lambda_s`, row-major `d x d`: one shared (`k_s_stride = 0`) or one per follower.
    k_s: Vec<f64>,
    k_s_stride: usize,
    /// `Lambda_theta`, row-major `r_i x r_i`; follower `i`'s starts at `k_theta_start[i]`
    /// (the same start for every follower when the gain is shared).
    k_theta: Vec<f64>,
    k_theta_start: Vec<usize>,
    /// Diagonals of the `Lambda_theta`, packed like `theta_hat`, when every one is diagonal.
    k_theta_diag: Option<Vec<f64>>,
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
    /// Fixed-stride parameter derivatives for the parallel path of heterogeneous models.
    theta_scratch: Vec<f64>,
    theta_stride: usize,
    diag: Diagnostics,
    /// Derivative buffer for [`ClosedLoop::diagnostics`].
    dy: Vec<f64>,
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
        // Shared gains are stored once (stride 0), per-follower ones back to back.
        let flat = |m: &nalgebra::DMatrix<f64>| {
            let r = m.nrows();
            (0..r * r).map(|k| m[(k / r, k % r)]).collect::<Vec<f64>>()
        };
        let k_s: Vec<f64> = sc.controller.k_s().iter().flat_map(flat).collect();
        let k_s_stride = if sc.controller.k_s().len() == 1 {
            0
        } else {
            d * d
        };
        let mut k_theta = Vec::new();
        let mut starts = Vec::with_capacity(sc.controller.k_theta().len());
        for kt in sc.controller.k_theta() {
            starts.push(k_theta.len());
            k_theta.extend(flat(kt));
        }
        let k_theta_start: Vec<usize> = (0..nf).map(|i| starts[i.min(starts.len() - 1)]).collect();
        let mut theta_ptr = Vec::with_capacity(nf + 1);
        let mut off = 0;
        for m in &sc.models {
            theta_ptr.push(off);
            off += m.n_params();
        }
        theta_ptr.push(off);
        let k_theta_diag = sc
            .controller
            .k_theta()
            .iter()
            .all(|k| {
                let mut off = k.clone();
                off.fill_diagonal(0.0);
                off.iter().all(|x| *x == 0.0)
            })
            .then(|| {
                (0..nf)
                    .flat_map(|i| {
                        sc.controller
                            .k_theta_of(i)
                            .diagonal()
                            .iter()
                            .copied()
                            .collect::<Vec<_>>()
                    })
                    .collect()
            });
        let r_max = sc.models.iter().map(|m| m.n_params()).max().unwrap_or(1);
        let uniform_params = sc
            .models
            .iter()
            .all(|m| m.n_params() == r_max)
            .then_some(r_max);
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
            uniform_params,
            k_s,
            k_s_stride,
            k_theta,
            k_theta_start,
            k_theta_diag,
            theta_ptr,
            scratch: Scratch {
                pos: vec![0.0; n * d],
                vel: vec![0.0; n * d],
                vhat: vec![0.0; n * d],
                theta_scratch: if uniform_params.is_none() {
                    vec![0.0; nf * r_max]
                } else {
                    Vec::new()
                },
                theta_stride: r_max,
                dy: vec![0.0; layout.len],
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
        let r = self.theta_ptr[i + 1] - self.theta_ptr[i];
        &self.k_theta[self.k_theta_start[i]..self.k_theta_start[i] + r * r]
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
        let mut dy = std::mem::take(&mut self.scratch.dy);
        self.evaluate(y, &mut dy, true);
        self.scratch.dy = dy;
        &self.scratch.diag
    }

    /// Fills the per-agent arrays of the internal numbering for one evaluation.
    fn prepare(&mut self, y: &[f64]) {
        let l = self.layout;
        let (d, w, nf) = (l.d, l.w, l.nf);
        let eta = &y[l.eta..l.eta + w];
        let sc = &mut self.scratch;
        let mut vc = [0.0; MAX_DIM];
        matvec(&self.f, eta, &mut vc[..d]);
        sc.pos[..nf * d].copy_from_slice(&y[l.q..l.q + nf * d]);
        sc.vel[..nf * d].copy_from_slice(&y[l.qd..l.qd + nf * d]);
        let eta_hat = &y[l.eta_hat..l.eta_hat + nf * w];
        for (eh, vh) in eta_hat.chunks_exact(w).zip(sc.vhat.chunks_exact_mut(d)) {
            matvec(&self.f, eh, vh);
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
        match self.layout.d {
            2 => self.evaluate_with(Fixed::<2>, y, dy, keep),
            3 => self.evaluate_with(Fixed::<3>, y, dy, keep),
            d => self.evaluate_with(Runtime(d), y, dy, keep),
        }
    }

    /// One evaluation of the right-hand side; `D` makes the dimension a compile-time
    /// constant for the common planar and spatial cases so the small loops unroll.
    fn evaluate_with<D: Dim>(&mut self, dim: D, y: &[f64], dy: &mut [f64], keep: bool) {
        let l = self.layout;
        let (d, w, nf) = (l.d, l.w, l.nf);
        self.prepare(y);
        // Leader system and leaders' common displacement.
        let (eta_dot, rest) = dy.split_at_mut(l.delta);
        matvec(&self.s, &y[l.eta..l.eta + w], eta_dot);
        matvec(&self.f, &y[l.eta..l.eta + w], &mut rest[..d]);
        dy[l.q..l.q + nf * d].copy_from_slice(&y[l.qd..l.qd + nf * d]);
        let kernel = Kernel {
            w,
            s: &self.s,
            f: &self.f,
            injection: &self.observer_injection,
            nbr_ptr: &self.nbr_ptr,
            nbr_idx: &self.nbr_idx,
            nbr_bearing: &self.nbr_bearing,
            models: &self.models,
            k_s: &self.k_s,
            k_s_stride: self.k_s_stride,
            k_theta: &self.k_theta,
            k_theta_start: &self.k_theta_start,
            k_theta_diag: self.k_theta_diag.as_deref(),
            theta_ptr: &self.theta_ptr,
            pos: &self.scratch.pos,
            vel: &self.scratch.vel,
            vhat: &self.scratch.vhat,
            eta_hat: &y[l.eta_hat..l.eta_hat + nf * w],
            theta_hat: &y[l.theta_hat..l.len],
        };
        let (head, theta_dot) = dy.split_at_mut(l.theta_hat);
        let (head, eta_hat_dot) = head.split_at_mut(l.eta_hat);
        let qdd = &mut head[l.qd..l.qd + nf * d];
        let theta_scratch = &mut self.scratch.theta_scratch;
        let r_max = self.scratch.theta_stride;
        if keep {
            let diag = &mut self.scratch.diag;
            let mut out = Outputs {
                qdd,
                eta_hat_dot,
                theta_dot,
                theta_stride: None,
                diag: Some((&mut diag.zeta, &mut diag.s, &mut diag.tau)),
            };
            kernel.block(dim, 0..nf, &mut out);
            return;
        }
        let parallel = nf >= PARALLEL_FOLLOWERS && rayon::current_num_threads() > 1;
        if !parallel {
            let mut out = Outputs {
                qdd,
                eta_hat_dot,
                theta_dot,
                theta_stride: None,
                diag: None,
            };
            kernel.block(dim, 0..nf, &mut out);
            return;
        }
        // Blocks of followers own disjoint, equal-sized chunks of every output. With a common
        // parameter count the theta derivatives are such chunks of the state already; with
        // mixed counts they go to a fixed-stride scratch first and are packed afterwards.
        let (theta_out, stride) = match self.uniform_params {
            Some(r) => (&mut *theta_dot, r),
            None => (&mut theta_scratch[..], r_max),
        };
        qdd.par_chunks_mut(BLOCK * d)
            .zip(eta_hat_dot.par_chunks_mut(BLOCK * w))
            .zip(theta_out.par_chunks_mut(BLOCK * stride))
            .enumerate()
            .for_each(|(b, ((qdd, eh), th))| {
                let range = b * BLOCK..((b + 1) * BLOCK).min(nf);
                let mut out = Outputs {
                    qdd,
                    eta_hat_dot: eh,
                    theta_dot: th,
                    theta_stride: Some(stride),
                    diag: None,
                };
                kernel.block(dim, range, &mut out);
            });
        if self.uniform_params.is_none() {
            for i in 0..nf {
                let (a, b) = (self.theta_ptr[i], self.theta_ptr[i + 1]);
                theta_dot[a..b].copy_from_slice(&theta_scratch[i * r_max..i * r_max + b - a]);
            }
        }
    }
}

/// Followers per parallel task: large enough that scheduling costs are negligible.
const BLOCK: usize = 256;
/// Below this many followers one thread is faster than splitting the work.
pub const PARALLEL_FOLLOWERS: usize = 2048;

/// The space dimension, either fixed at compile time or read at run time.
trait Dim: Copy + Send + Sync {
    fn get(self) -> usize;
}
#[derive(Clone, Copy)]
struct Fixed<const D: usize>;
impl<const D: usize> Dim for Fixed<D> {
    #[inline(always)]
    fn get(self) -> usize {
        D
    }
}
#[derive(Clone, Copy)]
struct Runtime(usize);
impl Dim for Runtime {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
}

/// Everything one evaluation reads, shared by all threads.
struct Kernel<'a> {
    w: usize,
    s: &'a [f64],
    f: &'a [f64],
    injection: &'a [f64],
    nbr_ptr: &'a [usize],
    nbr_idx: &'a [usize],
    nbr_bearing: &'a [f64],
    models: &'a [Model],
    k_s: &'a [f64],
    k_s_stride: usize,
    k_theta: &'a [f64],
    k_theta_start: &'a [usize],
    /// The diagonals of every `Lambda_theta`, packed like `theta_hat`, when all are diagonal.
    k_theta_diag: Option<&'a [f64]>,
    theta_ptr: &'a [usize],
    pos: &'a [f64],
    vel: &'a [f64],
    vhat: &'a [f64],
    eta_hat: &'a [f64],
    theta_hat: &'a [f64],
}

/// Where one block of followers writes; indices are relative to the block's first follower.
struct Outputs<'b> {
    qdd: &'b mut [f64],
    eta_hat_dot: &'b mut [f64],
    theta_dot: &'b mut [f64],
    /// `None`: packed like the state (`theta_ptr`); `Some(r)`: `r` slots per follower.
    theta_stride: Option<usize>,
    diag: Option<(&'b mut [f64], &'b mut [f64], &'b mut [f64])>,
}

impl Kernel<'_> {
    #[inline(always)]
    fn block<D: Dim>(&self, dim: D, range: std::ops::Range<usize>, out: &mut Outputs<'_>) {
        let first = range.start;
        let theta_base = self.theta_ptr[first];
        for i in range {
            let local = i - first;
            let (a, b) = (self.theta_ptr[i], self.theta_ptr[i + 1]);
            let th_out = match out.theta_stride {
                None => &mut out.theta_dot[a - theta_base..b - theta_base],
                Some(stride) => &mut out.theta_dot[local * stride..local * stride + b - a],
            };
            let d = dim.get();
            let w = self.w;
            let diag = out.diag.as_mut().map(|(z, s, t)| {
                (
                    &mut z[local * d..(local + 1) * d],
                    &mut s[local * d..(local + 1) * d],
                    &mut t[local * d..(local + 1) * d],
                )
            });
            self.follower(
                dim,
                i,
                &mut out.qdd[local * d..(local + 1) * d],
                &mut out.eta_hat_dot[local * w..(local + 1) * w],
                th_out,
                diag,
            );
        }
    }

    /// The distributed law of follower `i`: it reads only its own state and its neighbours'.
    #[inline(always)]
    fn follower<D: Dim>(
        &self,
        dim: D,
        i: usize,
        qdd: &mut [f64],
        ehd: &mut [f64],
        thd: &mut [f64],
        diag: Option<(&mut [f64], &mut [f64], &mut [f64])>,
    ) {
        let d = dim.get();
        let w = self.w;
        let qi = &self.pos[i * d..(i + 1) * d];
        let qdi = &self.vel[i * d..(i + 1) * d];
        let vhi = &self.vhat[i * d..(i + 1) * d];
        // sum_j (vhat_i - vhat_j), sum_j P q_ij, sum_j P qd_ij
        let mut acc_v = [0.0; MAX_DIM];
        let mut acc_q = [0.0; MAX_DIM];
        let mut acc_qd = [0.0; MAX_DIM];
        for e in self.nbr_ptr[i]..self.nbr_ptr[i + 1] {
            let j = self.nbr_idx[e];
            let g = &self.nbr_bearing[e * d..(e + 1) * d];
            let mut dq = [0.0; MAX_DIM];
            let mut dqd = [0.0; MAX_DIM];
            let (mut gq, mut gqd) = (0.0, 0.0);
            for p in 0..d {
                acc_v[p] += vhi[p] - self.vhat[j * d + p];
                dq[p] = qi[p] - self.pos[j * d + p];
                dqd[p] = qdi[p] - self.vel[j * d + p];
                gq += g[p] * dq[p];
                gqd += g[p] * dqd[p];
            }
            // P(g) v = v - g (g . v)
            for p in 0..d {
                acc_q[p] += dq[p] - g[p] * gq;
                acc_qd[p] += dqd[p] - g[p] * gqd;
            }
        }
        // Observer: eta_hat_dot_i = S eta_hat_i - mu L sum_j (vhat_i - vhat_j).
        let eh = &self.eta_hat[i * w..(i + 1) * w];
        for a in 0..w {
            let mut v = 0.0;
            for c in 0..w {
                v += self.s[a * w + c] * eh[c];
            }
            for b in 0..d {
                v -= self.injection[a * d + b] * acc_v[b];
            }
            ehd[a] = v;
        }
        // zeta_i = F eta_hat_i - sum P q_ij, zeta_dot_i = F eta_hat_dot_i - sum P qd_ij.
        let mut zeta = [0.0; MAX_DIM];
        let mut zeta_dot = [0.0; MAX_DIM];
        let mut s = [0.0; MAX_DIM];
        for p in 0..d {
            let mut fe = 0.0;
            for c in 0..w {
                fe += self.f[p * w + c] * ehd[c];
            }
            zeta[p] = vhi[p] - acc_q[p];
            zeta_dot[p] = fe - acc_qd[p];
            s[p] = qdi[p] - zeta[p];
        }
        let model = &self.models[i];
        let r = thd.len();
        let mut yreg = [0.0; MAX_REGRESSOR];
        let yreg = &mut yreg[..d * r];
        // sin/cos and the like once, for the regressor and the dynamics
        let terms = model.configuration_terms(qi);
        model.regressor_with(terms, qi, qdi, &zeta[..d], &zeta_dot[..d], yreg);
        let th = &self.theta_hat[self.theta_ptr[i]..self.theta_ptr[i + 1]];
        // tau = Y theta_hat - Lambda_s s
        let ks = &self.k_s[i * self.k_s_stride..i * self.k_s_stride + d * d];
        let mut tau = [0.0; MAX_DIM];
        for (p, row) in yreg.chunks_exact(r).enumerate() {
            let yth: f64 = row.iter().zip(th).map(|(a, b)| a * b).sum();
            let ks_s: f64 = ks[p * d..(p + 1) * d]
                .iter()
                .zip(&s[..d])
                .map(|(a, b)| a * b)
                .sum();
            tau[p] = yth - ks_s;
        }
        model.acceleration_with(terms, qi, qdi, &tau[..d], qdd);
        // theta_hat_dot = -Lambda_theta Y^T s
        let mut yts = [0.0; MAX_PARAMS];
        let yts = &mut yts[..r];
        for (row, sp) in yreg.chunks_exact(r).zip(&s[..d]) {
            for (acc, y) in yts.iter_mut().zip(row) {
                *acc += y * sp;
            }
        }
        match self.k_theta_diag {
            // Lambda_theta diagonal (the usual choice): r products instead of r^2.
            Some(diag) => {
                let kd = &diag[self.theta_ptr[i]..self.theta_ptr[i + 1]];
                for ((o, k), v) in thd.iter_mut().zip(kd).zip(yts.iter()) {
                    *o = -k * v;
                }
            }
            None => {
                let start = self.k_theta_start[i];
                let kt = &self.k_theta[start..start + r * r];
                for (o, row) in thd.iter_mut().zip(kt.chunks_exact(r)) {
                    *o = -row.iter().zip(yts.iter()).map(|(a, b)| a * b).sum::<f64>();
                }
            }
        }
        if let Some((z, sv, t)) = diag {
            z.copy_from_slice(&zeta[..d]);
            sv.copy_from_slice(&s[..d]);
            t.copy_from_slice(&tau[..d]);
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
/// Largest regressor (`d x r` entries) the stack buffers hold.
pub const MAX_REGRESSOR: usize = 64;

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
