//! Fixed-step RK4 simulation of the closed loop with sampling, Lyapunov functions and
//! divergence detection.

use crate::analysis::energy::{V1, V2, V2_FOLLOWER_LIMIT};
use crate::distance::min_pairwise_distance;
use crate::engine::closed_loop::{ClosedLoop, Layout};
use crate::engine::integrate::jacobian_spectral_radius;
use crate::engine::prepared::Prepared;
use crate::engine::run_metrics::RunMetrics;
use crate::error::{CoreError, Result};
use crate::paper::models::ElModel;
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;
use nalgebra::DMatrix;
use std::sync::Arc;

/// RK4's stability region reaches about 2.78 along the negative real axis and 2.83 along
/// the imaginary axis; a margin below both.
const RK4_STABILITY_RADIUS: f64 = 2.5;

/// Default bound on the memory the samples may take: 8 GiB.
pub const DEFAULT_MAX_OUTPUT_BYTES: usize = 8 << 30;

/// Number of RK4 steps of `dt` that reach `t_final`: `ceil(t_final / dt)`, forgiving the
/// rounding of `t_final / dt` (`0.3 / 0.1` is `2.9999999999999996`, three steps, not four).
/// The one definition, which the Python settings read too.
pub fn step_count(t_final: f64, dt: f64) -> usize {
    (t_final / dt - 1e-9).ceil().max(0.0) as usize
}

/// How to run a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Final time (`>= 0`).
    pub t_final: f64,
    /// Step size (`> 0`).
    pub dt: f64,
    /// Record every `sample_every`-th step (`>= 1`); the last step is always recorded.
    pub sample_every: usize,
    /// Refuse runs whose samples would take more memory than this.
    pub max_output_bytes: usize,
    /// Whether `V2` is evaluated at every sample (NaN where it is not).
    pub v2: V2Along,
}

/// Whether a run evaluates the observer's Lyapunov function `V2` at its samples. `V2` needs
/// the eigenbasis of `L_ff` (`n_f^2` memory, a dense eigen-decomposition at set-up) and
/// `n_f^2 w` work per sample, so it is evaluated by default only for small formations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum V2Along {
    /// Up to [`V2_CHEAP_FOLLOWERS`] followers.
    WhereCheap,
    /// Always; refused above [`V2_FOLLOWER_LIMIT`] followers.
    Always,
    /// Never.
    Never,
}

/// Up to this many followers `V2` costs at most about what an RK4 step does per sample
/// (`n_f^2 w` against roughly `2400 n_f` operations), and its eigenbasis a few ms.
pub const V2_CHEAP_FOLLOWERS: usize = 64;

impl V2Along {
    /// Whether a run of `n_followers` followers evaluates `V2`.
    pub fn evaluates(self, n_followers: usize) -> Result<bool> {
        match self {
            V2Along::WhereCheap => Ok(n_followers <= V2_CHEAP_FOLLOWERS),
            V2Along::Never => Ok(false),
            V2Along::Always if n_followers > V2_FOLLOWER_LIMIT => Err(CoreError::invalid(
                "diagnostics",
                format!(
                    "V2 is evaluated along a run of at most {V2_FOLLOWER_LIMIT} followers \
                     (its eigenbasis takes n_f^2 memory); this formation has {n_followers}"
                ),
            )),
            V2Along::Always => Ok(true),
        }
    }
}

impl SimOptions {
    /// Options with the default memory bound.
    pub fn new(t_final: f64, dt: f64, sample_every: usize) -> Self {
        SimOptions {
            t_final,
            dt,
            sample_every,
            max_output_bytes: DEFAULT_MAX_OUTPUT_BYTES,
            v2: V2Along::WhereCheap,
        }
    }

    /// Number of RK4 steps: [`step_count`].
    pub fn n_steps(&self) -> usize {
        step_count(self.t_final, self.dt)
    }

    /// Number of samples including the initial state.
    pub fn n_samples(&self) -> usize {
        let n = self.n_steps();
        n / self.sample_every + 1 + usize::from(n % self.sample_every != 0)
    }

    fn check(&self) -> Result<()> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(CoreError::invalid(
                "dt",
                format!("{}; expected a finite dt > 0", self.dt),
            ));
        }
        if !(self.t_final.is_finite() && self.t_final >= 0.0) {
            return Err(CoreError::invalid(
                "t_final",
                format!("{}; expected a finite t_final >= 0", self.t_final),
            ));
        }
        if self.sample_every < 1 {
            return Err(CoreError::invalid("sample_every", "0; expected >= 1"));
        }
        if self.t_final / self.dt > 1e12 {
            return Err(CoreError::invalid(
                "dt",
                format!(
                    "t_final / dt = {:.3e} steps; expected at most 1e12",
                    self.t_final / self.dt
                ),
            ));
        }
        Ok(())
    }
}

/// What a progress callback is told; it returns `false` to stop the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: usize,
    /// Steps in all.
    pub total: usize,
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

/// A step size estimated to keep RK4 stable: RK4's real stability interval is about 2.78,
/// divided by the fastest rate of the linear part of the closed loop (formation, observer,
/// sliding-variable damping, leader system).
pub fn suggested_step(sc: &Scenario, p: &DMatrix<f64>) -> f64 {
    let fm = &sc.formation;
    let max_degree = fm.adjacency().iter().map(|a| a.len()).max().unwrap_or(1) as f64;
    // Gershgorin: lambda_max(B_ff), lambda_max(L_ff) <= 2 max degree.
    let formation_rate = 2.0 * max_degree;
    let lf = p * sc.leader.f().transpose() * sc.leader.f();
    let observer_rate =
        sc.controller.observer_gain() * 2.0 * max_degree * lf.norm() + sc.leader.s().norm();
    let sliding_rate = sc
        .models
        .iter()
        .enumerate()
        .map(|(i, m)| sc.controller.k_s_of(i).norm() / m.inertia_lower_bound())
        .fold(0.0, f64::max);
    RK4_STABILITY_RADIUS
        / formation_rate
            .max(observer_rate)
            .max(sliding_rate)
            .max(1e-12)
}

/// Simulates the closed loop with fixed-step RK4. `progress` is called every few thousand
/// follower-steps and may return `false` to stop (the run then ends with
/// [`CoreError::Interrupted`], keeping the samples).
pub fn simulate(
    sc: &Scenario,
    opts: &SimOptions,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<Trajectory> {
    opts.check()?;
    simulate_prepared(sc, &Prepared::new(sc)?, opts, progress)
}

/// [`simulate`] with the set-up of `prepared` (made for `sc`, or for a scenario that differs
/// from it only in the followers' initial state and models): later runs of one scenario,
/// and the members of an ensemble, pay for the Riccati solution, the target and `V2`'s
/// eigenbasis once. Bit-identical to [`simulate`].
pub fn simulate_prepared(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<Trajectory> {
    run(sc, prepared, opts, progress, None)
}

/// [`simulate_prepared`] keeping only the campaign metrics: every sample is folded into
/// `metrics` and dropped, so a run of any length takes constant memory. The trajectory
/// returned (and the one of an error) holds no samples.
pub fn simulate_metrics(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    metrics: &mut RunMetrics,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<Trajectory> {
    run(sc, prepared, opts, progress, Some(metrics))
}

fn run(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    progress: &mut dyn FnMut(Progress) -> bool,
    mut metrics: Option<&mut RunMetrics>,
) -> Result<Trajectory> {
    opts.check()?;
    prepared.ensure_serves(sc)?;
    let fm = &sc.formation;
    let (n, d, nf, w) = (fm.n(), fm.dim(), fm.n_followers(), sc.leader.w());
    let r_total: usize = sc.models.iter().map(|m| m.n_params()).sum();
    // with metrics only, one sample is held at a time
    let k = if metrics.is_some() {
        1
    } else {
        opts.n_samples()
    };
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
    // memory, ulimit -v, the cgroup): refused now, not aborted at the allocation or killed
    // when the pages are touched.
    crate::memory::ensure_available("sample_every", k.saturating_mul(per))?;
    let p = prepared.p();
    let target0 = prepared.target_for(sc)?.into_owned();
    let v2 = if opts.v2.evaluates(nf)? {
        prepared.v2(sc)?
    } else {
        None
    };
    let mut sys = ClosedLoop::new(sc, prepared.p_flat());
    let mut y = sys.initial_state(sc)?;
    let mut rec = Recorder {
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
    record(&mut traj, &mut rec, &mut sys, sc, &y, 0.0);
    if let Some(slot) = traj.last_sample_non_finite() {
        // nothing has run yet: the initial state is too large for float64's outputs
        return Err(CoreError::invalid(
            "initial",
            format!(
                "the outputs at t = 0 (tau, s, the position error, V1 or the least distance) \
                 of follower {} are not finite: the initial state's magnitudes overflow \
                 float64",
                sc.formation.followers()[slot.min(nf.saturating_sub(1))]
            ),
        ));
    }
    let mut keep = |traj: &mut Trajectory| {
        if let Some(m) = metrics.as_deref_mut() {
            m.fold(traj);
            traj.truncate(0);
        }
    };
    keep(&mut traj);
    let n_steps = opts.n_steps();
    let report_every = (20_000 / nf.max(1)).max(1);
    let mut next = vec![0.0; y.len()];
    let layout = sys.layout();
    for step in 1..=n_steps {
        let t = step as f64 * opts.dt;
        if !sys.step_into(&y, &mut next, opts.dt) {
            let bad = next.iter().position(|v| !v.is_finite()).unwrap_or(0);
            let follower = follower_of(&layout, sc, bad);
            // The last finite state is usually already blowing up, its Jacobian meaningless;
            // the initial state's stiffness is the one a stable step must resolve.
            // Rebuilt rather than kept: a copy of the initial state for the rare diverging run
            // would be one more state vector, the size of the run's whole state, held through every run.
            let y0 = sys.initial_state(sc)?;
            let rho = jacobian_spectral_radius(&mut sys, &y0, 60);
            let by_jacobian = if rho.is_finite() && rho > 0.0 {
                RK4_STABILITY_RADIUS / rho
            } else {
                f64::INFINITY
            };
            return Err(CoreError::Diverged {
                time: t,
                follower,
                suggested_dt: by_jacobian.min(suggested_step(sc, p)).min(0.5 * opts.dt),
                partial: Box::new(traj),
            });
        }
        std::mem::swap(&mut y, &mut next);
        if step % opts.sample_every == 0 || step == n_steps {
            record(&mut traj, &mut rec, &mut sys, sc, &y, t);
            if let Some(slot) = traj.last_sample_non_finite() {
                return Err(non_finite_outputs(sc, p, opts, t, slot, traj));
            }
            keep(&mut traj);
        }
        if step % report_every == 0
            && !progress(Progress {
                step,
                total: n_steps,
            })
        {
            return Err(CoreError::Interrupted {
                time: t,
                partial: Box::new(traj),
            });
        }
    }
    progress(Progress {
        step: n_steps,
        total: n_steps,
    });
    Ok(traj)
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
