//! What every run of one scenario shares, computed once: the Riccati solution, the target
//! for the scenario's leader positions and, only when a run asks for `V2`, its eigenbasis.
//!
//! All three depend on the formation, the leader system and the observer gain alone (the
//! target also on the leaders' initial positions), never on the followers' initial state or
//! models, so one [`Prepared`] serves every member of an ensemble and every later run of
//! the same scenario object.

use crate::analysis::energy::V2;
use crate::error::{CoreError, Result};
use crate::paper::scenario::Scenario;
use crate::paper::target::{target_followers, SolverOptions};
use nalgebra::DMatrix;
use std::borrow::Cow;
use std::sync::{Arc, Mutex, OnceLock};

/// The set-up of a scenario's runs.
#[derive(Debug)]
pub struct Prepared {
    /// The Riccati solution `P` of the leader system.
    p: DMatrix<f64>,
    /// `P` row-major, as [`crate::engine::closed_loop::ClosedLoop::new`] reads it.
    p_flat: Vec<f64>,
    /// Leader positions the stored target belongs to, and that target (`n_f x d`).
    leader_positions: Vec<f64>,
    target: Vec<f64>,
    /// `V2`'s eigenbasis, built by the first run that evaluates `V2` (`None` inside when
    /// `V2` is not defined or too large). The mutex makes two runs asking at once build it
    /// once; the lock is never held during a run.
    v2: OnceLock<Option<Arc<V2>>>,
    v2_build: Mutex<()>,
    /// What the set-up was computed for: a run of another scenario must not use it.
    formation: usize,
    observer_gain: f64,
    leader: crate::paper::leader::LeaderSystem,
}

impl Prepared {
    /// Solves the Riccati equation and the target of `sc`.
    pub fn new(sc: &Scenario) -> Result<Self> {
        let riccati = sc.leader.riccati()?;
        let p = riccati.p;
        let w = p.nrows();
        let p_flat = (0..w * w).map(|i| p[(i / w, i % w)]).collect();
        let target = target_followers(
            &sc.formation,
            &sc.initial.leader_positions,
            &SolverOptions::for_target(),
        )?;
        if sc.formation.n_followers() >= crate::engine::heap::TRIM_FOLLOWERS {
            // the target solve's freed work vectors, before a run's buffers come on top
            crate::engine::heap::return_freed_memory();
        }
        Ok(Prepared {
            p,
            p_flat,
            leader_positions: sc.initial.leader_positions.clone(),
            target,
            v2: OnceLock::new(),
            v2_build: Mutex::new(()),
            formation: Arc::as_ptr(&sc.formation) as usize,
            observer_gain: sc.controller.observer_gain(),
            leader: sc.leader.clone(),
        })
    }

    /// Refuses a scenario this set-up was not made for (another formation object, leader
    /// system or observer gain): its numbers would be silently wrong.
    pub fn ensure_serves(&self, sc: &Scenario) -> Result<()> {
        if Arc::as_ptr(&sc.formation) as usize != self.formation
            || sc.controller.observer_gain() != self.observer_gain
            || sc.leader != self.leader
        {
            return Err(CoreError::invalid(
                "scenario",
                "the prepared set-up belongs to another formation, leader system or observer \
                 gain",
            ));
        }
        Ok(())
    }

    /// The Riccati solution `P`.
    pub fn p(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// `P`, row-major.
    pub fn p_flat(&self) -> &[f64] {
        &self.p_flat
    }

    /// The followers' target `q*_f(0)` for `leader_positions`: the stored one when they are
    /// the scenario's, else solved now (a member whose leaders start elsewhere).
    pub fn target_for(&self, sc: &Scenario) -> Result<Cow<'_, [f64]>> {
        if sc.initial.leader_positions == self.leader_positions {
            return Ok(Cow::Borrowed(&self.target));
        }
        Ok(Cow::Owned(target_followers(
            &sc.formation,
            &sc.initial.leader_positions,
            &SolverOptions::for_target(),
        )?))
    }

    /// `V2`'s evaluator, built on first use; `None` when `V2` is not defined for this
    /// scenario (`S_f` not Hurwitz) or the formation is too large for its eigenbasis.
    pub fn v2(&self, sc: &Scenario) -> Result<Option<Arc<V2>>> {
        if let Some(v) = self.v2.get() {
            return Ok(v.clone());
        }
        let _guard = self
            .v2_build
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(v) = self.v2.get() {
            return Ok(v.clone());
        }
        let built = V2::new(sc, &self.p)?.map(Arc::new);
        // only this thread sets it, under the lock
        let _ = self.v2.set(built.clone());
        Ok(built)
    }
}
