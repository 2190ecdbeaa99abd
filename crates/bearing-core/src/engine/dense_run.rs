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
use crate::engine::events::{Curves, Event, EventHit, Watcher};
use crate::engine::options::SimOptions;
use crate::engine::prepared::Prepared;
use crate::engine::sampler::Sampler;
use crate::engine::simulate::Progress;
use crate::error::{CoreError, Result};
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;
use dense::{Dense, Extension, Hermite, Shape};

mod dense;

pub(crate) use dense::{hermite_curves, Shape as PositionShape};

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
    let shape = Shape::new(sc, prepared, sys.layout())?;
    let shape_curves = if dense.events.is_empty() {
        Curves::default()
    } else {
        shape.empty()
    };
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
        curves: shape_curves,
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
    /// The positions' polynomials over the current step, when events are watched.
    curves: Curves,
}

impl Run<'_, '_> {
    /// Handles one accepted step from `t0` to `t1`: its events, then the outputs up to its
    /// end or to a terminal event. Returns whether the run stops here (at a terminal event,
    /// or after the last output time when no event is watched).
    fn step(
        &mut self,
        sys: &mut ClosedLoop,
        (t0, t1): (f64, f64),
        dense: &mut dyn Dense,
    ) -> Result<bool> {
        let h = t1 - t0;
        let mut stop_at = None;
        if !self.watcher.is_empty() {
            dense.curves(&self.shape, &mut self.curves);
            for (theta, event, agents) in self.watcher.step(&self.curves, &self.shape.followers) {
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
        // with every output written and nothing watched, the rest of the run shows nothing
        let done = self.next_out == self.outputs.len() && self.watcher.is_empty();
        Ok(stop_at.is_some() || done)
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
        let mut hermite = Hermite::new(len, opts.dt);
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
        counts.rhs_evaluations = 4 * counts.accepted + hermite.extra();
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
        // progress in the fixed-step run's steps of `dt`: the time done, in units of dt
        let total = opts.n_steps().max(1);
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
                let mut dense = Extension::new(&dp, &y, h);
                let stop = self.step(sys, (t, t1), &mut dense)?;
                dp.accept(&mut y);
                t = t1;
                if stop || last {
                    break;
                }
                if dp.counts().accepted % report_every == 0
                    && !progress(Progress {
                        step: (((t / t_end) * total as f64) as usize).min(total),
                        total,
                    })
                {
                    return Err(self.interrupted(t));
                }
            } else if proposal < h_min {
                return Err(self.sampler.diverged(sys, dp.y_new(), t + h));
            }
            h = proposal.min(opts.dt);
        }
        progress(Progress { step: total, total });
        Ok(dp.counts())
    }
}

#[cfg(test)]
mod tests;
