//! What a run records at its samples: the outputs of the state (positions, targets, errors,
//! the least distance, `V1`, `V2`), every sample kept or folded into the campaign metrics,
//! and the errors a run ends with when its state or outputs stop being finite.

use crate::analysis::energy::{V1, V2};
use crate::distance::min_pairwise_distance;
use crate::engine::closed_loop::{ClosedLoop, Layout};
use crate::engine::integrate::jacobian_spectral_radius;
use crate::engine::options::SimOptions;
use crate::engine::prepared::Prepared;
use crate::engine::run_metrics::RunMetrics;
use crate::engine::stability::{suggested_step, RK4_STABILITY_RADIUS};
use crate::error::{CoreError, Result};
use crate::paper::models::ElModel;
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;
use nalgebra::DMatrix;
use std::sync::Arc;

/// One run's recording: its samples (all of them, or one at a time folded into metrics)
/// and what it needs to evaluate them.
pub(crate) struct Sampler<'a> {
    sc: &'a Scenario,
    p: &'a DMatrix<f64>,
    opts: &'a SimOptions,
    rec: Recorder,
    traj: Trajectory,
    metrics: Option<RunMetrics>,
}

impl<'a> Sampler<'a> {
    /// The recording of a run of `sc` with `opts`, keeping every sample, or with
    /// `metrics = Some(tolerance)` only the campaign metrics. Refuses samples that would not
    /// fit the memory budget or the memory available, before anything is allocated.
    pub(crate) fn new(
        sc: &'a Scenario,
        prepared: &'a Prepared,
        opts: &'a SimOptions,
        metrics: Option<f64>,
    ) -> Result<Self> {
        Self::with_samples(sc, prepared, opts, metrics, opts.n_samples())
    }

    /// [`Sampler::new`] for a run of `samples` samples at times of its own (output times
    /// given, or an event that ends the run).
    pub(crate) fn with_samples(
        sc: &'a Scenario,
        prepared: &'a Prepared,
        opts: &'a SimOptions,
        metrics: Option<f64>,
        samples: usize,
    ) -> Result<Self> {
        let fm = &sc.formation;
        let (n, d, nf, w) = (fm.n(), fm.dim(), fm.n_followers(), sc.leader.w());
        let r_total: usize = sc.models.iter().map(|m| m.n_params()).sum();
        // with metrics only, one sample is held at a time
        let k = if metrics.is_some() { 1 } else { samples };
        let per = Trajectory::bytes_per_sample(n, nf, d, w, r_total);
        if k.saturating_mul(per) > opts.max_output_bytes {
            return Err(CoreError::invalid(
                "sample_every",
                format!(
                    "{k} samples of {per} bytes need {:.2} GB, over the budget of {:.2} GB; \
                     raise sample_every or the memory budget",
                    (k as f64) * (per as f64) / 1e9,
                    opts.max_output_bytes as f64 / 1e9
                ),
            ));
        }
        // Within the budget, the samples must also fit in what the process can get (free
        // memory, ulimit -v, the cgroup): refused now, not aborted at the allocation or
        // killed when the pages are touched.
        crate::memory::ensure_available("sample_every", k.saturating_mul(per))?;
        let target0 = prepared.target_for(sc)?.into_owned();
        let v2 = if opts.v2.evaluates(nf)? {
            prepared.v2(sc)?
        } else {
            None
        };
        let rec = Recorder {
            v1: V1::new(sc),
            v2,
            target0,
            order: Vec::with_capacity(n),
            leader_buf: vec![0.0; fm.n_leaders() * d],
            eta_tilde: Vec::new(),
        };
        let mut traj = Trajectory {
            n,
            dim: d,
            n_followers: nf,
            w,
            n_params: sc.models.iter().map(|m| m.n_params()).collect(),
            ..Default::default()
        };
        reserve(&mut traj, k, n, nf, d, w, r_total)?;
        Ok(Sampler {
            sc,
            p: prepared.p(),
            opts,
            rec,
            traj,
            metrics: metrics.map(RunMetrics::new),
        })
    }

    /// Records the initial state; an initial state whose outputs overflow is refused as
    /// input (nothing has run yet).
    pub(crate) fn first(&mut self, sys: &mut ClosedLoop, y: &[f64]) -> Result<()> {
        record(&mut self.traj, &mut self.rec, sys, self.sc, y, 0.0);
        if let Some(slot) = self.traj.last_sample_non_finite() {
            let nf = self.sc.formation.n_followers();
            return Err(CoreError::invalid(
                "initial",
                format!(
                    "the outputs at t = 0 (tau, s, the position error, V1 or the least \
                     distance) of follower {} are not finite: the initial state's magnitudes \
                     overflow float64",
                    self.sc.formation.followers()[slot.min(nf.saturating_sub(1))]
                ),
            ));
        }
        self.keep();
        Ok(())
    }

    /// Records the state `y` at time `t`; outputs that overflow a still finite state end
    /// the run as a divergence, keeping the samples before this one.
    pub(crate) fn sample(&mut self, sys: &mut ClosedLoop, y: &[f64], t: f64) -> Result<()> {
        record(&mut self.traj, &mut self.rec, sys, self.sc, y, t);
        if let Some(slot) = self.traj.last_sample_non_finite() {
            let traj = std::mem::take(&mut self.traj);
            return Err(non_finite_outputs(
                self.sc, self.p, self.opts, t, slot, traj,
            ));
        }
        self.keep();
        Ok(())
    }

    /// The divergence of a run whose step to time `t` gave the non-finite state `next`.
    pub(crate) fn diverged(&mut self, sys: &mut ClosedLoop, next: &[f64], t: f64) -> CoreError {
        let sc = self.sc;
        let bad = next.iter().position(|v| !v.is_finite()).unwrap_or(0);
        let follower = follower_of(&sys.layout(), sc, bad);
        // The last finite state is usually already blowing up, its Jacobian meaningless;
        // the initial state's stiffness is the one a stable step must resolve. Rebuilt
        // rather than kept: a copy of the initial state for the rare diverging run would be
        // one more state vector, the size of the run's whole state, held through every run.
        let by_jacobian = match sys.initial_state(sc) {
            Ok(y0) => {
                let rho = jacobian_spectral_radius(sys, &y0, 60);
                if rho.is_finite() && rho > 0.0 {
                    RK4_STABILITY_RADIUS / rho
                } else {
                    f64::INFINITY
                }
            }
            Err(e) => return e,
        };
        CoreError::Diverged {
            time: t,
            follower,
            suggested_dt: by_jacobian
                .min(suggested_step(sc, self.p))
                .min(0.5 * self.opts.dt),
            partial: Box::new(std::mem::take(&mut self.traj)),
        }
    }

    /// Drops the initial sample, once checked, from a run whose output times start later.
    pub(crate) fn forget_first(&mut self) {
        if self.metrics.is_none() {
            self.traj.truncate(0);
        }
    }

    /// The time of the last sample kept.
    pub(crate) fn last_time(&self) -> Option<f64> {
        self.traj.t.last().copied()
    }

    /// The samples kept so far (none with metrics only), taken out.
    pub(crate) fn take(&mut self) -> Trajectory {
        std::mem::take(&mut self.traj)
    }

    /// The metrics folded so far, with metrics only.
    pub(crate) fn metrics(&self) -> Option<RunMetrics> {
        self.metrics
    }

    /// With metrics only, folds the sample just recorded in and drops it.
    fn keep(&mut self) {
        if let Some(m) = self.metrics.as_mut() {
            m.fold(&self.traj);
            self.traj.truncate(0);
        }
    }
}

/// Everything a run needs besides the state, prepared once.
struct Recorder {
    v1: V1,
    v2: Option<Arc<V2>>,
    target0: Vec<f64>,
    order: Vec<usize>,
    leader_buf: Vec<f64>,
    /// `eta_hat_f - 1 (x) eta`, sized only when `V2` is evaluated.
    eta_tilde: Vec<f64>,
}

fn record(
    traj: &mut Trajectory,
    rec: &mut Recorder,
    sys: &mut ClosedLoop,
    sc: &Scenario,
    y: &[f64],
    t: f64,
) {
    let l: Layout = sys.layout();
    let (d, w, nf) = (l.d, l.w, l.nf);
    let fm = &sc.formation;
    let n = fm.n();
    sys.leader_positions(y, &mut rec.leader_buf);
    let diag = sys.diagnostics(y);
    let eta = &y[l.eta..l.eta + w];
    let mut vc = vec![0.0; d];
    for p in 0..d {
        vc[p] = (0..w).map(|c| sc.leader.f()[(p, c)] * eta[c]).sum();
    }
    traj.t.push(t);
    let base = traj.q.len();
    traj.q.resize(base + n * d, 0.0);
    traj.qdot.resize(base + n * d, 0.0);
    traj.target.resize(base + n * d, 0.0);
    let delta = &y[l.delta..l.delta + d];
    for (k, &a) in fm.leaders().iter().enumerate() {
        let lp = &rec.leader_buf[k * d..(k + 1) * d];
        traj.q[base + a * d..base + (a + 1) * d].copy_from_slice(lp);
        traj.target[base + a * d..base + (a + 1) * d].copy_from_slice(lp);
        traj.qdot[base + a * d..base + (a + 1) * d].copy_from_slice(&vc);
    }
    for (i, &a) in fm.followers().iter().enumerate() {
        let qi = &y[l.q + i * d..l.q + (i + 1) * d];
        traj.q[base + a * d..base + (a + 1) * d].copy_from_slice(qi);
        traj.qdot[base + a * d..base + (a + 1) * d]
            .copy_from_slice(&y[l.qd + i * d..l.qd + (i + 1) * d]);
        for p in 0..d {
            // The target translates rigidly with the leaders: q*_f(t) = q*_f(0) + delta(t).
            traj.target[base + a * d + p] = rec.target0[i * d + p] + delta[p];
        }
        let target = &traj.target[base + a * d..base + (a + 1) * d];
        let (error, _) = crate::distance::difference_norm(qi, target);
        traj.position_error.push(error);
    }
    traj.min_distance.push(min_pairwise_distance(
        &traj.q[base..base + n * d],
        d,
        &mut rec.order,
    ));
    traj.eta.extend_from_slice(eta);
    let eh = &y[l.eta_hat..l.eta_hat + nf * w];
    traj.eta_hat.extend_from_slice(eh);
    traj.s.extend_from_slice(&diag.s);
    traj.tau.extend_from_slice(&diag.tau);
    let th = &y[l.theta_hat..l.len];
    traj.theta_hat.extend_from_slice(th);
    let qf = &y[l.q..l.q + nf * d];
    traj.v1.push(rec.v1.evaluate(&sc.models, qf, &diag.s, th));
    let v2 = match rec.v2.as_deref() {
        Some(v2) => {
            rec.eta_tilde.resize(nf * w, 0.0);
            for i in 0..nf {
                for a in 0..w {
                    rec.eta_tilde[i * w + a] = eh[i * w + a] - eta[a];
                }
            }
            v2.evaluate(&rec.eta_tilde)
        }
        None => f64::NAN,
    };
    traj.v2.push(v2);
}

/// A state still finite whose outputs are not (`tau`, `s`, the target, the position error,
/// the least distance or `V1` overflowing): the run has diverged as far as anything it reports
/// goes, and stops like one whose state overflowed, keeping the samples before this one.
fn non_finite_outputs(
    sc: &Scenario,
    p: &DMatrix<f64>,
    opts: &SimOptions,
    time: f64,
    slot: usize,
    mut traj: Trajectory,
) -> CoreError {
    traj.truncate(traj.len() - 1);
    let followers = sc.formation.followers();
    CoreError::Diverged {
        time,
        follower: followers[slot.min(followers.len() - 1)],
        suggested_dt: suggested_step(sc, p).min(0.5 * opts.dt),
        partial: Box::new(traj),
    }
}

/// Reserves every sample buffer for `k` samples, fallibly: an allocation that fails is
/// [`CoreError::OutOfMemory`] naming `sample_every` (the knob that shrinks it).
fn reserve(
    traj: &mut Trajectory,
    k: usize,
    n: usize,
    nf: usize,
    d: usize,
    w: usize,
    r: usize,
) -> Result<()> {
    // the total was compared with the available memory once, before the set-up
    use crate::memory::try_reserve_checked as try_reserve;
    let field = "sample_every";
    let per = |x: usize| k.saturating_mul(x);
    try_reserve(&mut traj.t, k, field)?;
    try_reserve(&mut traj.q, per(n * d), field)?;
    try_reserve(&mut traj.qdot, per(n * d), field)?;
    try_reserve(&mut traj.target, per(n * d), field)?;
    try_reserve(&mut traj.eta, per(w), field)?;
    try_reserve(&mut traj.eta_hat, per(nf * w), field)?;
    try_reserve(&mut traj.s, per(nf * d), field)?;
    try_reserve(&mut traj.tau, per(nf * d), field)?;
    try_reserve(&mut traj.theta_hat, per(r), field)?;
    try_reserve(&mut traj.position_error, per(nf), field)?;
    try_reserve(&mut traj.min_distance, k, field)?;
    try_reserve(&mut traj.v1, k, field)?;
    try_reserve(&mut traj.v2, k, field)
}

/// The follower (user numbering) owning entry `index` of the state; the leader system's
/// entries are attributed to the first follower, whose observer they drive.
fn follower_of(l: &Layout, sc: &Scenario, index: usize) -> usize {
    let followers = sc.formation.followers();
    let slot = if index < l.q {
        0
    } else if index < l.qd {
        (index - l.q) / l.d
    } else if index < l.eta_hat {
        (index - l.qd) / l.d
    } else if index < l.theta_hat {
        (index - l.eta_hat) / l.w
    } else {
        let off = index - l.theta_hat;
        let mut acc = 0;
        let mut slot = 0;
        for (i, m) in sc.models.iter().enumerate() {
            acc += m.n_params();
            if off < acc {
                slot = i;
                break;
            }
        }
        slot
    };
    followers[slot]
}
