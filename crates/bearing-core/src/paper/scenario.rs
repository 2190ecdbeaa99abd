//! A complete problem: formation, leader system, follower models, gains and initial state.

use crate::error::{CoreError, Result};
use crate::limits::{MAX_DIM, MAX_LEADER_STATE, MAX_PARAMS, MAX_REGRESSOR};
use crate::paper::control::Controller;
use crate::paper::formation::Formation;
use crate::paper::leader::LeaderSystem;
use crate::paper::models::{ElModel, FollowerModels};
use std::sync::Arc;

/// Followers' initial velocities, given directly or through the sliding variable
/// `s_i(0) = qd_i(0) - zeta_i(0)`.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialVelocity {
    /// `qd_f(0)`, row-major `n_f x d`.
    Velocities(Vec<f64>),
    /// `s_f(0)`, row-major `n_f x d`; `qd_i(0) = s_i(0) + zeta_i(0)`.
    Sliding(Vec<f64>),
}

/// Observer initial state, given directly or as the error `eta_hat_i(0) - eta(0)`.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialObserver {
    /// `eta_hat_f(0)`, row-major `n_f x w`.
    EtaHat(Vec<f64>),
    /// `eta_tilde_f(0)`, row-major `n_f x w`.
    EtaTilde(Vec<f64>),
}

/// Parameter estimates, given directly or as the error `theta_hat_i(0) - theta_i`.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialParameters {
    /// `theta_hat_i(0)` for every follower.
    ThetaHat(Vec<Vec<f64>>),
    /// `theta_tilde_i(0)` for every follower.
    ThetaTilde(Vec<Vec<f64>>),
}

/// The initial condition of the closed loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Initial {
    /// Leaders' positions, row-major `n_l x d` (leaders ascending).
    pub leader_positions: Vec<f64>,
    /// Followers' positions, row-major `n_f x d` (followers ascending).
    pub follower_positions: Vec<f64>,
    /// Followers' velocities or sliding variables.
    pub velocity: InitialVelocity,
    /// Observer states.
    pub observer: InitialObserver,
    /// Parameter estimates.
    pub parameters: InitialParameters,
}

/// A complete, checked problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The formation, shared (a large formation is not copied when a scenario is built from
    /// one that Python also holds).
    pub formation: Arc<Formation>,
    /// The leader system.
    pub leader: LeaderSystem,
    /// Follower `i`'s model at `models[i]` (followers ascending), stored once when shared.
    pub models: FollowerModels,
    /// The gains.
    pub controller: Controller,
    /// The initial condition.
    pub initial: Initial,
}

fn check_array(field: &str, values: &[f64], rows: usize, cols: usize, what: &str) -> Result<()> {
    if values.len() != rows * cols {
        return Err(CoreError::invalid(
            field,
            format!(
                "{} values; expected shape ({rows}, {cols}) ({what})",
                values.len()
            ),
        ));
    }
    if let Some(k) = values.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::invalid(
            format!("{field}[{}]", k / cols.max(1)),
            "entry is not finite",
        ));
    }
    Ok(())
}

impl Scenario {
    /// Assembles a scenario and checks that every part fits every other.
    pub fn new(
        formation: impl Into<Arc<Formation>>,
        leader: LeaderSystem,
        models: impl Into<FollowerModels>,
        controller: Controller,
        initial: Initial,
    ) -> Result<Self> {
        let models = models.into();
        let formation = formation.into();
        let d = formation.dim();
        let (nf, nl, w) = (formation.n_followers(), formation.n_leaders(), leader.w());
        if d > MAX_DIM {
            return Err(CoreError::invalid(
                "formation",
                format!("dimension {d} exceeds the supported maximum {MAX_DIM}"),
            ));
        }
        if w > MAX_LEADER_STATE {
            return Err(CoreError::invalid(
                "leader.S",
                format!(
                    "leader-system dimension {w} exceeds the supported maximum {MAX_LEADER_STATE}"
                ),
            ));
        }
        // The engine addresses a neighbour by the offset of its record in a u32: half the
        // index traffic of usize.
        let record = crate::limits::record_len(d, w);
        let max_agents = u32::MAX as usize / record;
        if nf + nl > max_agents {
            return Err(CoreError::invalid(
                "formation",
                format!(
                    "{} agents exceed the supported maximum {max_agents} in dimension {d} \
                     with a leader system of dimension {w}",
                    nf + nl,
                ),
            ));
        }
        if leader.dim() != d {
            return Err(CoreError::invalid(
                "leader.F",
                format!(
                    "F has {} rows; the formation is in dimension {d}",
                    leader.dim()
                ),
            ));
        }
        if models.len() != nf {
            return Err(CoreError::invalid(
                "models",
                format!("{} models for {nf} followers", models.len()),
            ));
        }
        // each stored model once: a shared one is checked once, not once per follower
        for (i, m) in models.stored().iter().enumerate() {
            if m.n_params() > MAX_PARAMS || m.n_params() * m.dim() > MAX_REGRESSOR {
                return Err(CoreError::invalid(
                    format!("models[{i}]"),
                    format!(
                        "{} parameters exceed the supported maximum {MAX_PARAMS}",
                        m.n_params()
                    ),
                ));
            }
            if m.dim() != d {
                return Err(CoreError::invalid(
                    format!("models[{i}]"),
                    format!(
                        "{} model of follower {} has dimension {}; the formation is in \
                         dimension {d}",
                        m.kind(),
                        formation.followers()[i],
                        m.dim()
                    ),
                ));
            }
        }
        for (name, count) in [
            ("controller.k_s", controller.k_s().len()),
            ("controller.k_theta", controller.k_theta().len()),
        ] {
            if count != 1 && count != nf {
                return Err(CoreError::invalid(
                    name,
                    format!("{count} gains for {nf} followers; expected 1 (shared) or {nf}"),
                ));
            }
        }
        for i in 0..nf {
            let (ks, kt) = (controller.k_s_of(i), controller.k_theta_of(i));
            if ks.nrows() != d {
                return Err(CoreError::invalid(
                    format!("controller.k_s[{i}]"),
                    format!(
                        "shape ({}, {}); expected ({d}, {d})",
                        ks.nrows(),
                        ks.ncols()
                    ),
                ));
            }
            let r = models[i].n_params();
            if kt.nrows() != r {
                return Err(CoreError::invalid(
                    format!("controller.k_theta[{i}]"),
                    format!(
                        "shape ({}, {}); follower {}'s model has {r} parameters",
                        kt.nrows(),
                        kt.ncols(),
                        formation.followers()[i]
                    ),
                ));
            }
        }
        check_array(
            "initial.leader_positions",
            &initial.leader_positions,
            nl,
            d,
            "leaders x d",
        )?;
        check_array(
            "initial.follower_positions",
            &initial.follower_positions,
            nf,
            d,
            "followers x d",
        )?;
        match &initial.velocity {
            InitialVelocity::Velocities(v) => {
                check_array("initial.follower_velocities", v, nf, d, "followers x d")?
            }
            InitialVelocity::Sliding(v) => check_array("initial.s", v, nf, d, "followers x d")?,
        }
        match &initial.observer {
            InitialObserver::EtaHat(v) => {
                check_array("initial.eta_hat", v, nf, w, "followers x w")?
            }
            InitialObserver::EtaTilde(v) => {
                check_array("initial.eta_tilde", v, nf, w, "followers x w")?
            }
        }
        let (name, list) = match &initial.parameters {
            InitialParameters::ThetaHat(v) => ("initial.theta_hat", v),
            InitialParameters::ThetaTilde(v) => ("initial.theta_tilde", v),
        };
        if list.len() != nf {
            return Err(CoreError::invalid(
                name,
                format!("{} vectors for {nf} followers", list.len()),
            ));
        }
        for (i, v) in list.iter().enumerate() {
            check_array(
                &format!("{name}[{i}]"),
                v,
                1,
                models[i].n_params(),
                "parameters",
            )?;
        }
        Ok(Scenario {
            formation,
            leader,
            models,
            controller,
            initial,
        })
    }

    /// Initial parameter estimates `theta_hat_i(0)`.
    pub fn theta_hat0(&self) -> Vec<Vec<f64>> {
        match &self.initial.parameters {
            InitialParameters::ThetaHat(v) => v.clone(),
            InitialParameters::ThetaTilde(v) => v
                .iter()
                .zip(&self.models)
                .map(|(t, m)| t.iter().zip(m.theta()).map(|(a, b)| a + b).collect())
                .collect(),
        }
    }

    /// Initial observer states `eta_hat_i(0)`, row-major `n_f x w`.
    pub fn eta_hat0(&self) -> Vec<f64> {
        match &self.initial.observer {
            InitialObserver::EtaHat(v) => v.clone(),
            InitialObserver::EtaTilde(v) => {
                let eta0 = self.leader.eta0();
                v.chunks(eta0.len())
                    .flat_map(|c| c.iter().zip(eta0.iter()).map(|(a, b)| a + b))
                    .collect()
            }
        }
    }
}
