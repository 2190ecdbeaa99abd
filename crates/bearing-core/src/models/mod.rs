//! Euler-Lagrange follower models `M(q) qdd + C(q, qd) qd + D qd = tau` with their linear
//! parameterisation `Y(q, qd, zeta, zeta_dot) theta = M zeta_dot + C zeta + D qd`.

mod consistent_planar;
mod point_mass;
pub mod properties;
mod seed_planar;

pub use consistent_planar::ConsistentPlanar;
pub use point_mass::PointMass;
pub use seed_planar::SeedPlanar;

use crate::error::{CoreError, Result};

/// What every Euler-Lagrange model provides. Matrices are written row-major into `out`.
pub trait ElModel {
    /// Configuration dimension `d`.
    fn dim(&self) -> usize;
    /// The true parameter vector `theta` (length `r`).
    fn theta(&self) -> &[f64];
    /// Number of parameters `r`.
    fn n_params(&self) -> usize {
        self.theta().len()
    }
    /// Inertia matrix `M(q)` (`d x d`).
    fn inertia(&self, q: &[f64], out: &mut [f64]);
    /// Time derivative `dM/dt = sum_k (dM/dq_k) qd_k` (`d x d`).
    fn inertia_rate(&self, q: &[f64], qdot: &[f64], out: &mut [f64]);
    /// Coriolis and centripetal matrix `C(q, qd)` (`d x d`).
    fn coriolis(&self, q: &[f64], qdot: &[f64], out: &mut [f64]);
    /// Damping matrix `D(q)` (`d x d`).
    fn damping(&self, q: &[f64], out: &mut [f64]);
    /// Terms of the configuration that the regressor and the dynamics share, computed once
    /// per evaluation (`sin q_2`, `cos q_2` for the planar models; unused otherwise).
    #[inline(always)]
    fn configuration_terms(&self, _q: &[f64]) -> [f64; 2] {
        [0.0; 2]
    }
    /// [`ElModel::regressor`] given [`ElModel::configuration_terms`] of `q`.
    fn regressor_with(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        zeta: &[f64],
        zeta_dot: &[f64],
        out: &mut [f64],
    );
    /// [`ElModel::acceleration`] given [`ElModel::configuration_terms`] of `q`.
    fn acceleration_with(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        tau: &[f64],
        out: &mut [f64],
    );
    /// Regressor `Y(q, qd, zeta, zeta_dot)` (`d x r`).
    #[inline(always)]
    fn regressor(&self, q: &[f64], qdot: &[f64], zeta: &[f64], zeta_dot: &[f64], out: &mut [f64]) {
        self.regressor_with(self.configuration_terms(q), q, qdot, zeta, zeta_dot, out)
    }
    /// Acceleration of the true model, `qdd = M^{-1} (tau - C qd - D qd)`.
    #[inline(always)]
    fn acceleration(&self, q: &[f64], qdot: &[f64], tau: &[f64], out: &mut [f64]) {
        self.acceleration_with(self.configuration_terms(q), q, qdot, tau, out)
    }
    /// `inf_q lambda_min(M(q))`, the `m_i` of the paper's Remark 1 (exact for these models).
    fn inertia_lower_bound(&self) -> f64;
}

/// One follower's model. An enum rather than a trait object so that the hot loop dispatches
/// with a predictable branch and models can be cloned and compared.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    /// The seed's planar model, exactly as printed.
    SeedPlanar(SeedPlanar),
    /// The planar model with the Coriolis matrix from the Christoffel symbols of `M`.
    ConsistentPlanar(ConsistentPlanar),
    /// A point mass in any dimension.
    PointMass(PointMass),
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            Model::SeedPlanar($m) => $e,
            Model::ConsistentPlanar($m) => $e,
            Model::PointMass($m) => $e,
        }
    };
}

impl Model {
    /// A short name of the model kind (`seed_planar`, `consistent_planar`, `point_mass`).
    pub fn kind(&self) -> &'static str {
        match self {
            Model::SeedPlanar(_) => "seed_planar",
            Model::ConsistentPlanar(_) => "consistent_planar",
            Model::PointMass(_) => "point_mass",
        }
    }

    /// Builds a model from its kind name, dimension and parameters.
    pub fn from_kind(kind: &str, dim: usize, theta: &[f64]) -> Result<Self> {
        match kind {
            "seed_planar" => Ok(Model::SeedPlanar(SeedPlanar::new(theta)?)),
            "consistent_planar" => Ok(Model::ConsistentPlanar(ConsistentPlanar::new(theta)?)),
            "point_mass" => {
                if theta.len() != 2 {
                    return Err(CoreError::invalid(
                        "theta",
                        format!(
                            "{} values; a point mass has theta = (mass, damping)",
                            theta.len()
                        ),
                    ));
                }
                Ok(Model::PointMass(PointMass::new(dim, theta[0], theta[1])?))
            }
            other => Err(CoreError::invalid(
                "kind",
                format!(
                    "unknown model kind {other:?}; expected seed_planar, consistent_planar or \
                     point_mass"
                ),
            )),
        }
    }
}

impl ElModel for Model {
    fn dim(&self) -> usize {
        dispatch!(self, m => m.dim())
    }
    fn theta(&self) -> &[f64] {
        dispatch!(self, m => m.theta())
    }
    fn inertia(&self, q: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.inertia(q, out))
    }
    fn inertia_rate(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.inertia_rate(q, qdot, out))
    }
    fn coriolis(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.coriolis(q, qdot, out))
    }
    fn damping(&self, q: &[f64], out: &mut [f64]) {
        dispatch!(self, m => m.damping(q, out))
    }
    #[inline(always)]
    fn configuration_terms(&self, q: &[f64]) -> [f64; 2] {
        dispatch!(self, m => m.configuration_terms(q))
    }
    #[inline(always)]
    fn regressor_with(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        zeta: &[f64],
        zeta_dot: &[f64],
        out: &mut [f64],
    ) {
        dispatch!(self, m => m.regressor_with(terms, q, qdot, zeta, zeta_dot, out))
    }
    #[inline(always)]
    fn acceleration_with(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        tau: &[f64],
        out: &mut [f64],
    ) {
        dispatch!(self, m => m.acceleration_with(terms, q, qdot, tau, out))
    }
    fn inertia_lower_bound(&self) -> f64 {
        dispatch!(self, m => m.inertia_lower_bound())
    }
}

/// Checks that `theta` has `expected` finite entries.
pub(crate) fn check_theta(theta: &[f64], expected: usize, model: &str) -> Result<()> {
    if theta.len() != expected {
        return Err(CoreError::invalid(
            "theta",
            format!("{} values; {model} has {expected} parameters", theta.len()),
        ));
    }
    if let Some(k) = theta.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::invalid(
            format!("theta[{k}]"),
            "parameter is not finite",
        ));
    }
    Ok(())
}

/// The planar inertia `M = diag(a + b cos q_2, m_2)` shared by both planar models, with the
/// checks of Property 2.1 over all configurations.
pub(crate) fn check_planar_inertia(a: f64, b: f64, m2: f64, idx: [usize; 3]) -> Result<()> {
    if a - b.abs() <= 0.0 {
        return Err(CoreError::invalid(
            format!("theta[{}]", idx[0]),
            format!(
                "a = {a} and b = {b} give M_11 = a + b cos(q_2) <= 0 at some configuration \
                 (Property 2.1 needs a > |b|)"
            ),
        ));
    }
    if m2 <= 0.0 {
        return Err(CoreError::invalid(
            format!("theta[{}]", idx[2]),
            format!("m2 = {m2}; the inertia M_22 must be positive (Property 2.1)"),
        ));
    }
    Ok(())
}

/// Damping must be non-negative: a negative one would be an energy source, not a model.
pub(crate) fn check_damping(value: f64, idx: usize) -> Result<()> {
    if value < 0.0 {
        return Err(CoreError::invalid(
            format!("theta[{idx}]"),
            format!("damping {value} is negative; expected >= 0"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
