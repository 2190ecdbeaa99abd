//! One RK4 step shared by the threads of the pool: the phases that [`super::team::run`]
//! drives, each stage a sweep over blocks of followers.

use super::followers::{Models, Visitor};
use super::law::{pack, Dim, Stage};
use super::rk4::{Combine, Sweep};
use super::stages::{Parts, PartsMut, StageOut, StageState};
use super::team::{self, Shared};
use super::ClosedLoop;
use super::BLOCK;
use crate::limits::record_len;
use crate::paper::models::ElModel;
use std::sync::atomic::{AtomicBool, Ordering};

/// One RK4 step on the threads of the pool ([`team::run`]): phase 0 packs the followers of
/// `y` into `agents[0]`, phase `1 + s` is stage `s`. Stage `s` reads the packed records
/// `agents[s % 2]` and `theta_hat` of its stage state (`y`, then `stage_states[0]`, `[1]`,
/// `[0]`), adds into `acc` and writes the next stage state into `stage_states[s % 2]` and
/// `agents[(s + 1) % 2]`, the last stage the new state into `acc` alone: the buffers and
/// combinations of the one-thread path, stage by stage.
pub(super) struct TeamStep<'a> {
    pub(super) lp: &'a ClosedLoop,
    pub(super) y: &'a [f64],
    pub(super) acc: Shared<'a>,
    pub(super) stage_states: [Shared<'a>; 2],
    pub(super) agents: [Shared<'a>; 2],
    pub(super) combines: [Combine; 4],
}

impl TeamStep<'_> {
    /// The `leader` and `theta_hat` parts of stage `s`'s state.
    ///
    /// # Safety
    /// During phase `1 + s` only, when the buffer is not written.
    #[allow(unsafe_code)]
    pub(super) unsafe fn input(&self, s: usize) -> StageState<'_> {
        let l = self.lp.layout;
        if s == 0 {
            return StageState {
                leader: &self.y[..l.q],
                theta_hat: &self.y[l.theta_hat..],
            };
        }
        // SAFETY: the previous phase wrote it; this one writes the other stage buffer.
        StageState::of(unsafe { self.stage_states[(s - 1) % 2].whole() }, l)
    }
}

#[allow(unsafe_code)]
impl Visitor for TeamStep<'_> {
    type Out = bool;
    fn run<D: Dim, W: Dim, M: ElModel + Sync>(
        self,
        dim: D,
        wdim: W,
        models: Models<'_, M>,
    ) -> bool {
        let lp = self.lp;
        let l = lp.layout;
        let (d, w) = (dim.get(), wdim.get());
        let stride = record_len(d, w);
        let (nf, y) = (l.nf, self.y);
        let blocks = nf.div_ceil(BLOCK);
        let law = lp.law();
        let ptr = law.theta_ptr;
        let leaders = nf * stride..self.agents[0].len();
        let finite = AtomicBool::new(true);
        let this = &self;
        // Every `part` below is a range that no other call of the same phase touches: the
        // leader parts (`..l.q` of the state buffers, `leaders` of the records) belong to
        // `leader`, a block's followers' entries to that block. Every `whole` or `input` is
        // a buffer the phase does not write. Each `unsafe` holds just those calls.
        let leader = |phase: usize| {
            let (acc, agents) = (&this.acc, &this.agents);
            if phase == 0 {
                // SAFETY: the leaders' records belong to `leader` alone.
                lp.pack_leaders(y, unsafe { agents[0].part(leaders.clone()) });
                return;
            }
            let s = phase - 1;
            // SAFETY: the stage state of the phase before; this phase writes the other one.
            let input = unsafe { this.input(s) }.leader;
            let out = (s < 3).then(|| {
                // SAFETY: the leader parts of the next stage state and records are
                // `leader`'s alone.
                unsafe {
                    (
                        this.stage_states[s % 2].part(0..l.q),
                        agents[(s + 1) % 2].part(leaders.clone()),
                    )
                }
            });
            // SAFETY: the leader part of the accumulator is `leader`'s alone.
            let acc_leader = unsafe { acc.part(0..l.q) };
            if !lp.leader_stage((input, y), acc_leader, out, this.combines[s]) {
                finite.store(false, Ordering::Relaxed);
            }
        };
        let block = |phase: usize, b: usize| {
            let (start, end) = (b * BLOCK, ((b + 1) * BLOCK).min(nf));
            let (acc, agents) = (&this.acc, &this.agents);
            if phase == 0 {
                let p = Parts::of(y, l);
                let (q, qd) = (&p.q[start * d..end * d], &p.qd[start * d..end * d]);
                let e = &p.eta_hat[start * w..end * w];
                // SAFETY: this block's records, written by this block alone.
                let records = unsafe { agents[0].part(start * stride..end * stride) };
                pack(dim, wdim, q, qd, e, records);
                return;
            }
            let s = phase - 1;
            // SAFETY: the stage state and the records of the phase before, which this phase
            // does not write.
            let (input, records) = unsafe { (this.input(s), agents[s % 2].whole()) };
            let sweep = Sweep {
                law,
                stage: Stage {
                    agents: records,
                    theta_hat: input.theta_hat,
                },
                y: Parts::of(y, l),
                combine: this.combines[s],
            };
            let (t0, t1) = (ptr[start], ptr[end]);
            // SAFETY: this block's followers' entries of the accumulator, the next stage
            // state and the next records, written by this block alone.
            let acc = unsafe {
                PartsMut {
                    q: acc.part(l.q + start * d..l.q + end * d),
                    qd: acc.part(l.qd + start * d..l.qd + end * d),
                    eta_hat: acc.part(l.eta_hat + start * w..l.eta_hat + end * w),
                    theta_hat: acc.part(l.theta_hat + t0..l.theta_hat + t1),
                }
            };
            // SAFETY: as for `acc`.
            let out = (s < 3).then(|| unsafe {
                StageOut {
                    theta_hat: this.stage_states[s % 2].part(l.q + t0..l.q + t1),
                    agents: agents[(s + 1) % 2].part(start * stride..end * stride),
                }
            });
            if !sweep.block(dim, wdim, models, start..end, acc, out) {
                finite.store(false, Ordering::Relaxed);
            }
        };
        team::run(rayon::current_num_threads(), (5, blocks), leader, block);
        finite.into_inner()
    }
}
