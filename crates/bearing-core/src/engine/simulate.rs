//! Fixed-step RK4 simulation of the closed loop with sampling, Lyapunov functions and
//! divergence detection.

use crate::analysis::energy::V2_FOLLOWER_LIMIT;
use crate::engine::closed_loop::ClosedLoop;
use crate::engine::prepared::Prepared;
use crate::engine::run_metrics::RunMetrics;
use crate::engine::sampler::Sampler;
use crate::error::{CoreError, Result};
use crate::paper::models::ElModel;
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;
use nalgebra::DMatrix;

/// RK4's stability region reaches about 2.78 along the negative real axis and 2.83 along
/// the imaginary axis; a margin below both.
pub(crate) const RK4_STABILITY_RADIUS: f64 = 2.5;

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
    metrics: Option<&mut RunMetrics>,
) -> Result<Trajectory> {
    opts.check()?;
    prepared.ensure_serves(sc)?;
    let keep = metrics.as_ref().map(|m| m.tolerance());
    let mut sys = ClosedLoop::new(sc, prepared.p_flat());
    let y0 = sys.initial_state(sc)?;
    let mut sampler = Sampler::new(sc, prepared, opts, keep)?;
    let outcome = run_from(sc, &mut sys, &mut sampler, y0, opts, progress);
    if let (Some(m), Some(folded)) = (metrics, sampler.metrics()) {
        *m = folded;
    }
    outcome
}

/// The time loop of one run from its initial state `y`, recording into `sampler`.
fn run_from(
    sc: &Scenario,
    sys: &mut ClosedLoop,
    sampler: &mut Sampler<'_>,
    mut y: Vec<f64>,
    opts: &SimOptions,
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<Trajectory> {
    sampler.first(sys, &y)?;
    let nf = sc.formation.n_followers();
    let n_steps = opts.n_steps();
    let report_every = (20_000 / nf.max(1)).max(1);
    let mut next = vec![0.0; y.len()];
    for step in 1..=n_steps {
        let t = step as f64 * opts.dt;
        if !sys.step_into(&y, &mut next, opts.dt) {
            return Err(sampler.diverged(sys, &next, t));
        }
        std::mem::swap(&mut y, &mut next);
        if step % opts.sample_every == 0 || step == n_steps {
            sampler.sample(sys, &y, t)?;
        }
        if step % report_every == 0
            && !progress(Progress {
                step,
                total: n_steps,
            })
        {
            return Err(CoreError::Interrupted {
                time: t,
                partial: Box::new(sampler.take()),
            });
        }
    }
    progress(Progress {
        step: n_steps,
        total: n_steps,
    });
    Ok(sampler.take())
}
