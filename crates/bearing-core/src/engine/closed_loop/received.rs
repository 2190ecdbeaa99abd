//! What each follower has received and measured of its neighbours, when that is not their
//! exact state (`docs/communication.md`): one record per entry of the neighbour lists, and
//! whether the link of that entry is up.
//!
//! The law reads these in place of the neighbours' records: the relative position and
//! velocity come measured (not as a difference of two states), the observer state as
//! received, and a link that is down adds nothing and does not count in the degree.

use super::law::{neighbour, Dim, FollowerRates, Gains, Law, NeighbourSums, Own};
use super::ClosedLoop;
use crate::engine::dopri5::PARALLEL_LEN;
use crate::limits::{record_len, MAX_DIM, MAX_LEADER_STATE};
use crate::paper::models::ElModel;
use rayon::prelude::*;

/// The received records of every neighbour entry (in the order of the neighbour lists, so
/// follower `i`'s are its span of them): `q_i - q_j`, `qd_i - qd_j`, then `eta_hat_j`
/// ([`record_len`] values), and whether each entry's link is up.
#[derive(Debug, Clone, Default)]
pub struct Received {
    pub(crate) records: Vec<f64>,
    pub(crate) up: Vec<bool>,
}

/// One entry of the neighbour lists: follower slot `follower` reads agent slot `slot`
/// (`< n_f` a follower, else `n_f +` the leader's index), over edge `edge` of the formation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Entry {
    /// The reading follower's slot.
    pub follower: usize,
    /// The slot of the agent read.
    pub slot: usize,
    /// The formation's edge between them.
    pub edge: usize,
}

impl ClosedLoop {
    /// The entries of the neighbour lists, in order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Reads the neighbours' values from `received` instead of their states (`None`: the
    /// paper's exact values, the default).
    pub fn set_received(&mut self, received: Option<Received>) {
        if let Some(r) = &received {
            let stride = record_len(self.layout.d, self.layout.w);
            assert!(
                r.records.len() == self.entries.len() * stride && r.up.len() == self.entries.len(),
                "one received record per neighbour entry"
            );
        }
        self.received = received;
    }

    /// The received values, taken out (the law then reads the exact values until they are
    /// set again).
    pub fn take_received(&mut self) -> Option<Received> {
        self.received.take()
    }

    /// Writes the exact records of the entries `which` (ascending) from the packed agents of
    /// one state (as [`ClosedLoop::pack_agents`] gives them) into `received`; a run of
    /// consecutive entries long enough is split over the pool.
    pub fn exact_into(&self, agents: &[f64], which: &[usize], received: &mut Received) {
        let stride = record_len(self.layout.d, self.layout.w);
        let consecutive = which
            .first()
            .is_some_and(|&a| which.last() == Some(&(a + which.len() - 1)));
        if consecutive && which.len() * stride >= PARALLEL_LEN {
            let lo = which[0];
            let records = &mut received.records[lo * stride..(lo + which.len()) * stride];
            records
                .par_chunks_mut(stride * 256)
                .enumerate()
                .for_each(|(c, chunk)| {
                    for (k, rec) in chunk.chunks_exact_mut(stride).enumerate() {
                        self.exact_record(agents, lo + c * 256 + k, rec);
                    }
                });
            return;
        }
        for &e in which {
            let rec = &mut received.records[e * stride..][..stride];
            self.exact_record(agents, e, rec);
        }
    }

    /// The exact record of entry `e` into `rec`: `q_i - q_j`, `qd_i - qd_j`, `eta_hat_j`.
    fn exact_record(&self, agents: &[f64], e: usize, rec: &mut [f64]) {
        let d = self.layout.d;
        let stride = rec.len();
        let entry = self.entries[e];
        let me = &agents[entry.follower * stride..][..stride];
        let other = &agents[entry.slot * stride..][..stride];
        for p in 0..2 * d {
            rec[p] = me[p] - other[p];
        }
        rec[2 * d..].copy_from_slice(&other[2 * d..]);
    }

    /// Packs every agent of state `y` (followers, then leaders) into `agents`, resized.
    pub fn pack_agents(&self, y: &[f64], agents: &mut Vec<f64>) {
        agents.resize(self.agents_len(), 0.0);
        self.pack_split(y, agents, super::splits_over_threads(self.layout.nf));
    }
}

impl Law<'_> {
    /// [`Law::follower`] reading its neighbours' exact records from `agents`, or, when
    /// `received` is set, what the follower has received and measured of them (its span
    /// `lo..hi` of the entries): the one place where the two ways in meet.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn follower_reading<D: Dim, W: Dim, M: ElModel>(
        &self,
        dims: (D, W),
        model_gains: (&M, Gains<'_>),
        own: Own<'_>,
        (agents, received): (&[f64], Option<&Received>),
        (lo, hi): (usize, usize),
        terms: [f64; 2],
        theta_dot: &mut [f64],
    ) -> FollowerRates {
        match received {
            None => self.follower(dims, model_gains, own, agents, terms, theta_dot),
            Some(r) => {
                let stride = record_len(dims.0.get(), dims.1.get());
                let records = &r.records[lo * stride..hi * stride];
                let sums = received_sums(dims, own, records, &r.up[lo..hi]);
                self.follower_from_sums(dims, model_gains, own, &sums, terms, theta_dot)
            }
        }
    }
}

/// The neighbour sums of follower `own` from its received records (its span `records`,
/// `up`): the paper's neighbour term with the measured differences `x` in place of
/// `v_i - v_j` (read as `x - 0`, which is `x` exactly).
#[inline(always)]
fn received_sums<D: Dim, W: Dim>(
    (dim, wdim): (D, W),
    own: Own<'_>,
    records: &[f64],
    up: &[bool],
) -> NeighbourSums {
    let (d, w) = (dim.get(), wdim.get());
    let stride = record_len(d, w);
    let mut sums = NeighbourSums {
        eta: [0.0; MAX_LEADER_STATE],
        p: [0.0; 2 * MAX_DIM],
        degree: 0,
    };
    let zero = [0.0; 2 * MAX_DIM];
    let axes = own.axes.chunks_exact(d);
    for ((rec, g), &is_up) in records.chunks_exact(stride).zip(axes).zip(up) {
        if !is_up {
            continue;
        }
        sums.degree += 1;
        let (measured, eta_j) = rec.split_at(2 * d);
        neighbour(
            dim,
            wdim,
            measured,
            g,
            (&zero[..2 * d], eta_j),
            (&mut sums.eta, &mut sums.p),
        );
    }
    sums
}
