//! One RK4 step of the closed loop with the stage combinations fused into the sweep over
//! followers.
//!
//! A generic integrator evaluates a stage for the whole state and then makes passes over
//! it to form the next stage state and the running sum. Here each follower, right after
//! its law is evaluated, updates its own entries of the sum and of the next stage state;
//! the state is read once per stage and the work splits into independent blocks of
//! followers. The arithmetic is exactly the classical
//! `acc = y + h/6 k1`, `acc += h/3 k2`, `acc += h/3 k3`, `y' = acc + h/6 k4` with stage
//! states `y + h/2 k1`, `y + h/2 k2`, `y + h k3`, operation by operation, so the result is
//! bit-identical to [`crate::engine::integrate::Rk4`] on [`crate::engine::integrate::OdeSystem::rhs`] and, since no
//! follower's arithmetic depends on how the blocks are spread over threads, for any thread
//! count.

use super::followers::{dispatch, Models, Visitor};
use super::law::{pack, params, terms_of, Dim, Gains, Law, Stage};
use super::stages::{split_opt, Parts, PartsMut, StageOut, StageState};
use super::team::Shared;
use super::team_step::TeamStep;
use super::{ClosedLoop, Layout, BLOCK};
use crate::limits::{record_len, MAX_DIM, MAX_LEADER_STATE, MAX_PARAMS};
use crate::paper::models::ElModel;

/// Two stage states and their packed agents, sized by the first step. The running sum
/// lives in the caller's output buffer, which becomes the new state in place: one state
/// vector fewer. A stage state is read only through its packed
/// records but for the leader system's part and `theta_hat`, so `a` and `b` hold just those
/// two (`eta`, `delta`, then `theta_hat_f`: [`StageState`]), not a whole state.
#[derive(Debug, Clone, Default)]
pub(super) struct Buffers {
    a: Vec<f64>,
    b: Vec<f64>,
    /// Also the packed followers of [`ClosedLoop::rhs`] and the diagnostics, which never
    /// run inside a step.
    pub(super) agents_a: Vec<f64>,
    agents_b: Vec<f64>,
}

/// How a stage's derivative `k` enters the running sum `acc` and the next state `out`.
#[derive(Debug, Clone, Copy)]
pub(super) enum Combine {
    /// `acc = y + weight k`, `out = y + next k` (the first stage).
    First { weight: f64, next: f64 },
    /// `acc += weight k`, `out = y + next k`.
    Middle { weight: f64, next: f64 },
    /// `out = acc + weight k`: the new state (the last stage).
    Last { weight: f64 },
}

impl Combine {
    /// A first or middle stage on one segment: updates `acc` with the stage's derivative
    /// `k` and writes the next stage state into `out`. One loop per kind of stage, each a
    /// plain stream of multiply-adds that the compiler packs.
    ///
    /// Every input is read into registers before anything is stored: the compiler cannot
    /// tell that `acc` and `out` do not overlap, and with interleaved loads and stores it
    /// keeps each entry scalar.
    #[inline(always)]
    fn apply_to(self, y: &[f64], acc: &mut [f64], k: &[f64], out: &mut [f64]) {
        let n = out.len();
        let (y, acc, k) = (&y[..n], &mut acc[..n], &k[..n]);
        let mut a = [0.0; MAX_PARAMS];
        let mut o = [0.0; MAX_PARAMS];
        let (a, o) = (&mut a[..n], &mut o[..n]);
        a.copy_from_slice(acc);
        match self {
            Combine::First { weight, next } => {
                for j in 0..n {
                    a[j] = y[j] + weight * k[j];
                    o[j] = y[j] + next * k[j];
                }
            }
            Combine::Middle { weight, next } => {
                for j in 0..n {
                    a[j] += weight * k[j];
                    o[j] = y[j] + next * k[j];
                }
            }
            Combine::Last { .. } => unreachable!("the last stage combines in place"),
        }
        acc.copy_from_slice(a);
        out.copy_from_slice(o);
    }

    /// The last stage in place: `acc = acc + weight k`, the new state. Returns a probe that
    /// is zero when every new entry is finite and NaN otherwise: the sum of the entries
    /// times zero (`x * 0` is NaN exactly for infinite and NaN `x`). The test rides on
    /// packed arithmetic over the new entries instead of a scalar `is_finite` per entry.
    #[inline(always)]
    fn apply_to_acc(self, acc: &mut [f64], k: &[f64]) -> f64 {
        let Combine::Last { weight } = self else {
            unreachable!("only the last stage combines in place")
        };
        let mut probe = 0.0;
        for (a, kv) in acc.iter_mut().zip(k) {
            *a += weight * kv;
            probe += *a * 0.0;
        }
        probe
    }
}

impl ClosedLoop {
    /// Writes one RK4 step of size `dt` from `y` into `next` (`y` is not touched; `next`
    /// holds the running sum during the step) and tells whether every entry of `next` is
    /// finite, so that a diverging run keeps its last finite state. With at least
    /// [`super::PARALLEL_FOLLOWERS`] followers the threads of the rayon pool share the step,
    /// block by block ([`team`]); the result does not depend on the pool size.
    pub fn step_into(&mut self, y: &[f64], next: &mut [f64], dt: f64) -> bool {
        let len = self.layout.len;
        assert!(y.len() == len && next.len() == len, "state length");
        let mut buf = std::mem::take(&mut self.rk4);
        let l = self.layout;
        let compact = l.q + (l.len - l.theta_hat);
        if buf.a.len() != compact || buf.agents_b.len() != self.agents_len() {
            let packed = self.agents_len();
            buf = Buffers {
                a: vec![0.0; compact],
                b: vec![0.0; compact],
                agents_a: vec![0.0; packed],
                agents_b: vec![0.0; packed],
            };
        }
        let (h2, h3, h6) = (0.5 * dt, dt / 3.0, dt / 6.0);
        let Buffers {
            a,
            b,
            agents_a,
            agents_b,
        } = &mut buf;
        let acc = next;
        let first = Combine::First {
            weight: h6,
            next: h2,
        };
        let second = Combine::Middle {
            weight: h3,
            next: h2,
        };
        let third = Combine::Middle {
            weight: h3,
            next: dt,
        };
        let last = Combine::Last { weight: h6 };
        if self.parallel() {
            let team = TeamStep {
                lp: self,
                y,
                acc: Shared::new(acc),
                stage_states: [Shared::new(a), Shared::new(b)],
                agents: [Shared::new(agents_a), Shared::new(agents_b)],
                combines: [first, second, third, last],
            };
            let finite = dispatch(&self.models, l.d, l.w, team);
            self.rk4 = buf;
            return finite;
        }
        let stride = record_len(l.d, l.w);
        dispatch(
            &self.models,
            l.d,
            l.w,
            PackAll {
                y,
                layout: l,
                agents: &mut agents_a[..l.nf * stride],
            },
        );
        self.pack_leaders(y, &mut agents_a[l.nf * stride..]);
        let y_stage = StageState {
            leader: &y[..l.q],
            theta_hat: &y[l.theta_hat..],
        };
        self.sweep_stage((y_stage, agents_a), y, acc, Some((a, agents_b)), first);
        let a_stage = StageState::of(a, l);
        self.sweep_stage((a_stage, agents_b), y, acc, Some((b, agents_a)), second);
        let b_stage = StageState::of(b, l);
        self.sweep_stage((b_stage, agents_a), y, acc, Some((a, agents_b)), third);
        let a_stage = StageState::of(a, l);
        let finite = self.sweep_stage((a_stage, agents_b), y, acc, None, last);
        self.rk4 = buf;
        finite
    }

    /// Whether the followers are worth spreading over threads.
    fn parallel(&self) -> bool {
        super::splits_over_threads(self.layout.nf)
    }

    /// The leader system's part of a stage: its rates at the stage state's `leader` part,
    /// combined into `acc` (the leader part of the running sum) and, but for the last stage,
    /// into the next stage state's leader part and records (`out`). Tells, for the last
    /// stage, whether the new entries are finite.
    pub(super) fn leader_stage(
        &self,
        (leader, y): (&[f64], &[f64]),
        acc: &mut [f64],
        out: Option<(&mut [f64], &mut [f64])>,
        combine: Combine,
    ) -> bool {
        let l = self.layout;
        // the leader system's rates (w + d values)
        let mut k = [0.0; MAX_LEADER_STATE + MAX_DIM];
        let k = &mut k[..l.q];
        self.leader_rates(leader, k);
        match out {
            Some((out, records)) => {
                combine.apply_to(&y[..l.q], &mut acc[..l.q], k, &mut out[..l.q]);
                self.pack_leaders(out, records);
                true
            }
            None => combine.apply_to_acc(&mut acc[..l.q], k) == 0.0,
        }
    }

    /// Evaluates the stage at `input` (with its packed followers) and combines, writing the
    /// next stage state and its packed followers, or, for the last stage (`out` `None`), the
    /// new state into `acc` in place, on this thread: the leader system first (a few
    /// numbers), then every follower.
    fn sweep_stage(
        &mut self,
        (input, agents): (StageState<'_>, &[f64]),
        y: &[f64],
        acc: &mut [f64],
        out: Option<(&mut [f64], &mut Vec<f64>)>,
        combine: Combine,
    ) -> bool {
        let l = self.layout;
        let split = l.nf * record_len(l.d, l.w);
        let (leader_out, out) = match out {
            Some((out, packed)) => {
                let (followers, leaders) = packed.split_at_mut(split);
                let (head, theta_hat) = out.split_at_mut(l.q);
                let out = StageOut {
                    theta_hat,
                    agents: followers,
                };
                (Some((head, leaders)), Some(out))
            }
            None => (None, None),
        };
        let mut finite = self.leader_stage((input.leader, y), acc, leader_out, combine);
        let sweep = Sweep {
            law: self.law(),
            stage: Stage {
                agents,
                theta_hat: input.theta_hat,
            },
            y: Parts::of(y, l),
            combine,
        };
        let acc = PartsMut::of(acc, l);
        finite &= dispatch(&self.models, l.d, l.w, SweepAll { sweep, acc, out });
        finite
    }
}

/// Packs the followers of `y` (the first stage's input) into `agents`.
struct PackAll<'a> {
    y: &'a [f64],
    layout: Layout,
    agents: &'a mut [f64],
}

impl Visitor for PackAll<'_> {
    type Out = ();
    fn run<D: Dim, W: Dim, M: ElModel + Sync>(self, dim: D, wdim: W, _models: Models<'_, M>) {
        let p = Parts::of(self.y, self.layout);
        pack(dim, wdim, p.q, p.qd, p.eta_hat, self.agents);
    }
}

/// What every block of one stage reads.
pub(super) struct Sweep<'a> {
    pub(super) law: Law<'a>,
    pub(super) stage: Stage<'a>,
    pub(super) y: Parts<'a>,
    pub(super) combine: Combine,
}

/// The stage over all followers: [`Visitor`] so that it runs compiled for the scenario's
/// dimensions and model type.
struct SweepAll<'a, 'b> {
    sweep: Sweep<'a>,
    acc: PartsMut<'b>,
    /// The next stage state, or `None` for the last stage (the new state goes into `acc`).
    out: Option<StageOut<'b>>,
}

impl Visitor for SweepAll<'_, '_> {
    type Out = bool;
    fn run<D: Dim, W: Dim, M: ElModel + Sync>(
        self,
        dim: D,
        wdim: W,
        models: Models<'_, M>,
    ) -> bool {
        let nf = models.len();
        self.sweep
            .blocks(dim, wdim, models, 0..nf, self.acc, self.out)
    }
}

impl Sweep<'_> {
    /// The followers of `range`, one block after the other, on this thread.
    fn blocks<D: Dim, W: Dim, M: ElModel + Sync>(
        &self,
        dim: D,
        wdim: W,
        models: Models<'_, M>,
        range: std::ops::Range<usize>,
        acc: PartsMut<'_>,
        out: Option<StageOut<'_>>,
    ) -> bool {
        let ptr = self.law.theta_ptr;
        let (d, w) = (dim.get(), wdim.get());
        let (mut acc, mut out, mut start) = (acc, out, range.start);
        let mut finite = true;
        while start < range.end {
            let end = (start + BLOCK).min(range.end);
            let (m, r) = (end - start, ptr[end] - ptr[start]);
            let (acc0, acc1) = acc.split(m, d, w, r);
            let (out0, out1) = split_opt(out, m, d, w, r);
            finite &= self.block(dim, wdim, models, start..end, acc0, out0);
            (acc, out, start) = (acc1, out1, end);
        }
        finite
    }

    /// The followers of `range` (at most [`BLOCK`]), in order; `acc` and `out` start at its
    /// first follower.
    #[inline(always)]
    pub(super) fn block<D: Dim, W: Dim, M: ElModel + Sync>(
        &self,
        dim: D,
        wdim: W,
        models: Models<'_, M>,
        range: std::ops::Range<usize>,
        acc: PartsMut<'_>,
        out: Option<StageOut<'_>>,
    ) -> bool {
        // Compiled apart for the usual large formation, one model and one pair of gains
        // shared by every follower: then nothing of them is indexed (no multiplication by a
        // stride and no bounds check per follower).
        let d = dim.get();
        match (models.each(), self.law.shared_gains(d)) {
            (None, Some(gains)) => {
                let model = models.get(0);
                self.block_of(dim, wdim, (|_| model, |_| gains), range, acc, out)
            }
            _ => {
                let law = &self.law;
                let gains = |i| law.gains(d, i, params::<M>(law.theta_ptr, i));
                self.block_of(dim, wdim, (|i| models.get(i), gains), range, acc, out)
            }
        }
    }

    /// [`Sweep::block`] with follower `i`'s model `model(i)` and gains `gains(i)`.
    #[inline(always)]
    fn block_of<'m, D: Dim, W: Dim, M: ElModel + Sync + 'm>(
        &self,
        dim: D,
        wdim: W,
        (model, gains): (impl Fn(usize) -> &'m M, impl Fn(usize) -> Gains<'m>),
        range: std::ops::Range<usize>,
        acc: PartsMut<'_>,
        out: Option<StageOut<'_>>,
    ) -> bool {
        let (d, w) = (dim.get(), wdim.get());
        let stride = record_len(d, w);
        let ptr = self.law.theta_ptr;
        let base = params::<M>(ptr, range.start).0;
        let first = range.start;
        let mut finite = true;
        // The models' configuration terms (sin and cos for the planar ones) of the whole
        // block first: independent iterations that overlap or vectorise, where inside the
        // follower loop each would stall on its own dependency chain.
        let mut terms = [[0.0; 2]; BLOCK];
        let block_records = &self.stage.agents[first * stride..range.end * stride];
        for ((t, i), rec) in terms
            .iter_mut()
            .zip(range.clone())
            .zip(block_records.chunks_exact(stride))
        {
            *t = terms_of(dim, model(i), rec);
        }
        // The parameter rates of one follower, combined from there: kept apart from the
        // three arrays they combine into, the combination vectorises.
        let mut theta_rates = [0.0; MAX_PARAMS];
        // Every per-follower part as a chunk iterator over the block, zipped: one bounds
        // check per part and block instead of two per part and follower.
        let records = block_records.chunks_exact(stride);
        // each follower's span of the neighbour lists
        let spans = self.law.neighbour_ptr[first..=range.end].windows(2);
        let (lo, hi) = (first * d, range.end * d);
        let ys = self.y.q[lo..hi]
            .chunks_exact(d)
            .zip(self.y.qd[lo..hi].chunks_exact(d))
            .zip(self.y.eta_hat[first * w..range.end * w].chunks_exact(w));
        let accs = acc
            .q
            .chunks_exact_mut(d)
            .zip(acc.qd.chunks_exact_mut(d))
            .zip(acc.eta_hat.chunks_exact_mut(w));
        let mut out = out.map(|o| (o.agents.chunks_exact_mut(stride), o.theta_hat));
        let followers = range.clone().zip(records.zip(spans).zip(&terms));
        for ((i, ((me, span), &terms)), (((yq, yqd), ye), ((aq, aqd), ae))) in
            followers.zip(ys.zip(accs))
        {
            let (gt, r) = params::<M>(ptr, i);
            let ts = gt - base;
            let theta_dot = &mut theta_rates[..r];
            let theta_hat = &self.stage.theta_hat[gt..][..r];
            let own = self.law.own(d, me, (span[0], span[1]), theta_hat);
            let rates = self.law.follower(
                (dim, wdim),
                (model(i), gains(i)),
                own,
                self.stage.agents,
                terms,
                theta_dot,
            );
            // k of the positions is the stage's velocity. A stage state's positions,
            // velocities and estimates are only ever read through its packed records, so
            // the middle stages write those alone; the last writes the new state.
            let c = self.combine;
            let (kq, kqd, ke) = (&me[d..2 * d], &rates.qdd[..d], &rates.eta_hat_dot[..w]);
            match out.as_mut() {
                Some((recs, out_theta)) => {
                    let rec = recs.next().expect("one record per follower");
                    let (oq, rest) = rec.split_at_mut(d);
                    let (oqd, oe) = rest.split_at_mut(d);
                    c.apply_to(yq, aq, kq, oq);
                    c.apply_to(yqd, aqd, kqd, oqd);
                    c.apply_to(ye, ae, ke, oe);
                    c.apply_to(
                        &self.y.theta_hat[gt..][..r],
                        &mut acc.theta_hat[ts..][..r],
                        &theta_rates[..r],
                        &mut out_theta[ts..][..r],
                    );
                }
                None => {
                    let probe = (c.apply_to_acc(aq, kq) + c.apply_to_acc(aqd, kqd))
                        + (c.apply_to_acc(ae, ke)
                            + c.apply_to_acc(&mut acc.theta_hat[ts..][..r], &theta_rates[..r]));
                    finite &= probe == 0.0;
                }
            }
        }
        finite
    }
}
