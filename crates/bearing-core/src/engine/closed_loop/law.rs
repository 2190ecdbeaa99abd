//! The distributed law of one follower: observer, sliding variable, adaptive controller and
//! its Euler-Lagrange dynamics, evaluated from its own state and its neighbours' only.
//!
//! Written once and monomorphised over the space dimension `d`, the leader-system dimension
//! `w` (compile-time constants for the common cases, so the small loops unroll and the
//! per-follower arrays live in registers) and the model type (a concrete model when every
//! follower has the same kind, so its regressor inlines with its structural zeros).

use crate::engine::pair::Pair;
use crate::limits::{record_len, MAX_DIM, MAX_LEADER_STATE, MAX_PARAMS};
use crate::paper::models::{ElModel, RegressorArgs};

/// A dimension, either fixed at compile time or read at run time.
pub(super) trait Dim: Copy + Send + Sync {
    /// The value when known at compile time.
    const FIXED: Option<usize>;
    fn get(self) -> usize;
}

/// A dimension known at compile time.
#[derive(Clone, Copy)]
pub(super) struct Fixed<const N: usize>;
impl<const N: usize> Dim for Fixed<N> {
    const FIXED: Option<usize> = Some(N);
    #[inline(always)]
    fn get(self) -> usize {
        N
    }
}

/// A dimension read at run time.
#[derive(Clone, Copy)]
pub(super) struct Runtime(pub usize);
impl Dim for Runtime {
    const FIXED: Option<usize> = None;
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
}

/// One (stage) state as the law reads it.
#[derive(Clone, Copy)]
pub(super) struct Stage<'a> {
    /// One record per agent ([`record_len`] values), followers first, then leaders: `q`, `qd`,
    /// then `eta_hat` (`eta` for a leader). What a follower reads of a neighbour sits in one
    /// place, each vector contiguous.
    pub agents: &'a [f64],
    /// `theta_hat_f` of the state being evaluated.
    pub theta_hat: &'a [f64],
}

/// What the law reads of its own follower at one stage.
#[derive(Clone, Copy)]
pub(super) struct Own<'a> {
    /// Its record in [`Stage::agents`].
    pub record: &'a [f64],
    /// Its part of [`Law::neighbour_idx`], and of [`Law::neighbour_axis`] (`d` values per
    /// neighbour).
    pub neighbours: &'a [u32],
    pub axes: &'a [f64],
    /// `theta_hat_i`.
    pub theta_hat: &'a [f64],
}

/// A follower's gains as the law applies them.
#[derive(Clone, Copy)]
pub(super) struct Gains<'a> {
    /// `Lambda_s`, row-major `d x d`.
    pub k_s: &'a [f64],
    pub k_theta: ThetaGain<'a>,
}

/// `Lambda_theta` of one follower.
#[derive(Clone, Copy)]
pub(super) enum ThetaGain<'a> {
    /// Diagonal (the usual choice): the negated diagonal, `r` values; `r` products instead
    /// of `r^2`.
    NegDiagonal(&'a [f64]),
    /// Row-major `r x r`.
    Full(&'a [f64]),
}

/// The configuration terms of a follower with model `model` and record `rec`.
#[inline(always)]
pub(super) fn terms_of<D: Dim, M: ElModel>(dim: D, model: &M, rec: &[f64]) -> [f64; 2] {
    let d = dim.get();
    model.configuration_terms(&rec[..d])
}

/// Packs `q`, `qd`, `eta_hat` of the followers of one state into the records of
/// [`Stage::agents`]; `agents` starts at the first follower of the parts given.
#[inline(always)]
pub(super) fn pack<D: Dim, W: Dim>(
    dim: D,
    wdim: W,
    q: &[f64],
    qd: &[f64],
    eta_hat: &[f64],
    agents: &mut [f64],
) {
    let (d, w) = (dim.get(), wdim.get());
    let stride = record_len(d, w);
    for (((a, q), qd), e) in agents
        .chunks_exact_mut(stride)
        .zip(q.chunks_exact(d))
        .zip(qd.chunks_exact(d))
        .zip(eta_hat.chunks_exact(w))
    {
        a[..d].copy_from_slice(q);
        a[d..2 * d].copy_from_slice(qd);
        a[2 * d..].copy_from_slice(e);
    }
}

/// Everything the law reads that does not change during a run, shared by all threads.
#[derive(Clone, Copy)]
pub(super) struct Law<'a> {
    /// `S` (`w x w`), `F` (`d x w`) and `mu P F^T F` (`w x w`), column by column: in the
    /// plane two rows' entries of a column are one [`Pair`].
    pub s: &'a [f64],
    pub f: &'a [f64],
    pub injection: &'a [f64],
    /// Neighbours of each follower (CSR over followers; record offsets in [`Stage::agents`])
    /// with the axis of each edge's projection (`d` values per entry): the bearing `g`
    /// (`P(g) = I - g g^T`), but in the plane its normal `n = (-g_1, g_0)`, for which
    /// `P(g) = n n^T` and the projection is one product fewer.
    pub neighbour_ptr: &'a [usize],
    pub neighbour_idx: &'a [u32],
    pub neighbour_axis: &'a [f64],
    /// `Lambda_s` (`d x d`): one shared (stride 0) or one per follower.
    pub k_s: &'a [f64],
    pub k_s_stride: usize,
    /// Full `Lambda_theta` (row-major `r_i x r_i`) starting at `k_theta_start[i]`, or at 0
    /// for everyone when `k_theta_start` is empty (one shared gain).
    pub k_theta: &'a [f64],
    pub k_theta_start: &'a [usize],
    /// The negated diagonals of every `Lambda_theta`, packed like `theta_hat`, when all are
    /// diagonal; just `r` values when one gain is shared (`k_theta_start` empty).
    pub neg_k_theta_diag: Option<&'a [f64]>,
    /// Start of follower `i`'s parameters within `theta_hat_f`.
    pub theta_ptr: &'a [usize],
}

/// One follower's derivatives (but `theta_hat_dot`, written in place) and diagnostics.
pub(super) struct FollowerRates {
    /// `qdd_i`.
    pub qdd: [f64; MAX_DIM],
    /// `eta_hat_dot_i`.
    pub eta_hat_dot: [f64; MAX_LEADER_STATE],
    /// `zeta_i`, `s_i`, `tau_i`.
    pub zeta: [f64; MAX_DIM],
    pub s: [f64; MAX_DIM],
    pub tau: [f64; MAX_DIM],
}

impl<'a> Law<'a> {
    /// What a follower reads of its own at one stage: its `record`, its neighbours (its
    /// span `lo..hi` of the lists) and its `theta_hat`.
    #[inline(always)]
    pub(super) fn own(
        &self,
        d: usize,
        record: &'a [f64],
        (lo, hi): (usize, usize),
        theta_hat: &'a [f64],
    ) -> Own<'a> {
        Own {
            record,
            neighbours: &self.neighbour_idx[lo..hi],
            axes: &self.neighbour_axis[lo * d..hi * d],
            theta_hat,
        }
    }
}

impl Law<'_> {
    /// Follower `i`'s gains, its parameters starting at `start` in `theta_hat_f` (`r` of
    /// them).
    #[inline(always)]
    pub(super) fn gains(&self, d: usize, i: usize, (start, r): (usize, usize)) -> Gains<'_> {
        let k_s = &self.k_s[i * self.k_s_stride..][..d * d];
        let shared = self.k_theta_start.is_empty();
        let k_theta = match self.neg_k_theta_diag {
            Some(diag) if shared => ThetaGain::NegDiagonal(&diag[..r]),
            Some(diag) => ThetaGain::NegDiagonal(&diag[start..][..r]),
            None => {
                let at = self.k_theta_start.get(i).copied().unwrap_or(0);
                ThetaGain::Full(&self.k_theta[at..][..r * r])
            }
        };
        Gains { k_s, k_theta }
    }

    /// The gains of every follower when they share one `Lambda_s` and one diagonal
    /// `Lambda_theta`, the usual large formation; then nothing of them is indexed per follower.
    pub(super) fn shared_gains(&self, d: usize) -> Option<Gains<'_>> {
        match self.neg_k_theta_diag {
            Some(diag) if self.k_s_stride == 0 && self.k_theta_start.is_empty() => Some(Gains {
                k_s: &self.k_s[..d * d],
                k_theta: ThetaGain::NegDiagonal(diag),
            }),
            _ => None,
        }
    }

    /// The law of one follower with its model and gains, from what it reads of one stage
    /// (`own`: its record, neighbours and `theta_hat_i`; `agents`: every record), given the
    /// model's [`ElModel::configuration_terms`] of its position; `theta_dot` receives
    /// `theta_hat_dot_i` (length `r_i`). The callers walk records, neighbour lists and
    /// parameters alongside the followers, so that no per-follower index is checked twice.
    #[inline(always)]
    pub(super) fn follower<D: Dim, W: Dim, M: ElModel>(
        &self,
        (dim, wdim): (D, W),
        (model, gains): (&M, Gains<'_>),
        own: Own<'_>,
        agents: &[f64],
        terms: [f64; 2],
        theta_dot: &mut [f64],
    ) -> FollowerRates {
        let sums = neighbour_sums((dim, wdim), own, agents);
        self.follower_from_sums((dim, wdim), (model, gains), own, &sums, terms, theta_dot)
    }

    /// [`Law::follower`] from the neighbour sums it reads (its neighbours' exact states in
    /// the paper's law, or what it has received and measured of them, `received.rs`).
    #[inline(always)]
    pub(super) fn follower_from_sums<D: Dim, W: Dim, M: ElModel>(
        &self,
        (dim, wdim): (D, W),
        (model, gains): (&M, Gains<'_>),
        own: Own<'_>,
        sums: &NeighbourSums,
        terms: [f64; 2],
        theta_dot: &mut [f64],
    ) -> FollowerRates {
        let (d, w) = (dim.get(), wdim.get());
        let stride = record_len(d, w);
        // The matrices at their exact lengths: with compile-time `d` and `w` every index
        // below is then a constant within bounds, and no check is left in the code.
        let (s_mat, injection, f) = (&self.s[..w * w], &self.injection[..w * w], &self.f[..d * w]);
        let me = &own.record[..stride];
        let (pair_i, ehi) = (&me[..2 * d], &me[2 * d..]);
        let (qi, qdi) = (&pair_i[..d], &pair_i[d..]);
        let (mut acc_e, acc_p) = (sums.eta, &sums.p);
        // sum_j (eta_hat_i - eta_hat_j) = deg_i eta_hat_i - sum_j eta_hat_j: the neighbour
        // loop reads nothing of eta_hat_i
        // through i64, which converts in one instruction (from u64 it takes five)
        let degree = sums.degree as i64 as f64;
        for a in 0..w {
            acc_e[a] = degree * ehi[a] - acc_e[a];
        }
        // Observer: eta_hat_dot_i = S eta_hat_i - mu P F^T sum_j (v_hat_i - v_hat_j), with
        // v_hat = F eta_hat, i.e. S eta_hat_i - (mu P F^T F) sum_j (eta_hat_i - eta_hat_j).
        let mut rates = FollowerRates {
            qdd: [0.0; MAX_DIM],
            eta_hat_dot: [0.0; MAX_LEADER_STATE],
            zeta: [0.0; MAX_DIM],
            s: [0.0; MAX_DIM],
            tau: [0.0; MAX_DIM],
        };
        // (every sum below starts from its first term: `0.0 + x` is not folded away, since
        // it would turn -0.0 into 0.0)
        let mut zeta_dot = [0.0; MAX_DIM];
        if D::FIXED == Some(2) {
            planar_local(
                wdim,
                (s_mat, injection, f),
                (ehi, &acc_e, qdi, acc_p),
                &mut rates,
                &mut zeta_dot,
            );
        } else {
            let ehd = &mut rates.eta_hat_dot;
            for a in 0..w {
                let term = |c: usize| s_mat[c * w + a] * ehi[c] - injection[c * w + a] * acc_e[c];
                ehd[a] = (1..w).fold(term(0), |v, c| v + term(c));
            }
            // zeta_i = F eta_hat_i - sum P q_ij, zeta_dot_i = F eta_hat_dot_i - sum P qd_ij,
            // s_i = qd_i - zeta_i.
            for p in 0..d {
                let (mut fe, mut fed) = (f[p] * ehi[0], f[p] * ehd[0]);
                for c in 1..w {
                    fe += f[c * d + p] * ehi[c];
                    fed += f[c * d + p] * ehd[c];
                }
                rates.zeta[p] = fe - acc_p[p];
                zeta_dot[p] = fed - acc_p[d + p];
                rates.s[p] = qdi[p] - rates.zeta[p];
            }
        }
        // tau = Y theta_hat - Lambda_s s; theta_hat_dot = -Lambda_theta Y^T s.
        let th = own.theta_hat;
        let mut y_theta = [0.0; MAX_DIM];
        let x = RegressorArgs {
            terms,
            q: qi,
            qdot: qdi,
            zeta: &rates.zeta[..d],
            zeta_dot: &zeta_dot[..d],
        };
        model.regressor_products(x, th, &rates.s[..d], &mut y_theta[..d], theta_dot);
        let ks = &gains.k_s[..d * d];
        for p in 0..d {
            let mut ks_s = ks[p * d] * rates.s[0];
            for c in 1..d {
                ks_s += ks[p * d + c] * rates.s[c];
            }
            rates.tau[p] = y_theta[p] - ks_s;
        }
        model.acceleration_with(terms, qi, qdi, &rates.tau[..d], &mut rates.qdd[..d]);
        let r = theta_dot.len();
        match gains.k_theta {
            ThetaGain::NegDiagonal(diag) => {
                for (o, neg_k) in theta_dot.iter_mut().zip(&diag[..r]) {
                    *o *= neg_k;
                }
            }
            ThetaGain::Full(kt) => {
                let mut yts = [0.0; MAX_PARAMS];
                yts[..r].copy_from_slice(theta_dot);
                for (o, row) in theta_dot.iter_mut().zip(kt[..r * r].chunks_exact(r)) {
                    *o = -row.iter().zip(&yts[..r]).map(|(a, b)| a * b).sum::<f64>();
                }
            }
        }
        rates
    }
}

/// What a follower sums over its neighbours: `sum_j eta_hat_j`, then `sum_j P(g_ij) q_ij` and
/// `sum_j P(g_ij) qd_ij` (`d` values each), and how many neighbours it has.
pub(super) struct NeighbourSums {
    pub eta: [f64; MAX_LEADER_STATE],
    pub p: [f64; 2 * MAX_DIM],
    pub degree: usize,
}

/// The neighbour sums of the paper's law: every neighbour's exact state, read from `agents`.
#[inline(always)]
fn neighbour_sums<D: Dim, W: Dim>(
    (dim, wdim): (D, W),
    own: Own<'_>,
    agents: &[f64],
) -> NeighbourSums {
    let (d, w) = (dim.get(), wdim.get());
    let stride = record_len(d, w);
    let pair_i = &own.record[..2 * d];
    let mut sums = NeighbourSums {
        eta: [0.0; MAX_LEADER_STATE],
        p: [0.0; 2 * MAX_DIM],
        degree: own.neighbours.len(),
    };
    let degree = sums.degree;
    // neighbours and axes zipped: one check per follower, not two per neighbour
    let neighbours = own
        .neighbours
        .iter()
        .zip(own.axes[..degree * d].chunks_exact(d));
    let acc = (&mut sums.eta, &mut sums.p);
    if D::FIXED == Some(2) {
        planar_neighbours(wdim, pair_i, neighbours, agents, acc);
    } else {
        for (&j, g) in neighbours {
            // one check: an offset from a u32 plus the stride cannot overflow
            let j = j as usize;
            let other = &agents[j..j + stride];
            neighbour(
                dim,
                wdim,
                pair_i,
                g,
                (&other[..2 * d], &other[2 * d..]),
                (&mut *acc.0, &mut *acc.1),
            );
        }
    }
    sums
}

/// Adds neighbour `j`'s terms: `eta_hat_j`, and `P(g_ij) q_ij`, `P(g_ij) qd_ij` (`q` then
/// `qd` in `pair_i`, `pair_j` and `acc_p`). `axis` is the edge's [`Law::neighbour_axis`]:
/// the bearing `g`, or in the plane its normal `n` (`P(g) = n n^T`).
#[inline(always)]
pub(super) fn neighbour<D: Dim, W: Dim>(
    dim: D,
    wdim: W,
    pair_i: &[f64],
    axis: &[f64],
    (pair_j, ehj): (&[f64], &[f64]),
    (acc_e, acc_p): (&mut [f64; MAX_LEADER_STATE], &mut [f64; 2 * MAX_DIM]),
) {
    let (d, w) = (dim.get(), wdim.get());
    let ehj = &ehj[..w];
    for a in 0..w {
        acc_e[a] += ehj[a];
    }
    let g = &axis[..d];
    let normal = d == 2;
    // the position half, then the velocity half: x = v_i - v_j, and
    // acc += x - g (g . x), or n (n . x) in the plane
    for half in 0..2 {
        let (vi, vj) = (&pair_i[half * d..][..d], &pair_j[half * d..][..d]);
        let acc = &mut acc_p[half * d..][..d];
        let mut x = [0.0; MAX_DIM];
        for p in 0..d {
            x[p] = vi[p] - vj[p];
        }
        let gx = (1..d).fold(g[0] * x[0], |s, p| s + g[p] * x[p]);
        // P(g) v = v - g (g . v); P(g) = P(-g), so the stored orientation is irrelevant.
        for p in 0..d {
            acc[p] += if normal { g[p] * gx } else { x[p] - g[p] * gx };
        }
    }
}

/// The neighbour loop of [`neighbour`] in the plane (`d = 2`), with the projected sums held
/// as [`Pair`]s: the same operations in the same order, so the same bits. The two dot
/// products `n . x` of a neighbour (positions, velocities) come from one transpose and one
/// addition, and with the normal `n` no subtraction `x - ...` is left: a projection is
/// `n (n . x)`, one operation fewer than `x - g (g . x)`.
#[inline(always)]
fn planar_neighbours<'a, W: Dim>(
    wdim: W,
    pair_i: &[f64],
    neighbours: impl Iterator<Item = (&'a u32, &'a [f64])>,
    agents: &[f64],
    (acc_e, acc_p): (&mut [f64; MAX_LEADER_STATE], &mut [f64; 2 * MAX_DIM]),
) {
    let w = wdim.get();
    let stride = record_len(2, w);
    let (qi, qdi) = (Pair::load(&pair_i[..2]), Pair::load(&pair_i[2..4]));
    let (mut sum_q, mut sum_qd) = (Pair::splat(0.0), Pair::splat(0.0));
    for (&j, n) in neighbours {
        // one check: an offset from a u32 plus the stride cannot overflow
        let j = j as usize;
        let other = &agents[j..j + stride];
        let ehj = &other[4..];
        for a in 0..w {
            acc_e[a] += ehj[a];
        }
        let n = Pair::load(n);
        // x = v_i - v_j, acc += n (n . x), for the positions and the velocities
        let xq = qi - Pair::load(&other[..2]);
        let xqd = qdi - Pair::load(&other[2..4]);
        // [n0 xq0, n0 xqd0] + [n1 xq1, n1 xqd1] = [n . xq, n . xqd]
        let (first, second) = Pair::interleave(n * xq, n * xqd);
        let dots = first + second;
        let (dot_q, dot_qd) = Pair::interleave(dots, dots);
        sum_q = sum_q + n * dot_q;
        sum_qd = sum_qd + n * dot_qd;
    }
    sum_q.store(&mut acc_p[..2]);
    sum_qd.store(&mut acc_p[2..4]);
}

/// The observer's rate, `zeta`, `zeta_dot` and `s` of [`Law::follower`] in the plane, two
/// rows at a time in [`Pair`]s (the matrices are stored by columns, so a column's two rows
/// are one load): the same operations in the same order as the generic code, so the same
/// bits. `e` is `sum_j (eta_hat_i - eta_hat_j)`, `acc_p` the projected sums.
#[inline(always)]
fn planar_local<W: Dim>(
    wdim: W,
    (s_mat, injection, f): (&[f64], &[f64], &[f64]),
    (ehi, e, qdi, acc_p): (&[f64], &[f64], &[f64], &[f64]),
    rates: &mut FollowerRates,
    zeta_dot: &mut [f64],
) {
    let w = wdim.get();
    let (ehi, e) = (&ehi[..w], &e[..w]);
    let ehd = &mut rates.eta_hat_dot;
    // rows a and a + 1 of S eta_hat_i - (mu P F^T F) e
    let mut a = 0;
    while a + 1 < w {
        let term = |c: usize| {
            Pair::load(&s_mat[c * w + a..]) * Pair::splat(ehi[c])
                - Pair::load(&injection[c * w + a..]) * Pair::splat(e[c])
        };
        (1..w)
            .fold(term(0), |v, c| v + term(c))
            .store(&mut ehd[a..]);
        a += 2;
    }
    if a < w {
        let term = |c: usize| s_mat[c * w + a] * ehi[c] - injection[c * w + a] * e[c];
        ehd[a] = (1..w).fold(term(0), |v, c| v + term(c));
    }
    // zeta_i = F eta_hat_i - sum P q_ij, zeta_dot_i = F eta_hat_dot_i - sum P qd_ij,
    // s_i = qd_i - zeta_i, both rows of F at once
    let column = |c: usize| Pair::load(&f[2 * c..]);
    let (mut fe, mut fed) = (
        column(0) * Pair::splat(ehi[0]),
        column(0) * Pair::splat(ehd[0]),
    );
    for c in 1..w {
        fe = fe + column(c) * Pair::splat(ehi[c]);
        fed = fed + column(c) * Pair::splat(ehd[c]);
    }
    let zeta = fe - Pair::load(&acc_p[..2]);
    (fed - Pair::load(&acc_p[2..4])).store(zeta_dot);
    (Pair::load(qdi) - zeta).store(&mut rates.s);
    zeta.store(&mut rates.zeta);
}

/// Where follower `i`'s parameters start in `theta_hat_f`, and how many there are: at a compile-time stride when the
/// model type fixes the count (every follower then has it), else by `theta_ptr`.
#[inline(always)]
pub(super) fn params<M: ElModel>(theta_ptr: &[usize], i: usize) -> (usize, usize) {
    match M::PARAMS {
        Some(r) => (i * r, r),
        None => (theta_ptr[i], theta_ptr[i + 1] - theta_ptr[i]),
    }
}
