//! The seed's planar inertia with the Coriolis matrix derived from its Christoffel symbols,
//! so that every Euler-Lagrange property holds.

use super::{check_damping, check_planar_inertia, check_theta, ElModel, ModelKind, RegressorArgs};
use crate::error::Result;

/// Default parameters `(a, b, d_1, m_2, d_2)`, the seed's values.
pub const CONSISTENT_THETA: [f64; 5] = [2.35, 0.16, 0.3, 0.1, 0.5];

/// Planar model (d = 2) with `theta = (a, b, d_1, m_2, d_2)`:
///
/// `M = [[a + b cos q_2, 0], [0, m_2]]`, `D = diag(d_1, d_2)` and the Christoffel Coriolis
/// matrix `C = (b/2) sin q_2 [[-qd_2, -qd_1], [qd_1, 0]]`, for which `dM/dt - 2C` is
/// skew-symmetric.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsistentPlanar {
    theta: [f64; 5],
}

impl ConsistentPlanar {
    /// Builds the model; `theta = (a, b, d_1, m_2, d_2)`.
    pub fn new(theta: &[f64]) -> Result<Self> {
        check_theta(theta, 5, "ConsistentPlanar")?;
        check_planar_inertia(theta[0], theta[1], theta[3], [0, 1, 3])?;
        check_damping(theta[2], 2)?;
        check_damping(theta[4], 4)?;
        let mut t = [0.0; 5];
        t.copy_from_slice(theta);
        Ok(ConsistentPlanar { theta: t })
    }
}

impl Default for ConsistentPlanar {
    fn default() -> Self {
        ConsistentPlanar {
            theta: CONSISTENT_THETA,
        }
    }
}

impl ElModel for ConsistentPlanar {
    const PARAMS: Option<usize> = Some(5);
    fn dim(&self) -> usize {
        2
    }
    fn theta(&self) -> &[f64] {
        &self.theta
    }
    fn inertia(&self, q: &[f64], out: &mut [f64]) {
        let [a, b, _, m2, _] = self.theta;
        out.copy_from_slice(&[a + b * q[1].cos(), 0.0, 0.0, m2]);
    }
    fn inertia_rate(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
        let b = self.theta[1];
        out.copy_from_slice(&[-b * q[1].sin() * qdot[1], 0.0, 0.0, 0.0]);
    }
    fn coriolis(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
        let h = 0.5 * self.theta[1] * q[1].sin();
        out.copy_from_slice(&[-h * qdot[1], -h * qdot[0], h * qdot[0], 0.0]);
    }
    fn damping(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&[self.theta[2], 0.0, 0.0, self.theta[4]]);
    }
    #[inline]
    fn configuration_terms(&self, q: &[f64]) -> [f64; 2] {
        let (s, c) = crate::trig::sin_cos(q[1]);
        [s, c]
    }
    #[inline]
    fn regressor(&self, x: RegressorArgs<'_>, out: &mut [f64]) {
        let RegressorArgs {
            terms,
            qdot,
            zeta,
            zeta_dot,
            ..
        } = x;
        let [s, c] = terms;
        let h = 0.5 * s;
        out.copy_from_slice(&[
            zeta_dot[0],
            c * zeta_dot[0] - h * (qdot[1] * zeta[0] + qdot[0] * zeta[1]),
            qdot[0],
            0.0,
            0.0,
            0.0,
            h * qdot[0] * zeta[0],
            0.0,
            zeta_dot[1],
            qdot[1],
        ]);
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
        let RegressorArgs {
            terms,
            qdot,
            zeta,
            zeta_dot,
            ..
        } = x;
        // The non-zero entries of `regressor` alone (structural zeros are not folded
        // by the compiler): row 1 holds columns 0-2, row 2 columns 1, 3 and 4.
        let [sn, c] = terms;
        let h = 0.5 * sn;
        let (y00, y01, y02) = (
            zeta_dot[0],
            c * zeta_dot[0] - h * (qdot[1] * zeta[0] + qdot[0] * zeta[1]),
            qdot[0],
        );
        let (y11, y13, y14) = (h * qdot[0] * zeta[0], zeta_dot[1], qdot[1]);
        let (th, yt_s) = (&theta_hat[..5], &mut yt_s[..5]);
        y_theta[0] = y00 * th[0] + y01 * th[1] + y02 * th[2];
        y_theta[1] = y11 * th[1] + y13 * th[3] + y14 * th[4];
        yt_s[0] = y00 * s[0];
        yt_s[1] = y01 * s[0] + y11 * s[1];
        yt_s[2] = y02 * s[0];
        yt_s[3] = y13 * s[1];
        yt_s[4] = y14 * s[1];
    }
    #[inline]
    fn acceleration_with(
        &self,
        terms: [f64; 2],
        _q: &[f64],
        qdot: &[f64],
        tau: &[f64],
        out: &mut [f64],
    ) {
        let [a, b, d1, m2, d2] = self.theta;
        let [s, c] = terms;
        let h = 0.5 * b * s;
        let cq0 = -2.0 * h * qdot[0] * qdot[1];
        let cq1 = h * qdot[0] * qdot[0];
        out[0] = (tau[0] - cq0 - d1 * qdot[0]) / (a + b * c);
        out[1] = (tau[1] - cq1 - d2 * qdot[1]) / m2;
    }
    fn inertia_lower_bound(&self) -> f64 {
        (self.theta[0] - self.theta[1].abs()).min(self.theta[3])
    }
}

impl ModelKind for ConsistentPlanar {
    const KIND: &'static str = "consistent_planar";
    /// `theta` as [`ConsistentPlanar::new`] reads it; the dimension is not read (the model is planar
    /// and the scenario refuses it in any other dimension, naming the follower).
    fn from_theta(_dim: usize, theta: &[f64]) -> Result<Self> {
        ConsistentPlanar::new(theta)
    }
}
