//! The two dense outputs over one step (RK4's cubic Hermite interpolant, Dormand-Prince's
//! continuous extension) and the positions' polynomials that events are located in.

use crate::engine::closed_loop::{ClosedLoop, Layout};
use crate::engine::dopri5::Dopri5;
use crate::engine::events::{Curves, MAX_DEGREE};
use crate::engine::integrate::OdeSystem;
use crate::engine::prepared::Prepared;
use crate::error::Result;
use crate::paper::scenario::Scenario;

/// How to read the state inside a step of either method.
pub(super) trait Dense {
    /// The state at fraction `theta` of the step into `out`.
    fn state(&mut self, sys: &mut ClosedLoop, theta: f64, out: &mut [f64]);
    /// The curves of the step, into `out` (made by [`Shape::empty`]).
    fn curves(&mut self, shape: &Shape, out: &mut Curves);
    /// The state at the step's end.
    fn end_state(&self) -> &[f64];
}

/// Where the positions sit in the state and what turns the state into positions and
/// position errors.
pub(crate) struct Shape {
    /// The closed loop's state layout.
    layout: Layout,
    pub(crate) followers: Vec<usize>,
    leaders: Vec<usize>,
    leader_pos0: Vec<f64>,
    target0: Vec<f64>,
    /// `F`, row-major `d x w`.
    f: Vec<f64>,
    n: usize,
}

impl Shape {
    pub(crate) fn new(sc: &Scenario, prepared: &Prepared, layout: Layout) -> Result<Self> {
        let fm = &sc.formation;
        let (d, w) = (layout.d, layout.w);
        let f = sc.leader.f();
        Ok(Shape {
            layout,
            followers: fm.followers().to_vec(),
            leaders: fm.leaders().to_vec(),
            leader_pos0: sc.initial.leader_positions.clone(),
            target0: prepared.target_for(sc)?.into_owned(),
            f: (0..d * w).map(|k| f[(k / w, k % w)]).collect(),
            n: fm.n(),
        })
    }

    /// Room for the curves of a step.
    pub(crate) fn empty(&self) -> Curves {
        let d = self.layout.d;
        Curves {
            d,
            positions: vec![0.0; self.n * d * (MAX_DEGREE + 1)],
            errors: vec![0.0; self.followers.len() * d * (MAX_DEGREE + 1)],
        }
    }

    /// The common velocity of the leaders, `F eta`, at `y`.
    fn leader_velocity(&self, y: &[f64], p: usize) -> f64 {
        let (w, eta) = (self.layout.w, self.layout.eta);
        (0..w).map(|c| self.f[p * w + c] * y[eta + c]).sum()
    }

    /// The curves of a step that stays at `y` (the initial state's values).
    pub(crate) fn constant(&self, y: &[f64]) -> Curves {
        let mut out = self.empty();
        self.curves(
            |e, _| {
                let mut c = [0.0; MAX_DEGREE + 1];
                c[0] = y[e];
                c
            },
            &mut out,
        );
        out
    }

    /// The curves of one step, from `poly(entry, velocity)`: the polynomial of state entry
    /// `entry` over the step, given the entry (`velocity`) or the leader coordinate
    /// (`Err(p)`) that is its rate.
    fn curves(&self, poly: impl Fn(usize, Rate) -> [f64; MAX_DEGREE + 1], c: &mut Curves) {
        let (l, t) = (self.layout, MAX_DEGREE + 1);
        let d = l.d;
        let mut delta = [[0.0; MAX_DEGREE + 1]; crate::limits::MAX_DIM];
        for (p, dp) in delta.iter_mut().enumerate().take(d) {
            *dp = poly(l.delta + p, Rate::Leader(p));
        }
        for (k, &a) in self.leaders.iter().enumerate() {
            for p in 0..d {
                let out = &mut c.positions[(a * d + p) * t..][..t];
                out.copy_from_slice(&delta[p]);
                out[0] += self.leader_pos0[k * d + p];
            }
        }
        for (i, &a) in self.followers.iter().enumerate() {
            for p in 0..d {
                let e = l.q + i * d + p;
                let pos = poly(e, Rate::Entry(l.qd + i * d + p));
                c.positions[(a * d + p) * t..][..t].copy_from_slice(&pos);
                let err = &mut c.errors[(i * d + p) * t..][..t];
                for k in 0..t {
                    err[k] = pos[k] - delta[p][k];
                }
                err[0] -= self.target0[i * d + p];
            }
        }
    }
}

/// What a position's rate is in the state.
#[derive(Clone, Copy)]
enum Rate {
    /// The state entry (a follower's velocity).
    Entry(usize),
    /// The leaders' common velocity, coordinate `p` (`F eta`).
    Leader(usize),
}

/// RK4's dense output over one step: the cubic Hermite interpolant of the state and its
/// rate at both ends. The rates are evaluated when a step first needs them, and the end's
/// is kept for the next step's start.
pub(super) struct Hermite {
    f0: Vec<f64>,
    f1: Vec<f64>,
    /// The step's ends (taken from the time loop for the step's handling).
    y0: Vec<f64>,
    y1: Vec<f64>,
    h: f64,
    /// Whether `f0` and `f1` hold the rates at the step's ends.
    have: (bool, bool),
    /// Evaluations of the right-hand side made for the dense output.
    extra: usize,
}

impl Hermite {
    /// Buffers for a state of length `len` and steps of `h`.
    pub(super) fn new(len: usize, h: f64) -> Self {
        Hermite {
            f0: vec![0.0; len],
            f1: vec![0.0; len],
            y0: Vec::new(),
            y1: Vec::new(),
            h,
            have: (false, false),
            extra: 0,
        }
    }

    /// Evaluations of the right-hand side made for the dense output so far.
    pub(super) fn extra(&self) -> usize {
        self.extra
    }

    /// Takes the step's ends from the time loop: the state before and after.
    pub(super) fn begin(&mut self, y: &mut Vec<f64>, next: &mut Vec<f64>) {
        self.y0 = std::mem::take(y);
        self.y1 = std::mem::take(next);
    }

    /// Gives the ends back, the new state in `y`; the end's rate becomes the start's.
    pub(super) fn end(&mut self, y: &mut Vec<f64>, next: &mut Vec<f64>) {
        *y = std::mem::take(&mut self.y1);
        *next = std::mem::take(&mut self.y0);
        std::mem::swap(&mut self.f0, &mut self.f1);
        self.have = (self.have.1, false);
    }

    fn rates(&mut self, sys: &mut ClosedLoop) {
        if !self.have.0 {
            sys.rhs(&self.y0, &mut self.f0);
            self.extra += 1;
        }
        if !self.have.1 {
            sys.rhs(&self.y1, &mut self.f1);
            self.extra += 1;
        }
        self.have = (true, true);
    }

    fn basis(theta: f64) -> [f64; 4] {
        let (t2, t3) = (theta * theta, theta * theta * theta);
        [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + theta,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ]
    }

    /// The cubic through `(p0, v0)` and `(p1, v1)` over a step of `h`, in powers of theta.
    fn cubic(p0: f64, v0: f64, p1: f64, v1: f64, h: f64) -> [f64; MAX_DEGREE + 1] {
        let (a, b) = (h * v0, h * v1);
        [
            p0,
            a,
            -3.0 * p0 - 2.0 * a + 3.0 * p1 - b,
            2.0 * p0 + a - 2.0 * p1 + b,
            0.0,
        ]
    }
}

impl Dense for Hermite {
    fn state(&mut self, sys: &mut ClosedLoop, theta: f64, out: &mut [f64]) {
        self.rates(sys);
        let [h00, h10, h01, h11] = Self::basis(theta);
        let h = self.h;
        for (i, o) in out.iter_mut().enumerate() {
            *o = h00 * self.y0[i] + h * h10 * self.f0[i] + h01 * self.y1[i] + h * h11 * self.f1[i];
        }
    }

    fn curves(&mut self, shape: &Shape, out: &mut Curves) {
        hermite_curves(shape, (&self.y0, &self.y1), self.h, out);
    }

    fn end_state(&self) -> &[f64] {
        &self.y1
    }
}

/// The positions' cubic Hermite curves over a step of `h` from `y0` to `y1`: their rates are
/// in the state (the velocities, and `F eta` for the leaders), so no evaluation is needed.
pub(crate) fn hermite_curves(shape: &Shape, (y0, y1): (&[f64], &[f64]), h: f64, out: &mut Curves) {
    let poly = |e, rate| {
        let (v0, v1) = match rate {
            Rate::Entry(v) => (y0[v], y1[v]),
            Rate::Leader(p) => (shape.leader_velocity(y0, p), shape.leader_velocity(y1, p)),
        };
        Hermite::cubic(y0[e], v0, y1[e], v1, h)
    };
    shape.curves(poly, out);
}

/// Dormand-Prince's continuous extension over the step just accepted.
pub(super) struct Extension<'a> {
    dp: &'a Dopri5,
    y0: &'a [f64],
    h: f64,
}

impl<'a> Extension<'a> {
    /// The extension of the step of `h` from `y0` that `dp` attempted last.
    pub(super) fn new(dp: &'a Dopri5, y0: &'a [f64], h: f64) -> Self {
        Extension { dp, y0, h }
    }
}

impl Dense for Extension<'_> {
    fn state(&mut self, _sys: &mut ClosedLoop, theta: f64, out: &mut [f64]) {
        self.dp.dense(self.y0, self.h, theta, out);
    }

    fn curves(&mut self, shape: &Shape, out: &mut Curves) {
        shape.curves(|e, _| self.dp.extension(self.y0, self.h, e), out);
    }

    fn end_state(&self) -> &[f64] {
        self.dp.y_new()
    }
}
