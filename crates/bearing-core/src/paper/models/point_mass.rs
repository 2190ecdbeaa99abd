//! A point mass with linear damping in any dimension: the simplest Euler-Lagrange agent.

use super::{check_damping, ElModel, ModelKind, RegressorArgs};
use crate::error::{CoreError, Result};
use crate::limits::MAX_DIM;

/// `M = m I`, `C = 0`, `D = c I` in dimension `d`; `theta = (m, c)` and
/// `Y = [zeta_dot, qd]` (`d x 2`).
#[derive(Debug, Clone, PartialEq)]
pub struct PointMass {
    dim: usize,
    theta: [f64; 2],
}

impl PointMass {
    /// Builds a point mass of mass `mass > 0` and damping `damping >= 0` in `R^dim`.
    pub fn new(dim: usize, mass: f64, damping: f64) -> Result<Self> {
        if !(1..=MAX_DIM).contains(&dim) {
            return Err(CoreError::invalid(
                "dim",
                format!("dimension {dim}; expected 1 <= dim <= {MAX_DIM} (the engine's limit)"),
            ));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(CoreError::invalid(
                "mass",
                format!("mass {mass}; expected a finite positive number (Property 2.1)"),
            ));
        }
        if !damping.is_finite() {
            return Err(CoreError::invalid("damping", "damping is not finite"));
        }
        check_damping(damping, 1).map_err(|_| {
            CoreError::invalid(
                "damping",
                format!("damping {damping} is negative; expected >= 0"),
            )
        })?;
        Ok(PointMass {
            dim,
            theta: [mass, damping],
        })
    }
}

impl ElModel for PointMass {
    const PARAMS: Option<usize> = Some(2);
    fn dim(&self) -> usize {
        self.dim
    }
    fn theta(&self) -> &[f64] {
        &self.theta
    }
    fn inertia(&self, _q: &[f64], out: &mut [f64]) {
        diagonal(self.dim, self.theta[0], out);
    }
    fn inertia_rate(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn coriolis(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn damping(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        diagonal(self.dim, self.theta[1], out);
    }
    #[inline]
    fn regressor(&self, x: RegressorArgs<'_>, out: &mut [f64]) {
        let (qdot, zeta_dot) = (x.qdot, x.zeta_dot);
        for k in 0..self.dim {
            out[2 * k] = zeta_dot[k];
            out[2 * k + 1] = qdot[k];
        }
    }
    #[inline(always)]
    fn regressor_products(
        &self,
        x: RegressorArgs<'_>,
        theta_hat: &[f64],
        s: &[f64],
        y_theta: &mut [f64],
        yt_s: &mut [f64],
    ) {
        let (qdot, zeta_dot) = (x.qdot, x.zeta_dot);
        // Y = [zeta_dot, qd] row by row: Y theta = m zeta_dot + c qd, Y^T s = (zeta_dot.s, qd.s).
        let (m, c) = (theta_hat[0], theta_hat[1]);
        let (mut zs, mut vs) = (0.0, 0.0);
        for (((yt, zd), v), sp) in y_theta.iter_mut().zip(zeta_dot).zip(qdot).zip(s) {
            *yt = zd * m + v * c;
            zs += zd * sp;
            vs += v * sp;
        }
        yt_s[0] = zs;
        yt_s[1] = vs;
    }
    #[inline]
    fn acceleration_with(
        &self,
        _terms: [f64; 2],
        _q: &[f64],
        qdot: &[f64],
        tau: &[f64],
        out: &mut [f64],
    ) {
        let inv_m = 1.0 / self.theta[0];
        for k in 0..self.dim {
            out[k] = (tau[k] - self.theta[1] * qdot[k]) * inv_m;
        }
    }
    fn inertia_lower_bound(&self) -> f64 {
        self.theta[0]
    }
}

impl ModelKind for PointMass {
    const KIND: &'static str = "point_mass";
    /// `theta = (mass, damping)` in dimension `dim`.
    fn from_theta(dim: usize, theta: &[f64]) -> Result<Self> {
        if theta.len() != 2 {
            return Err(CoreError::invalid(
                "theta",
                format!(
                    "{} values; a point mass has theta = (mass, damping)",
                    theta.len()
                ),
            ));
        }
        PointMass::new(dim, theta[0], theta[1])
    }
}

fn diagonal(dim: usize, value: f64, out: &mut [f64]) {
    out.fill(0.0);
    for k in 0..dim {
        out[k * dim + k] = value;
    }
}
