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
use crate::limits::MAX_REGRESSOR;

/// What every Euler-Lagrange model provides. Matrices are written row-major into `out`.
pub trait ElModel {
    /// Configuration dimension `d`.
    fn dim(&self) -> usize;
    /// The true parameter vector `theta` (length `r`).
    fn theta(&self) -> &[f64];
    /// `Some(r)` when every model of this type has `r` parameters: lets the hot loop index
    /// parameters with a compile-time stride.
    const PARAMS: Option<usize> = None;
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
    /// `Y theta_hat` (`d` values) into `y_theta` and `Y^T s` (`r` values) into `yt_s` for
    /// the regressor `Y(q, qd, zeta, zeta_dot)`: the two products the adaptive law needs.
    /// Models override it to form `Y` in a buffer of their own size, so that after inlining
    /// its structural zeros cost nothing.
    #[inline(always)]
    fn regressor_products(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        zeta: &[f64],
        zeta_dot: &[f64],
        theta_hat: &[f64],
        s: &[f64],
        y_theta: &mut [f64],
        yt_s: &mut [f64],
    ) {
        let mut y = [0.0; MAX_REGRESSOR];
        let y = &mut y[..zeta.len() * theta_hat.len()];
        self.regressor_with(terms, q, qdot, zeta, zeta_dot, y);
        regressor_times(y, theta_hat, s, y_theta, yt_s);
    }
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
    /// `inf_q lambda_min(M(q))`, the `m_i` of the paper's Remark 3 (exact for these models).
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
    fn regressor_products(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        zeta: &[f64],
        zeta_dot: &[f64],
        theta_hat: &[f64],
        s: &[f64],
        y_theta: &mut [f64],
        yt_s: &mut [f64],
    ) {
        dispatch!(self, m => m.regressor_products(
            terms, q, qdot, zeta, zeta_dot, theta_hat, s, y_theta, yt_s
        ))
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

/// `Y theta` into `y_theta` and `Y^T s` into `yt_s` for a row-major `d x r` regressor `y`.
#[inline(always)]
pub(crate) fn regressor_times(
    y: &[f64],
    theta: &[f64],
    s: &[f64],
    y_theta: &mut [f64],
    yt_s: &mut [f64],
) {
    let r = theta.len();
    yt_s.fill(0.0);
    for ((row, yt), sp) in y.chunks_exact(r).zip(y_theta.iter_mut()).zip(s) {
        *yt = row.iter().zip(theta).map(|(a, b)| a * b).sum();
        for (acc, v) in yt_s.iter_mut().zip(row) {
            *acc += v * sp;
        }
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
