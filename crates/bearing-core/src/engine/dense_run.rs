//! A run with dense output: RK4 or Dormand-Prince 5(4), samples at any times, and events
//! located inside the steps.
//!
//! Both methods run to the fixed-step run's final time `ceil(t_final / dt) dt` and, unless
//! output times are given, sample at its sample times, so that a run is compared with
//! another method's sample for sample. Between the ends of a step the state is the
//! method's dense output: the cubic Hermite interpolant of the state and its rate at both
//! ends for RK4 (two more evaluations of the right-hand side, made only for steps that hold
//! an output time or an event), Dormand-Prince's continuous extension for dopri5 (free).
//! Over a step the positions are polynomials of degree 3 or 4 either way, in which events
//! are located ([`crate::engine::events`]).

use crate::engine::closed_loop::ClosedLoop;
use crate::engine::dopri5::{Dopri5, StepCounts, Tolerances};
use crate::engine::events::{Curves, Event, EventHit, Watcher, MAX_DEGREE};
use crate::engine::integrate::OdeSystem;
use crate::engine::options::SimOptions;
use crate::engine::prepared::Prepared;
use crate::engine::sampler::Sampler;
use crate::engine::simulate::Progress;
use crate::error::{CoreError, Result};
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Classical RK4 with the fixed step `dt`.
    Rk4,
    /// Dormand-Prince 5(4) with error control; `dt` is the largest step allowed.
    Dopri5(Tolerances),
}

/// What a run with dense output is asked for besides [`SimOptions`].
#[derive(Debug, Clone, PartialEq)]
pub struct DenseOptions {
    /// The method.
    pub method: Method,
    /// Output times (increasing, in `[0, ceil(t_final / dt) dt]`), or `None` for the
    /// fixed-step run's sample times.
    pub t_eval: Option<Vec<f64>>,
    /// Events to locate.
    pub events: Vec<Event>,
}

impl DenseOptions {
    /// RK4 at its own sample times with no event: the plain run, which needs none of this.
    pub fn is_plain(&self) -> bool {
        self.method == Method::Rk4 && self.t_eval.is_none() && self.events.is_empty()
    }

    fn check(&self, opts: &SimOptions, n: usize) -> Result<()> {
        if let Method::Dopri5(Tolerances { rtol, atol }) = self.method {
            if !(rtol.is_finite() && (rtol == 0.0 || (1e-14..1.0).contains(&rtol))) {
                return Err(CoreError::invalid(
                    "rtol",
                    format!("{rtol}; expected 0 or a value in [1e-14, 1)"),
                ));
            }
            if !(atol.is_finite() && atol >= 0.0) {
                return Err(CoreError::invalid(
                    "atol",
                    format!("{atol}; expected a finite value >= 0"),
                ));
            }
            if rtol == 0.0 && atol == 0.0 {
                return Err(CoreError::invalid(
                    "atol",
                    "0 with rtol = 0; at least one tolerance must be > 0",
                ));
            }
        }
        if let Some(times) = &self.t_eval {
            let end = opts.n_steps() as f64 * opts.dt;
            if times.is_empty() {
                return Err(CoreError::invalid(
                    "t_eval",
                    "empty; expected at least one time",
                ));
            }
            for (k, &t) in times.iter().enumerate() {
                if !(t.is_finite() && (0.0..=end).contains(&t)) {
                    return Err(CoreError::invalid(
                        format!("t_eval[{k}]"),
                        format!("{t}; expected a time in [0, {end}] (the run's span)"),
                    ));
                }
                if k > 0 && t <= times[k - 1] {
                    return Err(CoreError::invalid(
                        format!("t_eval[{k}]"),
                        format!(
                            "{t} after {}; expected strictly increasing times",
                            times[k - 1]
                        ),
                    ));
                }
            }
        }
        for (k, e) in self.events.iter().enumerate() {
            e.kind.check(k, n)?;
        }
        Ok(())
    }
}

/// What a run with dense output gives back.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseRun {
    /// The samples.
    pub trajectory: Trajectory,
    /// Every occurrence of every event, in time order.
    pub events: Vec<EventHit>,
    /// Steps accepted and rejected, and evaluations of the right-hand side.
    pub counts: StepCounts,
    /// The terminal event that ended the run, if one did.
    pub terminated_by: Option<usize>,
}

/// Simulates with the method, output times and events of `dense`, with the set-up of
/// `prepared`. Bit-identical for any number of threads.
pub fn simulate_dense(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    dense: &DenseOptions,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<DenseRun> {
    opts.check()?;
    dense.check(opts, sc.formation.n())?;
    prepared.ensure_serves(sc)?;
    let n_steps = opts.n_steps();
    let t_end = n_steps as f64 * opts.dt;
    let outputs: Vec<f64> = match &dense.t_eval {
        Some(t) => t.clone(),
        None => grid_times(opts),
    };
    // one more sample for the state at a terminal event
    let samples = outputs.len() + usize::from(dense.events.iter().any(|e| e.terminal));
    let mut sampler = Sampler::with_samples(sc, prepared, opts, None, samples)?;
    let mut sys = ClosedLoop::new(sc, prepared.p_flat());
    let y = sys.initial_state(sc)?;
    sampler.first(&mut sys, &y)?;
    let mut next_out = 0;
    if outputs.first() == Some(&0.0) {
        next_out = 1;
    } else {
        sampler.forget_first();
    }
    let shape = Shape::new(sc, prepared)?;
    let watcher = Watcher::new(dense.events.clone(), &shape.constant(&y), sc.formation.n());
    let mut run = Run {
        sc,
        shape,
        sampler,
        outputs,
        next_out,
        watcher,
        events: &dense.events,
        hits: Vec::new(),
        terminated_by: None,
        scratch: vec![0.0; y.len()],
    };
    let counts = match dense.method {
        Method::Rk4 => run.rk4(&mut sys, y, opts, progress)?,
        Method::Dopri5(tol) => run.dopri5(&mut sys, y, opts, tol, t_end, progress)?,
    };
    Ok(DenseRun {
        trajectory: run.sampler.take(),
        events: run.hits,
        counts,
        terminated_by: run.terminated_by,
    })
}

/// The fixed-step run's sample times: every `sample_every`-th step and the last.
fn grid_times(opts: &SimOptions) -> Vec<f64> {
    let n = opts.n_steps();
    let mut t: Vec<f64> = (0..=n)
        .filter(|k| k % opts.sample_every == 0 || *k == n)
        .map(|k| k as f64 * opts.dt)
        .collect();
    t.dedup();
    t
}

/// Where the positions sit in the state and what turns the state into positions and
/// position errors.
struct Shape {
    d: usize,
    w: usize,
    q: usize,
    qd: usize,
    eta: usize,
    delta: usize,
    followers: Vec<usize>,
    leaders: Vec<usize>,
    leader_pos0: Vec<f64>,
    target0: Vec<f64>,
    /// `F`, row-major `d x w`.
    f: Vec<f64>,
    n: usize,
}

impl Shape {
    fn new(sc: &Scenario, prepared: &Prepared) -> Result<Self> {
        let fm = &sc.formation;
        let (d, w, nf) = (fm.dim(), sc.leader.w(), fm.n_followers());
        let q = w + d;
        let f = sc.leader.f();
        Ok(Shape {
            d,
            w,
            q,
            qd: q + nf * d,
            eta: 0,
            delta: w,
            followers: fm.followers().to_vec(),
            leaders: fm.leaders().to_vec(),
            leader_pos0: sc.initial.leader_positions.clone(),
            target0: prepared.target_for(sc)?.into_owned(),
            f: (0..d * w).map(|k| f[(k / w, k % w)]).collect(),
            n: fm.n(),
        })
    }

    fn empty(&self) -> Curves {
        Curves {
            d: self.d,
            positions: vec![0.0; self.n * self.d * (MAX_DEGREE + 1)],
            errors: vec![0.0; self.followers.len() * self.d * (MAX_DEGREE + 1)],
        }
    }

    /// The common velocity of the leaders, `F eta`, at `y`.
    fn leader_velocity(&self, y: &[f64], p: usize) -> f64 {
        (0..self.w)
            .map(|c| self.f[p * self.w + c] * y[self.eta + c])
            .sum()
    }

    /// The curves of a step that stays at `y` (the initial state's values).
    fn constant(&self, y: &[f64]) -> Curves {
        self.curves(|e, _| {
            let mut c = [0.0; MAX_DEGREE + 1];
            c[0] = y[e];
            c
        })
    }

    /// The curves of one step, from `poly(entry, velocity)`: the polynomial of state entry
    /// `entry` over the step, given the entry (`velocity`) or the leader coordinate
    /// (`Err(p)`) that is its rate.
    fn curves(&self, poly: impl Fn(usize, Rate) -> [f64; MAX_DEGREE + 1]) -> Curves {
        let (d, t) = (self.d, MAX_DEGREE + 1);
        let mut c = self.empty();
        let mut delta = [[0.0; MAX_DEGREE + 1]; crate::limits::MAX_DIM];
        for (p, dp) in delta.iter_mut().enumerate().take(d) {
            *dp = poly(self.delta + p, Rate::Leader(p));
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
                let e = self.q + i * d + p;
                let pos = poly(e, Rate::Entry(self.qd + i * d + p));
                c.positions[(a * d + p) * t..][..t].copy_from_slice(&pos);
                let err = &mut c.errors[(i * d + p) * t..][..t];
                for k in 0..t {
                    err[k] = pos[k] - delta[p][k];
                }
                err[0] -= self.target0[i * d + p];
            }
        }
        c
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

/// One run in progress.
struct Run<'a, 'e> {
    sc: &'a Scenario,
    shape: Shape,
    sampler: Sampler<'a>,
    outputs: Vec<f64>,
    next_out: usize,
    watcher: Watcher,
    events: &'e [Event],
    hits: Vec<EventHit>,
    terminated_by: Option<usize>,
    scratch: Vec<f64>,
}

/// How to read the state inside a step of either method.
trait Dense {
    /// The state at fraction `theta` of the step into `out`.
    fn state(&mut self, sys: &mut ClosedLoop, theta: f64, out: &mut [f64]);
    /// The curves of the step.
    fn curves(&mut self, shape: &Shape) -> Curves;
    /// The state at the step's end.
    fn end_state(&self) -> &[f64];
}

impl Run<'_, '_> {
    /// Handles one accepted step from `t0` to `t1`: its events, then the outputs up to its
    /// end or to a terminal event. Returns whether the run stops here.
    fn step(
        &mut self,
        sys: &mut ClosedLoop,
        (t0, t1): (f64, f64),
        dense: &mut dyn Dense,
    ) -> Result<bool> {
        let h = t1 - t0;
        let mut stop_at = None;
        if !self.watcher.is_empty() {
            let curves = dense.curves(&self.shape);
            for (theta, event, agents) in self.watcher.step(&curves, &self.shape.followers) {
                if stop_at.is_some() {
                    break;
                }
                let time = if theta >= 1.0 { t1 } else { t0 + theta * h };
                self.hits.push(EventHit {
                    event,
                    time,
                    agents,
                });
                if self.events[event].terminal {
                    stop_at = Some((theta, time));
                    self.terminated_by = Some(event);
                }
            }
        }
        let until = stop_at.map_or(t1, |(_, t)| t);
        let mut y = std::mem::take(&mut self.scratch);
        while self.next_out < self.outputs.len() && self.outputs[self.next_out] <= until {
            let t = self.outputs[self.next_out];
            self.next_out += 1;
            if t == t1 {
                self.sampler.sample(sys, dense.end_state(), t)?;
            } else {
                dense.state(sys, ((t - t0) / h).clamp(0.0, 1.0), &mut y);
                self.sampler.sample(sys, &y, t)?;
            }
        }
        if let Some((theta, time)) = stop_at {
            if self.sampler.last_time() != Some(time) {
                if theta >= 1.0 {
                    self.sampler.sample(sys, dense.end_state(), time)?;
                } else {
                    dense.state(sys, theta, &mut y);
                    self.sampler.sample(sys, &y, time)?;
                }
            }
        }
        self.scratch = y;
        Ok(stop_at.is_some())
    }

    fn interrupted(&mut self, time: f64) -> CoreError {
        CoreError::Interrupted {
            time,
            partial: Box::new(self.sampler.take()),
        }
    }

    /// Fixed steps of `dt`: the fused RK4 step, with the Hermite dense output.
    fn rk4(
        &mut self,
        sys: &mut ClosedLoop,
        mut y: Vec<f64>,
        opts: &SimOptions,
        progress: &mut dyn FnMut(Progress) -> bool,
    ) -> Result<StepCounts> {
        let n_steps = opts.n_steps();
        let nf = self.sc.formation.n_followers();
        let report_every = (20_000 / nf.max(1)).max(1);
        let len = y.len();
        let mut next = vec![0.0; len];
        let mut hermite = Hermite {
            f0: vec![0.0; len],
            f1: vec![0.0; len],
            y0: Vec::new(),
            y1: Vec::new(),
            h: opts.dt,
            have: (false, false),
            extra: 0,
        };
        let mut counts = StepCounts::default();
        for step in 1..=n_steps {
            let (t0, t1) = ((step - 1) as f64 * opts.dt, step as f64 * opts.dt);
            if !sys.step_into(&y, &mut next, opts.dt) {
                return Err(self.sampler.diverged(sys, &next, t1));
            }
            counts.accepted += 1;
            hermite.begin(&mut y, &mut next);
            let stop = self.step(sys, (t0, t1), &mut hermite)?;
            hermite.end(&mut y, &mut next);
            if stop {
                break;
            }
            if step % report_every == 0
                && !progress(Progress {
                    step,
                    total: n_steps,
                })
            {
                return Err(self.interrupted(t1));
            }
        }
        progress(Progress {
            step: n_steps,
            total: n_steps,
        });
        counts.rhs_evaluations = 4 * counts.accepted + hermite.extra;
        Ok(counts)
    }

    /// Dormand-Prince steps of at most `dt` to `t_end`.
    fn dopri5(
        &mut self,
        sys: &mut ClosedLoop,
        mut y: Vec<f64>,
        opts: &SimOptions,
        tol: Tolerances,
        t_end: f64,
        progress: &mut dyn FnMut(Progress) -> bool,
    ) -> Result<StepCounts> {
        const TOTAL: usize = 1_000_000;
        let mut dp = Dopri5::new(y.len(), tol);
        let mut t = 0.0;
        if t_end == 0.0 {
            return Ok(dp.counts());
        }
        let mut h = dp.initial_step(sys, &y, opts.dt);
        // below this a step no longer moves the time: the solution is blowing up or stiff
        let h_min = 1e-12 * t_end.max(opts.dt);
        let nf = self.sc.formation.n_followers();
        let report_every = (20_000 / nf.max(1)).max(1);
        loop {
            let last = t + 1.01 * h >= t_end;
            if last {
                h = t_end - t;
            }
            let err = dp.attempt(sys, &y, h);
            let proposal = dp.next_step(h, err);
            let accepted = err <= 1.0;
            dp.record(accepted);
            if accepted {
                let t1 = if last { t_end } else { t + h };
                let mut dense = Extension { dp: &dp, y0: &y, h };
                let stop = self.step(sys, (t, t1), &mut dense)?;
                dp.accept(&mut y);
                t = t1;
                if stop || last {
                    break;
                }
                if dp.counts().accepted % report_every == 0
                    && !progress(Progress {
                        step: ((t / t_end) * TOTAL as f64) as usize,
                        total: TOTAL,
                    })
                {
                    return Err(self.interrupted(t));
                }
            } else if proposal < h_min {
                return Err(self.sampler.diverged(sys, dp.y_new(), t + h));
            }
            h = proposal.min(opts.dt);
        }
        progress(Progress {
            step: TOTAL,
            total: TOTAL,
        });
        Ok(dp.counts())
    }
}

/// RK4's dense output over one step: the cubic Hermite interpolant of the state and its
/// rate at both ends. The rates are evaluated when a step first needs them, and the end's
/// is kept for the next step's start.
struct Hermite {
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
    fn begin(&mut self, y: &mut Vec<f64>, next: &mut Vec<f64>) {
        self.y0 = std::mem::take(y);
        self.y1 = std::mem::take(next);
    }

    /// Gives the ends back, the new state in `y`; the end's rate becomes the start's.
    fn end(&mut self, y: &mut Vec<f64>, next: &mut Vec<f64>) {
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

    fn curves(&mut self, shape: &Shape) -> Curves {
        // the positions' rates are in the state (velocities, and F eta for the leaders)
        let (y0, y1, h) = (&self.y0, &self.y1, self.h);
        shape.curves(|e, rate| {
            let (v0, v1) = match rate {
                Rate::Entry(v) => (y0[v], y1[v]),
                Rate::Leader(p) => (shape.leader_velocity(y0, p), shape.leader_velocity(y1, p)),
            };
            Self::cubic(y0[e], v0, y1[e], v1, h)
        })
    }

    fn end_state(&self) -> &[f64] {
        &self.y1
    }
}

/// Dormand-Prince's continuous extension over the step just accepted.
struct Extension<'a> {
    dp: &'a Dopri5,
    y0: &'a [f64],
    h: f64,
}

impl Dense for Extension<'_> {
    fn state(&mut self, _sys: &mut ClosedLoop, theta: f64, out: &mut [f64]) {
        self.dp.dense(self.y0, self.h, theta, out);
    }

    fn curves(&mut self, shape: &Shape) -> Curves {
        shape.curves(|e, _| self.dp.extension(self.y0, self.h, e))
    }

    fn end_state(&self) -> &[f64] {
        self.dp.y_new()
    }
}

#[cfg(test)]
mod tests;
