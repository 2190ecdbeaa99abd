//! Fixed-step RK4 simulation of the closed loop with sampling, Lyapunov functions and
//! divergence detection.

use crate::engine::closed_loop::ClosedLoop;
pub use crate::engine::options::{
    step_count, SimOptions, V2Along, DEFAULT_MAX_OUTPUT_BYTES, V2_CHEAP_FOLLOWERS,
};
use crate::engine::prepared::Prepared;
use crate::engine::run_metrics::RunMetrics;
use crate::engine::sampler::Sampler;
pub use crate::engine::stability::suggested_step;
use crate::error::{CoreError, Result};
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;

/// What a progress callback is told; it returns `false` to stop the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: usize,
    /// Steps in all.
    pub total: usize,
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

/// What a fixed-step time loop does at the end of step `step` of `n_steps` (time `t`, state
/// `y`): records the sample when one is due, and every `report_every` steps reports progress,
/// ending the run with [`CoreError::Interrupted`] when asked to stop.
pub(crate) fn end_of_step(
    sys: &mut ClosedLoop,
    sampler: &mut Sampler<'_>,
    y: &[f64],
    (step, n_steps, t): (usize, usize, f64),
    (opts, report_every): (&SimOptions, usize),
    progress: &mut dyn FnMut(Progress) -> bool,
) -> Result<()> {
    if step % opts.sample_every == 0 || step == n_steps {
        sampler.sample(sys, y, t)?;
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
    Ok(())
}
