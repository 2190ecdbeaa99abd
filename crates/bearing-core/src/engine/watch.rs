//! A simulation run on the thread pool while the calling thread watches it.
//!
//! An RK4 step of a large formation is shared by the threads of the rayon pool, which join
//! it through a scope. Called from a thread outside the pool, every such scope is handed to
//! the pool and the caller sleeps until it is done: two thread wake-ups per step, a cost
//! comparable to the step itself for formations just above the parallel threshold.
//! Called from a worker, the scope starts at once and its helper is taken by a worker that
//! is still spinning. So the time loop of a parallel run goes to the pool as one job, and
//! the calling thread, which may be the one a host program needs for its own work (Python's
//! main thread, the only one that sees Ctrl-C), wakes at a fixed interval to report
//! progress and ask whether to stop.

use crate::engine::closed_loop::splits_over_threads;
use crate::engine::communication::{simulate_communicating, Communication};
use crate::engine::dense_run::{simulate_dense, DenseOptions, DenseRun};
use crate::engine::dopri5::StepCounts;
use crate::engine::events::Event;
use crate::engine::prepared::Prepared;
use crate::engine::simulate::{simulate_prepared, Progress, SimOptions};
use crate::error::Result;
use crate::paper::scenario::Scenario;
use crate::trajectory::Trajectory;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Whether [`simulate_watched`] runs the time loop on the pool: when the stages are split
/// over threads at all.
pub fn runs_on_pool(sc: &Scenario) -> bool {
    splits_over_threads(sc.formation.n_followers())
}

/// What a job on the pool tells the watching thread, from any number of its threads.
#[derive(Debug, Default)]
pub struct Reporter {
    latest: Mutex<Option<Progress>>,
    done: AtomicUsize,
    stop: AtomicBool,
}

impl Reporter {
    /// Records the latest progress; `false` once the watcher has asked to stop.
    pub fn report(&self, p: Progress) -> bool {
        *self.latest.lock().unwrap_or_else(|e| e.into_inner()) = Some(p);
        !self.stop.load(Ordering::Relaxed)
    }

    /// Adds `steps` to a count shared by the job's threads (of `total` in all) and records
    /// it as the latest progress; `false` once the watcher has asked to stop.
    pub fn advance(&self, steps: usize, total: usize) -> bool {
        let step = self.done.fetch_add(steps, Ordering::Relaxed) + steps;
        let mut latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        // threads finish their reports in any order: the count only grows
        if latest.is_none_or(|p| p.step < step) {
            *latest = Some(Progress { step, total });
        }
        drop(latest);
        !self.stop.load(Ordering::Relaxed)
    }

    /// Whether the watcher has asked to stop.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Runs `job` on the rayon pool as one job while the calling thread wakes every `every` to
/// pass the latest progress the job reported to `watch` (and once at the end); `watch`
/// returns `false` to ask the job to stop, which [`Reporter::report`] then tells it.
pub fn watched<T: Send>(
    every: Duration,
    watch: &mut dyn FnMut(Progress) -> bool,
    job: impl FnOnce(&Reporter) -> T + Send,
) -> T {
    let reporter = Reporter::default();
    let (done_tx, done_rx) = channel::<()>();
    let mut outcome = None;
    rayon::in_place_scope(|scope| {
        let (reporter, outcome) = (&reporter, &mut outcome);
        scope.spawn(move |_| {
            *outcome = Some(job(reporter));
            // The receiver outlives this job (it waits in the same scope).
            let _ = done_tx.send(());
        });
        loop {
            match done_rx.recv_timeout(every) {
                Ok(()) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {
                    let p = *reporter.latest.lock().unwrap_or_else(|e| e.into_inner());
                    if let Some(p) = p {
                        if !watch(p) {
                            reporter.stop.store(true, Ordering::Relaxed);
                        }
                    }
                }
            }
        }
    });
    if let Some(p) = *reporter.latest.lock().unwrap_or_else(|e| e.into_inner()) {
        // the final report (the job's last call has step == total)
        watch(p);
    }
    // A panic in the job is resumed by the scope before this point.
    outcome.expect("the spawned job stores its outcome before the scope ends")
}

/// [`simulate_prepared`] with `watch` called on the calling thread at most every `every`
/// with the latest progress (and once at the end); `watch` returns `false` to stop the run,
/// which then ends with [`crate::CoreError::Interrupted`] as with [`simulate_prepared`]'s own
/// callback. Results are bit-identical to [`simulate_prepared`]'s: only where the loop runs
/// changes.
pub fn simulate_watched(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    every: Duration,
    watch: &mut dyn FnMut(Progress) -> bool,
) -> Result<Trajectory> {
    throttled(sc, every, watch, |progress| {
        simulate_prepared(sc, prepared, opts, progress)
    })
}

/// [`simulate_dense`] watched like [`simulate_watched`]; a plain run (RK4 at its own sample
/// times, no event) is [`simulate_watched`]'s, bit for bit.
pub fn simulate_dense_watched(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    dense: &DenseOptions,
    every: Duration,
    watch: &mut dyn FnMut(Progress) -> bool,
) -> Result<DenseRun> {
    if dense.is_plain() {
        let trajectory = simulate_watched(sc, prepared, opts, every, watch)?;
        let steps = opts.n_steps();
        return Ok(DenseRun {
            trajectory,
            events: Vec::new(),
            counts: StepCounts {
                accepted: steps,
                rejected: 0,
                rhs_evaluations: 4 * steps,
            },
            terminated_by: None,
        });
    }
    throttled(sc, every, watch, |progress| {
        simulate_dense(sc, prepared, opts, dense, progress)
    })
}

/// [`simulate_communicating`] watched like [`simulate_watched`].
pub fn simulate_communicating_watched(
    sc: &Scenario,
    prepared: &Prepared,
    opts: &SimOptions,
    comm: &Communication,
    events: &[Event],
    every: Duration,
    watch: &mut dyn FnMut(Progress) -> bool,
) -> Result<DenseRun> {
    throttled(sc, every, watch, |progress| {
        simulate_communicating(sc, prepared, opts, comm, events, None, progress)
    })
}

/// Runs `job` (a run of `sc` reporting to the progress callback it is given) with `watch`
/// called on this thread at most every `every`: on the pool's threads when the run's steps
/// are split over them, here otherwise.
fn throttled<T: Send>(
    sc: &Scenario,
    every: Duration,
    watch: &mut dyn FnMut(Progress) -> bool,
    job: impl FnOnce(&mut dyn FnMut(Progress) -> bool) -> Result<T> + Send,
) -> Result<T> {
    if !runs_on_pool(sc) {
        let mut last = Instant::now();
        return job(&mut |p| {
            if last.elapsed() < every && p.step < p.total {
                return true;
            }
            last = Instant::now();
            watch(p)
        });
    }
    watched(every, watch, |reporter| job(&mut |p| reporter.report(p)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::simulate::simulate;
    use crate::problems::planar_lattice;
    use crate::testing::pool;

    #[test]
    fn the_watched_run_equals_the_plain_one_bit_for_bit() {
        // 23 x 23: 527 followers, above PARALLEL_FOLLOWERS, so the loop goes to the pool
        let sc = planar_lattice(23, 23, 3).expect("lattice");
        let opts = SimOptions::new(6e-5, 1e-5, 3);
        let plain = simulate(&sc, &opts, &mut |_| true).expect("plain");
        let mut calls = Vec::new();
        let watched = pool(2).install(|| {
            assert!(runs_on_pool(&sc));
            simulate_watched(
                &sc,
                &Prepared::new(&sc).expect("set-up"),
                &opts,
                Duration::from_millis(1),
                &mut |p| {
                    calls.push(p);
                    true
                },
            )
        });
        assert_eq!(watched.expect("watched"), plain);
        // the last report is the end of the run
        let last = calls.last().expect("at least the final report");
        assert_eq!((last.step, last.total), (6, 6));
    }

    #[test]
    fn a_watcher_returning_false_interrupts_the_run_with_its_samples() {
        let sc = planar_lattice(23, 23, 3).expect("lattice");
        // long enough that the watcher is asked before the end
        let opts = SimOptions::new(1.0, 1e-5, 10_000);
        let out = pool(2).install(|| {
            simulate_watched(
                &sc,
                &Prepared::new(&sc).expect("set-up"),
                &opts,
                Duration::from_millis(1),
                &mut |_| false,
            )
        });
        match out {
            Err(crate::CoreError::Interrupted { time, partial }) => {
                assert!(time < 1.0, "stopped at {time}");
                assert!(!partial.t.is_empty(), "keeps the samples so far");
            }
            other => panic!("expected Interrupted, got {other:?}"),
        }
    }
}
