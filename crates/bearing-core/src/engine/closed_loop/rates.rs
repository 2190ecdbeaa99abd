//! The right-hand side of the closed loop for generic integrators (Dormand-Prince, the
//! dense output of RK4): compiled for the scenario's dimensions and model type, and shared
//! by the threads of the pool block by block for large formations.
//!
//! Each follower's rates depend on the state alone, never on which thread computes them or
//! in which order, so the derivative is the same bit for bit on any number of threads. The
//! split is a recursion of `rayon::join` over whole blocks, which hands every task its own
//! disjoint slices without allocating.

use super::followers::{dispatch, Models, Visitor};
use super::law::{pack, terms_of, Dim, Law, Runtime, Stage};
use super::{ClosedLoop, Received, BLOCK};
use crate::limits::{record_len, MAX_PARAMS};
use crate::paper::models::ElModel;
use rayon::prelude::*;

impl ClosedLoop {
    /// Writes `f(y)` into `dy`: the leader system's rates, the positions' rates (the
    /// velocities), then every follower's accelerations, observer and parameter rates.
    pub fn rates(&mut self, y: &[f64], dy: &mut [f64]) {
        let l = self.layout;
        assert!(y.len() == l.len && dy.len() == l.len, "state length");
        let mut agents = std::mem::take(&mut self.rk4.agents_a);
        agents.resize(self.agents_len(), 0.0);
        let parallel = super::splits_over_threads(l.nf);
        self.pack_split(y, &mut agents, parallel);
        self.leader_rates(y, dy);
        let (head, theta_dot) = dy.split_at_mut(l.theta_hat);
        let (head, eta_hat_dot) = head.split_at_mut(l.eta_hat);
        let (head, qdd) = head.split_at_mut(l.qd);
        head[l.q..].copy_from_slice(&y[l.qd..l.eta_hat]);
        let all = RatesAll {
            law: self.law(),
            stage: Stage {
                agents: &agents,
                theta_hat: &y[l.theta_hat..l.len],
            },
            out: Out {
                qdd,
                eta_hat_dot,
                theta_dot,
            },
            received: self.received.as_ref(),
            parallel,
        };
        dispatch(&self.models, l.d, l.w, all);
        self.rk4.agents_a = agents;
    }

    /// Packs every agent of `y` into `agents` (of [`ClosedLoop::agents_len`]): with
    /// `parallel`, the followers' records block by block on the pool.
    pub(super) fn pack_split(&self, y: &[f64], agents: &mut [f64], parallel: bool) {
        if !parallel {
            self.pack_all(y, agents);
            return;
        }
        let l = self.layout;
        let (d, w) = (l.d, l.w);
        let stride = record_len(d, w);
        let (followers, leaders) = agents.split_at_mut(l.nf * stride);
        followers
            .par_chunks_mut(BLOCK * stride)
            .enumerate()
            .for_each(|(b, records)| {
                let (lo, hi) = (b * BLOCK, b * BLOCK + records.len() / stride);
                pack(
                    Runtime(d),
                    Runtime(w),
                    &y[l.q + lo * d..l.q + hi * d],
                    &y[l.qd + lo * d..l.qd + hi * d],
                    &y[l.eta_hat + lo * w..l.eta_hat + hi * w],
                    records,
                );
            });
        self.pack_leaders(y, leaders);
    }
}

/// The followers' parts of a derivative, starting at some follower.
struct Out<'b> {
    qdd: &'b mut [f64],
    eta_hat_dot: &'b mut [f64],
    theta_dot: &'b mut [f64],
}

/// Every follower's rates, on one thread or split over the pool.
struct RatesAll<'a, 'b> {
    law: Law<'a>,
    stage: Stage<'a>,
    out: Out<'b>,
    received: Option<&'a Received>,
    parallel: bool,
}

impl Visitor for RatesAll<'_, '_> {
    type Out = ();
    fn run<D: Dim, W: Dim, M: ElModel + Sync>(self, dim: D, wdim: W, models: Models<'_, M>) {
        let nf = models.len();
        let blocks = nf.div_ceil(BLOCK);
        let work = Work {
            law: &self.law,
            stage: &self.stage,
            received: self.received,
            models,
        };
        if self.parallel {
            work.split(dim, wdim, 0..blocks, self.out);
        } else {
            work.followers(dim, wdim, 0..nf, self.out);
        }
    }
}

/// What every block reads.
struct Work<'a, 'm, M> {
    law: &'a Law<'a>,
    stage: &'a Stage<'a>,
    received: Option<&'a Received>,
    models: Models<'m, M>,
}

impl<M: ElModel + Sync> Work<'_, '_, M> {
    /// The blocks of `blocks`, halved until one is left, the halves on two tasks.
    fn split<D: Dim, W: Dim>(&self, dim: D, wdim: W, blocks: std::ops::Range<usize>, out: Out<'_>) {
        let nf = self.models.len();
        let followers = |b: std::ops::Range<usize>| b.start * BLOCK..(b.end * BLOCK).min(nf);
        if blocks.len() <= 1 {
            self.followers(dim, wdim, followers(blocks), out);
            return;
        }
        let mid = blocks.start + blocks.len() / 2;
        let (d, w) = (dim.get(), wdim.get());
        let (lo, hi) = (blocks.start * BLOCK, mid * BLOCK);
        let ptr = self.law.theta_ptr;
        let (qdd0, qdd1) = out.qdd.split_at_mut((hi - lo) * d);
        let (eh0, eh1) = out.eta_hat_dot.split_at_mut((hi - lo) * w);
        let (th0, th1) = out.theta_dot.split_at_mut(ptr[hi] - ptr[lo]);
        let left = Out {
            qdd: qdd0,
            eta_hat_dot: eh0,
            theta_dot: th0,
        };
        let right = Out {
            qdd: qdd1,
            eta_hat_dot: eh1,
            theta_dot: th1,
        };
        rayon::join(
            || self.split(dim, wdim, blocks.start..mid, left),
            || self.split(dim, wdim, mid..blocks.end, right),
        );
    }

    /// The followers of `range`, in order; `out` starts at its first follower.
    fn followers<D: Dim, W: Dim>(
        &self,
        dim: D,
        wdim: W,
        range: std::ops::Range<usize>,
        out: Out<'_>,
    ) {
        let (d, w) = (dim.get(), wdim.get());
        let record = record_len(d, w);
        let law = self.law;
        let base = law.theta_ptr[range.start];
        let mut theta_dot = [0.0; MAX_PARAMS];
        for (slot, i) in range.enumerate() {
            let model = self.models.get(i);
            let (start, end) = (law.theta_ptr[i], law.theta_ptr[i + 1]);
            let th = &mut theta_dot[..end - start];
            let me = &self.stage.agents[i * record..][..record];
            let (lo, hi) = (law.neighbour_ptr[i], law.neighbour_ptr[i + 1]);
            let own = law.own(d, me, (lo, hi), &self.stage.theta_hat[start..end]);
            let terms = terms_of(dim, model, me);
            let gains = law.gains(d, i, (start, end - start));
            let rates = law.follower_reading(
                (dim, wdim),
                (model, gains),
                own,
                (self.stage.agents, self.received),
                (lo, hi),
                terms,
                th,
            );
            out.qdd[slot * d..(slot + 1) * d].copy_from_slice(&rates.qdd[..d]);
            out.eta_hat_dot[slot * w..(slot + 1) * w].copy_from_slice(&rates.eta_hat_dot[..w]);
            out.theta_dot[start - base..end - base].copy_from_slice(th);
        }
    }
}
