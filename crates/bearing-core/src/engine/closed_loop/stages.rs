//! Views of the state vector that one RK4 stage reads and writes: the follower parts, the
//! stage state (leader and `theta_hat`) and the mutable parts of the accumulator.

use super::Layout;
use crate::limits::record_len;

/// The follower parts of one state vector.
pub(super) struct Parts<'a> {
    pub(super) q: &'a [f64],
    pub(super) qd: &'a [f64],
    pub(super) eta_hat: &'a [f64],
    pub(super) theta_hat: &'a [f64],
}

impl<'a> Parts<'a> {
    pub(super) fn of(y: &'a [f64], l: Layout) -> Self {
        Parts {
            q: &y[l.q..l.qd],
            qd: &y[l.qd..l.eta_hat],
            eta_hat: &y[l.eta_hat..l.theta_hat],
            theta_hat: &y[l.theta_hat..l.len],
        }
    }
}

/// What a stage's evaluation reads of its state besides the packed records: the leader
/// system's part (`eta`, `delta`) and `theta_hat_f`. The step's own state is a whole state
/// vector; the stage buffers hold just these two parts, back to back.
#[derive(Clone, Copy)]
pub(super) struct StageState<'a> {
    pub(super) leader: &'a [f64],
    pub(super) theta_hat: &'a [f64],
}

impl<'a> StageState<'a> {
    /// A stage buffer of [`Buffers`].
    pub(super) fn of(buf: &'a [f64], l: Layout) -> Self {
        let (leader, theta_hat) = buf.split_at(l.q);
        StageState { leader, theta_hat }
    }
}

/// The follower parts of a block of followers of one state vector (the running sum),
/// written by that block.
pub(super) struct PartsMut<'a> {
    pub(super) q: &'a mut [f64],
    pub(super) qd: &'a mut [f64],
    pub(super) eta_hat: &'a mut [f64],
    pub(super) theta_hat: &'a mut [f64],
}

impl<'a> PartsMut<'a> {
    pub(super) fn of(y: &'a mut [f64], l: Layout) -> Self {
        let (head, theta_hat) = y.split_at_mut(l.theta_hat);
        let (head, eta_hat) = head.split_at_mut(l.eta_hat);
        let (head, qd) = head.split_at_mut(l.qd);
        PartsMut {
            q: &mut head[l.q..],
            qd,
            eta_hat,
            theta_hat,
        }
    }

    /// Splits after `m` followers holding `r` parameters in all.
    pub(super) fn split(self, m: usize, d: usize, w: usize, r: usize) -> (Self, Self) {
        let (q0, q1) = self.q.split_at_mut(m * d);
        let (qd0, qd1) = self.qd.split_at_mut(m * d);
        let (e0, e1) = self.eta_hat.split_at_mut(m * w);
        let (t0, t1) = self.theta_hat.split_at_mut(r);
        (
            PartsMut {
                q: q0,
                qd: qd0,
                eta_hat: e0,
                theta_hat: t0,
            },
            PartsMut {
                q: q1,
                qd: qd1,
                eta_hat: e1,
                theta_hat: t1,
            },
        )
    }
}

/// The next stage state of a block of followers, as the next stage reads it: the packed
/// records and `theta_hat`.
pub(super) struct StageOut<'a> {
    pub(super) theta_hat: &'a mut [f64],
    pub(super) agents: &'a mut [f64],
}

/// Splits an optional next stage state after `m` followers holding `r` parameters.
pub(super) fn split_opt(
    out: Option<StageOut<'_>>,
    m: usize,
    d: usize,
    w: usize,
    r: usize,
) -> (Option<StageOut<'_>>, Option<StageOut<'_>>) {
    match out {
        Some(o) => {
            let (t0, t1) = o.theta_hat.split_at_mut(r);
            let (a0, a1) = o.agents.split_at_mut(m * record_len(d, w));
            (
                Some(StageOut {
                    theta_hat: t0,
                    agents: a0,
                }),
                Some(StageOut {
                    theta_hat: t1,
                    agents: a1,
                }),
            )
        }
        None => (None, None),
    }
}
