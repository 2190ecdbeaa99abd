//! Many runs of one formation, leader system and controller: an ensemble of initial
//! conditions (and, optionally, follower models), with the set-up paid once.
//!
//! Member `k` is computed exactly as [`simulate_prepared`] computes the scenario with that
//! member's initial state and models: the same code on the same numbers, in the same order,
//! so its samples are bit-identical to a run of that member alone, whatever the number of
//! threads. Members of formations small enough to step on one thread run side by side, one
//! per thread; larger ones run one after the other, each sharing its steps over the threads
//! as a single run does.

use crate::engine::closed_loop::splits_over_threads;
use crate::engine::prepared::Prepared;
use crate::engine::run_metrics::RunMetrics;
use crate::engine::simulate::{simulate_metrics, simulate_prepared, Progress, SimOptions};
use crate::engine::watch::Reporter;
use crate::error::{CoreError, Result};
use crate::paper::models::{ElModel, FollowerModels};
use crate::paper::scenario::{Initial, Scenario};
use crate::trajectory::Trajectory;
use rayon::prelude::*;

mod stacked;

/// One member of an ensemble: an initial state and, when they differ from the scenario's,
/// the followers' models.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// The member's initial state.
    pub initial: Initial,
    /// The member's follower models (`None`: the scenario's).
    pub models: Option<FollowerModels>,
}

/// What an ensemble keeps of each member.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Keep {
    /// Every sample.
    Samples,
    /// Only the campaign metrics.
    Metrics {
        /// The position error below which a member counts as converged.
        tolerance: f64,
    },
}

/// One member's outcome: its samples (all of them, those up to where it diverged, or none
/// with [`Keep::Metrics`]), its metrics over those samples, and the error that ended it
/// early (`Diverged`, or an input of the member refused), whose `partial` is taken out into
/// `samples`.
#[derive(Debug)]
pub struct MemberRun {
    /// The samples kept.
    pub samples: Trajectory,
    /// The metrics of the samples the run reached (with [`Keep::Metrics`]).
    pub metrics: Option<RunMetrics>,
    /// Why the run ended before `t_final`, if it did.
    pub error: Option<CoreError>,
}

/// The scenario of one member: `sc` with the member's initial state and models, checked as
/// any scenario is.
pub fn member_scenario(sc: &Scenario, member: &Member) -> Result<Scenario> {
    Scenario::new(
        sc.formation.clone(),
        sc.leader.clone(),
        member.models.clone().unwrap_or_else(|| sc.models.clone()),
        sc.controller.clone(),
        member.initial.clone(),
    )
}

/// Runs every member of an ensemble of `sc` with the set-up `prepared` (made for `sc`),
/// reporting the steps done over all members to `reporter`; a member that diverges keeps
/// its samples up to there and does not stop the others. When the reporter is told to stop,
/// the ensemble ends with [`CoreError::Interrupted`] (no member's samples are returned).
pub fn simulate_ensemble(
    sc: &Scenario,
    prepared: &Prepared,
    members: &[Member],
    opts: &SimOptions,
    keep: Keep,
    reporter: &Reporter,
) -> Result<Vec<MemberRun>> {
    prepared.ensure_serves(sc)?;
    if let Keep::Metrics { tolerance } = keep {
        if tolerance.is_nan() {
            return Err(CoreError::invalid("tolerance", "NaN; expected a number"));
        }
    }
    // every member checked before any runs: a bad one is refused, naming it
    let scenarios = members
        .iter()
        .enumerate()
        .map(|(k, m)| member_scenario(sc, m).map_err(|e| e.for_member(k)))
        .collect::<Result<Vec<_>>>()?;
    if let Keep::Samples = keep {
        // the samples of every member are held at once
        let fm = &sc.formation;
        let r: usize = sc.models.iter().map(|m| m.n_params()).sum();
        let per =
            Trajectory::bytes_per_sample(fm.n(), fm.n_followers(), fm.dim(), sc.leader.w(), r);
        let bytes = opts
            .n_samples()
            .saturating_mul(per)
            .saturating_mul(members.len());
        if bytes > opts.max_output_bytes {
            return Err(CoreError::invalid(
                "sample_every",
                format!(
                    "{} members of {} samples of {per} bytes need {:.2} GB, over the budget \
                     of {:.2} GB; raise sample_every, keep the metrics only, or run fewer \
                     members at a time",
                    members.len(),
                    opts.n_samples(),
                    bytes as f64 / 1e9,
                    opts.max_output_bytes as f64 / 1e9
                ),
            ));
        }
        crate::memory::ensure_available("sample_every", bytes)?;
    }
    let total = opts.n_steps().saturating_mul(members.len());
    let one = |member_sc: &Scenario| run_member(member_sc, prepared, opts, keep, reporter, total);
    let nf = sc.formation.n_followers();
    let per_stack = stacked::members_per_stack(nf);
    let runs: Vec<MemberRun> = if splits_over_threads(nf) {
        scenarios.iter().map(one).collect()
    } else if per_stack > 1 && scenarios.len() > 1 {
        // a block of members stepped together per task; the stacks differ in how long they
        // run (diverging members stop early), so rayon's stealing balances them
        let stacks: Vec<Vec<MemberRun>> = scenarios
            .par_chunks(per_stack)
            .with_max_len(1)
            .map(|stack| {
                stacked::run_stack(stack, prepared, opts, keep, reporter, total)
                    .unwrap_or_else(|| stack.iter().map(one).collect())
            })
            .collect();
        stacks.into_iter().flatten().collect()
    } else {
        // one member per task, balanced as the stacks are
        scenarios.par_iter().with_max_len(1).map(one).collect()
    };
    if reporter.stopping()
        || runs
            .iter()
            .any(|r| matches!(r.error, Some(CoreError::Interrupted { .. })))
    {
        return Err(CoreError::Interrupted {
            time: f64::NAN,
            partial: Box::default(),
        });
    }
    Ok(runs)
}

fn run_member(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    keep: Keep,
    reporter: &Reporter,
    total: usize,
) -> MemberRun {
    if reporter.stopping() {
        return MemberRun {
            samples: Trajectory::default(),
            metrics: None,
            error: Some(CoreError::Interrupted {
                time: 0.0,
                partial: Box::default(),
            }),
        };
    }
    let mut reported = 0;
    let mut progress = |p: Progress| {
        let go = reporter.advance(p.step - reported, total);
        reported = p.step;
        go
    };
    let (outcome, metrics) = match keep {
        Keep::Samples => (simulate_prepared(sc, prepared, opts, &mut progress), None),
        Keep::Metrics { tolerance } => {
            let mut m = RunMetrics::new(tolerance);
            let out = simulate_metrics(sc, prepared, opts, &mut m, &mut progress);
            (out, Some(m))
        }
    };
    // a member that stopped early still counts its steps as done
    reporter.advance(opts.n_steps().saturating_sub(reported), total);
    member_run(outcome, metrics)
}

/// A member's outcome as the ensemble keeps it: a divergence's samples taken out of the
/// error into `samples`.
fn member_run(outcome: Result<Trajectory>, metrics: Option<RunMetrics>) -> MemberRun {
    match outcome {
        Ok(samples) => MemberRun {
            samples,
            metrics,
            error: None,
        },
        Err(CoreError::Diverged {
            time,
            follower,
            suggested_dt,
            partial,
        }) => MemberRun {
            samples: *partial,
            metrics,
            error: Some(CoreError::Diverged {
                time,
                follower,
                suggested_dt,
                partial: Box::default(),
            }),
        },
        Err(e) => MemberRun {
            samples: Trajectory::default(),
            metrics,
            error: Some(e),
        },
    }
}
