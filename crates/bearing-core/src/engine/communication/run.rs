//! The RK4 run of the closed loop with communication: between the stages of every step the
//! followers' received values are brought to what they are at that stage (held samples,
//! delayed history, links up or down), then the law is evaluated on them.

use super::history::History;
use super::plan::Plan;
use super::{purpose, standard, Communication};
use crate::engine::closed_loop::{ClosedLoop, Received};
use crate::engine::dense_run::{hermite_curves, DenseRun, PositionShape};
use crate::engine::dopri5::StepCounts;
use crate::engine::events::{Curves, Event, EventHit, Watcher};
use crate::engine::prepared::Prepared;
use crate::engine::run_metrics::RunMetrics;
use crate::engine::sampler::Sampler;
use crate::engine::simulate::{end_of_step, Progress, SimOptions};
use crate::error::{CoreError, Result};
use crate::limits::record_len;
use crate::memory::try_filled;
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;

/// Simulates `sc` with fixed-step RK4 under the communication `comm`: the samples of
/// [`crate::engine::simulate::simulate_prepared`], or with `metrics` only the campaign
/// metrics folded in, and the occurrences of `events`, located inside the steps on the
/// positions' Hermite curves as in a run without communication (terminal events are
/// refused: the state inside a step would need the values received inside it). Refuses
/// options that do not fit the scenario or the step before anything runs.
pub fn simulate_communicating(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    comm: &Communication,
    events: &[Event],
    metrics: Option<&mut RunMetrics>,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<DenseRun> {
    opts.check()?;
    prepared.ensure_serves(sc)?;
    for (k, e) in events.iter().enumerate() {
        e.kind.check(k, sc.formation.n())?;
        if e.terminal {
            return Err(CoreError::invalid(
                format!("events[{k}]"),
                "a terminal event is not available with communication (the state inside a \
                 step would need what is received inside it); watch it without terminal",
            ));
        }
    }
    let mut sys = ClosedLoop::new(sc, prepared.p_flat());
    let plan = Plan::new(comm, sc, &sys, opts.dt)?;
    let y0 = sys.initial_state(sc)?;
    let sampled = plan.period.is_some();
    let max_delay = plan.max_delay();
    let history = if max_delay > 0.0 {
        // the step ends back to the oldest delayed time read, and the step in progress
        Some(History::new(
            &y0,
            (max_delay.ceil() as usize).saturating_add(2),
            !sampled,
        )?)
    } else {
        None
    };
    let keep = metrics.as_ref().map(|m| m.tolerance());
    let mut sampler = Sampler::new(sc, prepared, opts, keep)?;
    let watch = if events.is_empty() {
        None
    } else {
        let shape = PositionShape::new(sc, prepared, sys.layout())?;
        let watcher = Watcher::new(events.to_vec(), &shape.constant(&y0), sc.formation.n());
        let curves = shape.empty();
        Some(Watch {
            shape,
            watcher,
            curves,
            hits: Vec::new(),
        })
    };
    let mut links = Links {
        plan,
        history,
        agents: Vec::new(),
        scratch: Vec::new(),
        due: Vec::new(),
        dt: opts.dt,
        sampled,
        watch,
    };
    let stride = record_len(sys.layout().d, sys.layout().w);
    let entries = sys.entries().len();
    // one record per neighbour entry, as large as the state's own records: refused, not
    // aborted, when it cannot be had
    let mut received = Received {
        records: try_filled(entries.saturating_mul(stride), 0.0, "communication")?,
        up: try_filled(entries, true, "communication")?,
    };
    // before any sample arrives the held values are the exact ones at t = 0
    sys.pack_agents(&y0, &mut links.agents);
    let all: Vec<usize> = (0..entries).collect();
    sys.exact_into(&links.agents, &all, &mut received);
    sys.set_received(Some(received));
    let outcome = run_from(&mut sys, &mut links, &mut sampler, y0, opts, progress);
    if let (Some(m), Some(folded)) = (metrics, sampler.metrics()) {
        *m = folded;
    }
    let steps = opts.n_steps();
    Ok(DenseRun {
        trajectory: outcome?,
        events: links.watch.map_or_else(Vec::new, |w| w.hits),
        counts: StepCounts {
            accepted: steps,
            rejected: 0,
            rhs_evaluations: 4 * steps,
        },
        terminated_by: None,
    })
}

/// The events watched over a run, and their occurrences so far.
struct Watch {
    shape: PositionShape,
    watcher: Watcher,
    curves: Curves,
    hits: Vec<EventHit>,
}

impl Watch {
    /// Locates the events in the step from `y0` at `t0` to `y1`, of `h`.
    fn step(&mut self, (y0, y1): (&[f64], &[f64]), t0: f64, h: f64) {
        hermite_curves(&self.shape, (y0, y1), h, &mut self.curves);
        for (theta, event, agents) in self.watcher.step(&self.curves, &self.shape.followers) {
            let time = if theta >= 1.0 { t0 + h } else { t0 + theta * h };
            self.hits.push(EventHit {
                event,
                time,
                agents,
            });
        }
    }
}

/// The run's communication state besides the received values (which the closed loop holds).
struct Links {
    plan: Plan,
    history: Option<History>,
    /// Packed agents of a (past or stage) state, and a state read off the history.
    agents: Vec<f64>,
    scratch: Vec<f64>,
    /// The entries a sample arrives over, at one step.
    due: Vec<usize>,
    dt: f64,
    sampled: bool,
    watch: Option<Watch>,
}

impl Links {
    /// Applies the switches of step `n`.
    fn switch(&self, sys: &ClosedLoop, n: usize, received: &mut Received) {
        for (_, down, up) in self.plan.switches.iter().filter(|s| s.0 == n) {
            for (e, entry) in sys.entries().iter().enumerate() {
                if down.contains(&entry.edge) {
                    received.up[e] = false;
                } else if up.contains(&entry.edge) {
                    received.up[e] = true;
                }
            }
        }
    }

    /// With sampling: the samples that arrive at step `n` (taken at `n - D` over a link
    /// with delay `D`, at an instant of the receiver), with their noise and losses; `y` is
    /// the state at step `n`.
    fn arrivals(&mut self, sys: &ClosedLoop, n: usize, y: &[f64], received: &mut Received) {
        let p = self.plan.period.expect("sampled");
        let (d, w) = (sys.layout().d, sys.layout().w);
        let stride = record_len(d, w);
        for (tau, which) in &self.plan.groups {
            let delay = *tau as usize;
            let Some(m) = n.checked_sub(delay) else {
                continue;
            };
            self.due.clear();
            // a sample is taken over a link that is up when it is taken, and received
            // over one that is up when it arrives
            self.due.extend(which.iter().copied().filter(|&e| {
                let entry = sys.entries()[e];
                let o = self.plan.offsets[entry.follower];
                received.up[e]
                    && m >= o
                    && (m - o) % p == 0
                    && (delay == 0 || self.plan.up_at(entry.edge, m))
            }));
            if self.due.is_empty() {
                continue;
            }
            let state = match &self.history {
                Some(h) if delay > 0 => h.state(m as i64),
                _ => y,
            };
            sys.pack_agents(state, &mut self.agents);
            for &e in &self.due {
                let o = self.plan.offsets[sys.entries()[e].follower];
                let k = (m - o) / p;
                let (i, j) = self.plan.agents[e];
                let seed = self.plan.seed;
                // a lost transmission keeps the estimate received before
                let lost = self.plan.loss > 0.0
                    && super::draw(seed, purpose::LOSS, i, j, k, 0) < self.plan.loss;
                let mut kept_eta = [0.0; crate::limits::MAX_LEADER_STATE];
                if lost {
                    kept_eta[..w].copy_from_slice(&received.records[e * stride + 2 * d..][..w]);
                }
                sys.exact_into(&self.agents, &[e], received);
                let rec = &mut received.records[e * stride..][..stride];
                // the measured relative position, then velocity, each with its own noise
                let levels = [
                    (purpose::POSITION, self.plan.position_noise),
                    (purpose::VELOCITY, self.plan.velocity_noise),
                ];
                for ((what, sigma), measured) in levels.into_iter().zip(rec.chunks_exact_mut(d)) {
                    if sigma > 0.0 {
                        for (c, x) in measured.iter_mut().enumerate() {
                            *x += sigma * standard(self.plan.noise, (seed, what, i, j, k), c);
                        }
                    }
                }
                if lost {
                    rec[2 * d..].copy_from_slice(&kept_eta[..w]);
                }
            }
        }
    }

    /// Without sampling: the values at step time `x` of the stage state `y`, each link's
    /// delayed by its own delay.
    fn continuous(&mut self, sys: &ClosedLoop, x: f64, y: &[f64], received: &mut Received) {
        for (tau, which) in &self.plan.groups {
            if *tau == 0.0 {
                sys.pack_agents(y, &mut self.agents);
            } else {
                let h = self.history.as_ref().expect("a delay keeps a history");
                self.scratch.resize(y.len(), 0.0);
                h.at(x - tau, self.dt, &mut self.scratch);
                sys.pack_agents(&self.scratch, &mut self.agents);
            }
            sys.exact_into(&self.agents, which, received);
        }
    }
}

/// Runs `f` on the received values, taken out of the closed loop and put back.
fn with_received<T>(sys: &mut ClosedLoop, f: impl FnOnce(&ClosedLoop, &mut Received) -> T) -> T {
    let mut r = sys
        .take_received()
        .expect("a communicating run sets its received values");
    let out = f(sys, &mut r);
    sys.set_received(Some(r));
    out
}

/// The time loop: RK4 with the received values brought up to date between stages.
fn run_from(
    sys: &mut ClosedLoop,
    links: &mut Links,
    sampler: &mut Sampler<'_>,
    mut y: Vec<f64>,
    opts: &SimOptions,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<Trajectory> {
    let h = opts.dt;
    let len = y.len();
    // the values at step 0: switches, then arrivals (with sampling)
    with_received(sys, |s, r| {
        links.switch(s, 0, r);
        if links.sampled {
            if let Some(hist) = links.history.as_mut() {
                hist.push(0, &y, None);
            }
            links.arrivals(s, 0, &y, r);
        } else {
            links.continuous(s, 0.0, &y, r);
        }
    });
    sampler.first(sys, &y)?;
    let n_steps = opts.n_steps();
    let nf = sys.layout().nf;
    let report_every = (20_000 / nf.max(1)).max(1);
    let (mut k1, mut k2, mut k3, mut k4) = (
        vec![0.0; len],
        vec![0.0; len],
        vec![0.0; len],
        vec![0.0; len],
    );
    let mut stage = vec![0.0; len];
    for step in 1..=n_steps {
        let n = step - 1;
        let x = n as f64;
        // k1 at the step's start: the values there are already in place
        sys.rates(&y, &mut k1);
        if !links.sampled {
            if let Some(hist) = links.history.as_mut() {
                hist.push(n, &y, Some(&k1));
            }
        }
        let mut stage_rates = |kin: &[f64], c: f64, weight: f64, kout: &mut [f64]| {
            super::elementwise(&mut stage, |start, chunk| {
                let (y, kin) = (&y[start..], &kin[start..]);
                for i in 0..chunk.len() {
                    chunk[i] = y[i] + weight * kin[i];
                }
            });
            if !links.sampled {
                with_received(sys, |s, r| links.continuous(s, x + c, &stage, r));
            }
            sys.rates(&stage, kout);
        };
        stage_rates(&k1, 0.5, 0.5 * h, &mut k2);
        stage_rates(&k2, 0.5, 0.5 * h, &mut k3);
        stage_rates(&k3, 1.0, h, &mut k4);
        let mut next = stage;
        super::elementwise(&mut next, |start, chunk| {
            let r = start..start + chunk.len();
            let (y, k1, k2) = (&y[r.clone()], &k1[r.clone()], &k2[r.clone()]);
            let (k3, k4) = (&k3[r.clone()], &k4[r]);
            for i in 0..chunk.len() {
                chunk[i] = y[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        });
        let t = step as f64 * h;
        if next.iter().any(|v| !v.is_finite()) {
            // the suggestion of a stable step is made on the paper's exact values
            sys.set_received(None);
            return Err(sampler.diverged(sys, &next, t));
        }
        if let Some(w) = links.watch.as_mut() {
            w.step((&y, &next), x * h, h);
        }
        stage = std::mem::replace(&mut y, next);
        with_received(sys, |s, r| {
            links.switch(s, step, r);
            if links.sampled {
                if let Some(hist) = links.history.as_mut() {
                    hist.push(step, &y, None);
                }
                links.arrivals(s, step, &y, r);
            } else {
                links.continuous(s, step as f64, &y, r);
            }
        });
        end_of_step(
            sys,
            sampler,
            &y,
            (step, n_steps, t),
            (opts, report_every),
            progress,
        )?;
    }
    progress(Progress {
        step: n_steps,
        total: n_steps,
    });
    Ok(sampler.take())
}
