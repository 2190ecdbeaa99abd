//! The closed loop as one autonomous ODE: leader system, distributed observer, adaptive
//! controller and Euler-Lagrange dynamics of every follower.
//!
//! State layout (one flat vector): `eta (w) | delta (d) | q_f (n_f d) | qd_f (n_f d) |
//! eta_hat_f (n_f w) | theta_hat_f (sum r_i)`, where `delta(t) = q_l(t) - q_l(0)` is the
//! common displacement of the leaders (they share one velocity `v_c = F eta`).
//!
//! Two ways in: [`OdeSystem::rhs`] evaluates the right-hand side (for diagnostics and
//! generic integrators), and [`ClosedLoop::step_into`] takes a whole RK4 step with the stage
//! combinations fused into the parallel sweep over followers (see `rk4.rs`).

mod followers;
mod law;
mod rates;
mod received;
mod rk4;
mod stages;
mod team;
mod team_step;

use crate::engine::integrate::OdeSystem;
use crate::error::Result;
use crate::limits::{record_len, MAX_DIM};
use crate::paper::models::ElModel;
use crate::paper::scenario::{InitialVelocity, Scenario};
use followers::{dispatch_runtime, Followers, Models, Visitor};
use law::{Dim, Law, Runtime, Stage};
pub use received::{Entry, Received};

/// Followers per block: the unit of a stage's work, one thread's at a time.
pub(crate) const BLOCK: usize = 256;
/// Below this many followers one thread is faster than splitting the work.
pub const PARALLEL_FOLLOWERS: usize = 512;

/// Whether the threads of the rayon pool share an RK4 step of `n_followers` followers: the
/// one rule the step and [`crate::engine::watch::simulate_watched`] share.
pub fn splits_over_threads(n_followers: usize) -> bool {
    n_followers >= PARALLEL_FOLLOWERS && rayon::current_num_threads() > 1
}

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
    /// `S` (`w x w`), `F` (`d x w`) and the observer's injection `mu P F^T F` (`w x w`),
    /// column by column (as nalgebra stores them, and as the law reads them).
    s: Vec<f64>,
    f: Vec<f64>,
    observer_injection: Vec<f64>,
    /// Leaders' initial positions, row-major `n_l x d`.
    leader_pos0: Vec<f64>,
    /// Each follower's neighbours (CSR over followers) and the axes of their projections
    /// ([`law::Law::neighbour_axis`]). A neighbour is the
    /// offset of its record in [`law::Stage::agents`]: [`record_len`] times a
    /// follower's own slot, or times `n_f + k` for leader `k`, so that the inner loop never
    /// asks which kind of agent it reads.
    neighbour_ptr: Vec<usize>,
    neighbour_idx: Vec<u32>,
    neighbour_axis: Vec<f64>,
    /// The neighbour entries (who reads whom over which edge), in the lists' order.
    entries: Vec<Entry>,
    /// What the followers have received of their neighbours, when not their exact states.
    received: Option<Received>,
    models: Followers,
    /// `Lambda_s`, row-major `d x d`: one shared (`k_s_stride = 0`) or one per follower.
    k_s: Vec<f64>,
    k_s_stride: usize,
    /// `Lambda_theta`, row-major `r_i x r_i`; follower `i`'s starts at `k_theta_start[i]`,
    /// or at 0 for every follower when the gain is shared (`k_theta_start` then empty).
    k_theta: Vec<f64>,
    k_theta_start: Vec<usize>,
    /// Negated diagonals of the `Lambda_theta`, packed like `theta_hat`, when every one is
    /// diagonal.
    neg_k_theta_diag: Option<Vec<f64>>,
    /// Start of follower `i`'s parameters within `theta_hat_f`.
    theta_ptr: Vec<usize>,
    diag: Diagnostics,
    /// RK4 buffers (two stage states and their packed followers), allocated by the
    /// first step.
    rk4: rk4::Buffers,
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
        let s = sc.leader.s().as_slice().to_vec();
        let f = sc.leader.f().as_slice().to_vec();
        let mu = sc.controller.observer_gain();
        // mu P F^T F (w x w), formed once here rather than every evaluation.
        let mut pft = vec![0.0; w * d];
        for a in 0..w {
            for b in 0..d {
                pft[a * d + b] = mu * (0..w).map(|c| p[a * w + c] * f[c * d + b]).sum::<f64>();
            }
        }
        let mut observer_injection = vec![0.0; w * w];
        for a in 0..w {
            for c in 0..w {
                observer_injection[c * w + a] =
                    (0..d).map(|b| pft[a * d + b] * f[c * d + b]).sum::<f64>();
            }
        }
        // Record offsets fit in u32 (the scenario checks it): half the index traffic of
        // usize, and the neighbour loop reads a record without multiplying.
        let record = record_len(d, w);
        let slot = |k: usize| u32::try_from(k * record).expect("record offsets fit in u32");
        let adjacency = fm.adjacency();
        let mut neighbour_ptr = Vec::with_capacity(nf + 1);
        neighbour_ptr.push(0);
        let (mut neighbour_idx, mut neighbour_axis) = (Vec::new(), Vec::new());
        let mut entries = Vec::new();
        for (follower, &agent) in fm.followers().iter().enumerate() {
            for &(j, k) in &adjacency[agent] {
                // P(g) = P(-g): the orientation of the stored bearing does not matter.
                let record = match fm.follower_slot(j) {
                    Some(fj) => fj,
                    None => nf + fm.leader_slot(j).expect("agent is a leader"),
                };
                entries.push(Entry {
                    follower,
                    slot: record,
                    edge: k,
                });
                neighbour_idx.push(slot(record));
                let g = fm.bearing(k);
                if d == 2 {
                    // the normal, P(g) = n n^T ([`law::Law::neighbour_axis`])
                    neighbour_axis.extend_from_slice(&[-g[1], g[0]]);
                } else {
                    neighbour_axis.extend_from_slice(g);
                }
            }
            neighbour_ptr.push(neighbour_idx.len());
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
        let shared_k_theta = starts.len() == 1;
        let k_theta_start: Vec<usize> = if shared_k_theta { Vec::new() } else { starts };
        let mut theta_ptr = Vec::with_capacity(nf + 1);
        let mut off = 0;
        for m in &sc.models {
            theta_ptr.push(off);
            off += m.n_params();
        }
        theta_ptr.push(off);
        // The negated diagonals (theta_hat_dot = -Lambda_theta Y^T s) of a shared diagonal
        // gain are stored once (r values), per-follower ones packed like theta_hat.
        let neg_k_theta_diag = sc
            .controller
            .k_theta()
            .iter()
            .all(|k| {
                let mut off = k.clone();
                off.fill_diagonal(0.0);
                off.iter().all(|x| *x == 0.0)
            })
            .then(|| {
                if shared_k_theta {
                    return sc.controller.k_theta()[0]
                        .diagonal()
                        .iter()
                        .map(|k| -k)
                        .collect();
                }
                (0..nf)
                    .flat_map(|i| {
                        sc.controller
                            .k_theta_of(i)
                            .diagonal()
                            .iter()
                            .map(|k| -k)
                            .collect::<Vec<_>>()
                    })
                    .collect()
            });
        ClosedLoop {
            layout,
            nl,
            s,
            f,
            observer_injection,
            leader_pos0: sc.initial.leader_positions.clone(),
            neighbour_ptr,
            neighbour_idx,
            neighbour_axis,
            entries,
            received: None,
            models: Followers::new(&sc.models),
            k_s,
            k_s_stride,
            k_theta,
            k_theta_start,
            neg_k_theta_diag,
            theta_ptr,
            diag: Diagnostics {
                zeta: vec![0.0; nf * d],
                s: vec![0.0; nf * d],
                tau: vec![0.0; nf * d],
            },
            rk4: rk4::Buffers::default(),
        }
    }

    /// The state layout.
    pub fn layout(&self) -> Layout {
        self.layout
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
                    y[l.qd + k] = s0[k] + self.diag.zeta[k];
                }
            }
        }
        Ok(y)
    }

    /// Evaluates `zeta`, `s` and `tau` of every follower at state `y`.
    pub fn diagnostics(&mut self, y: &[f64]) -> &Diagnostics {
        self.evaluate_diagnostics(y);
        &self.diag
    }

    /// Writes the leaders' records of state `y` into `records`, the leaders' part of the
    /// packed agents (after the followers', as in [`law::Stage::agents`]): positions
    /// `q_l(0) + delta`, the common velocity `F eta`, then `eta` itself, which is what a
    /// follower's observer compares with when its neighbour is a leader (a leader's
    /// "estimate" is exact).
    fn pack_leaders(&self, y: &[f64], records: &mut [f64]) {
        let l = self.layout;
        let (d, w) = (l.d, l.w);
        let stride = record_len(d, w);
        let eta = &y[l.eta..l.eta + w];
        let mut vc = [0.0; MAX_DIM];
        matvec(&self.f, eta, &mut vc[..d]);
        let delta = &y[l.delta..l.delta + d];
        let records = records.chunks_exact_mut(stride);
        for (rec, q0) in records.zip(self.leader_pos0.chunks_exact(d)) {
            for p in 0..d {
                rec[p] = q0[p] + delta[p];
            }
            rec[d..2 * d].copy_from_slice(&vc[..d]);
            rec[2 * d..].copy_from_slice(eta);
        }
    }

    /// The leader system's part of the derivative, `(S eta, F eta)`, into `dy[..q]`.
    fn leader_rates(&self, y: &[f64], dy: &mut [f64]) {
        let l = self.layout;
        let eta = &y[l.eta..l.eta + l.w];
        let (eta_dot, delta_dot) = dy[..l.q].split_at_mut(l.delta);
        matvec(&self.s, eta, eta_dot);
        matvec(&self.f, eta, delta_dot);
    }

    /// What the law reads, borrowed from the compiled loop.
    fn law(&self) -> Law<'_> {
        Law {
            s: &self.s,
            f: &self.f,
            injection: &self.observer_injection,
            neighbour_ptr: &self.neighbour_ptr,
            neighbour_idx: &self.neighbour_idx,
            neighbour_axis: &self.neighbour_axis,
            k_s: &self.k_s,
            k_s_stride: self.k_s_stride,
            k_theta: &self.k_theta,
            k_theta_start: &self.k_theta_start,
            neg_k_theta_diag: self.neg_k_theta_diag.as_deref(),
            theta_ptr: &self.theta_ptr,
        }
    }

    /// Packs every agent of state `y` into `agents` (of [`ClosedLoop::agents_len`]), on
    /// one thread: the followers' records, then the leaders'.
    fn pack_all(&self, y: &[f64], agents: &mut [f64]) {
        let l = self.layout;
        law::pack(
            Runtime(l.d),
            Runtime(l.w),
            &y[l.q..l.qd],
            &y[l.qd..l.eta_hat],
            &y[l.eta_hat..l.theta_hat],
            agents,
        );
        let stride = record_len(l.d, l.w);
        self.pack_leaders(y, &mut agents[l.nf * stride..]);
    }

    /// Length of the packed agents of one state ([`Stage::agents`]): followers, then
    /// leaders.
    fn agents_len(&self) -> usize {
        let l = self.layout;
        (l.nf + self.nl) * record_len(l.d, l.w)
    }

    /// State `y` as the law reads it: its agents packed in `agents`, its estimates.
    fn stage<'a>(&'a self, y: &'a [f64], agents: &'a [f64]) -> Stage<'a> {
        let l = self.layout;
        Stage {
            agents,
            theta_hat: &y[l.theta_hat..l.len],
        }
    }

    /// Evaluates `zeta`, `s` and `tau` of every follower at `y` into the diagnostics, on
    /// one thread (the derivative itself is [`ClosedLoop::rates`]).
    fn evaluate_diagnostics(&mut self, y: &[f64]) {
        let l = self.layout;
        let mut diag = std::mem::take(&mut self.diag);
        let mut agents = std::mem::take(&mut self.rk4.agents_a);
        agents.resize(self.agents_len(), 0.0);
        self.pack_all(y, &mut agents);
        let v = Evaluate {
            law: self.law(),
            stage: self.stage(y, &agents),
            received: self.received.as_ref(),
            diag: &mut diag,
        };
        // Not on the hot path: run-time dimensions keep one compiled copy per model type
        // (the arithmetic, and so every bit of the result, is the same as the fixed ones').
        dispatch_runtime(&self.models, l.d, l.w, v);
        self.diag = diag;
        self.rk4.agents_a = agents;
    }
}

/// The diagnostics over every follower, in order.
struct Evaluate<'a, 'b> {
    law: Law<'a>,
    stage: Stage<'a>,
    received: Option<&'a Received>,
    diag: &'b mut Diagnostics,
}

impl Visitor for Evaluate<'_, '_> {
    type Out = ();
    fn run<D: Dim, W: Dim, M: ElModel + Sync>(self, dim: D, wdim: W, models: Models<'_, M>) {
        let (d, w) = (dim.get(), wdim.get());
        let mut scratch = [0.0; crate::limits::MAX_PARAMS];
        let record = record_len(d, w);
        for i in 0..models.len() {
            let model = models.get(i);
            let (start, end) = (self.law.theta_ptr[i], self.law.theta_ptr[i + 1]);
            let me = &self.stage.agents[i * record..][..record];
            let (lo, hi) = (self.law.neighbour_ptr[i], self.law.neighbour_ptr[i + 1]);
            let own = self
                .law
                .own(d, me, (lo, hi), &self.stage.theta_hat[start..end]);
            let terms = law::terms_of(dim, model, me);
            let gains = self.law.gains(d, i, (start, end - start));
            let rates = self.law.follower_reading(
                (dim, wdim),
                (model, gains),
                own,
                (self.stage.agents, self.received),
                (lo, hi),
                terms,
                &mut scratch[..end - start],
            );
            self.diag.zeta[i * d..(i + 1) * d].copy_from_slice(&rates.zeta[..d]);
            self.diag.s[i * d..(i + 1) * d].copy_from_slice(&rates.s[..d]);
            self.diag.tau[i * d..(i + 1) * d].copy_from_slice(&rates.tau[..d]);
        }
    }
}

impl OdeSystem for ClosedLoop {
    fn len(&self) -> usize {
        self.layout.len
    }
    fn rhs(&mut self, y: &[f64], dy: &mut [f64]) {
        self.rates(y, dy);
    }
}

/// `out = m x` for `m` stored column by column.
#[inline]
fn matvec(m: &[f64], x: &[f64], out: &mut [f64]) {
    let rows = out.len();
    for (r, o) in out.iter_mut().enumerate() {
        let mut v = 0.0;
        for (c, xc) in x.iter().enumerate() {
            v += m[c * rows + r] * xc;
        }
        *o = v;
    }
}

#[cfg(test)]
mod tests;
