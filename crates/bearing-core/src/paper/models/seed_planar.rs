//! The seed paper's planar model, with `M`, `C`, `D` exactly as printed in its example.

use super::{check_damping, check_planar_inertia, check_theta, ElModel, ModelKind, RegressorArgs};
use crate::error::Result;

/// The seed's default parameters, in the seed's order.
pub const SEED_THETA: [f64; 8] = [2.35, 0.16, -0.16, -0.08, 0.3, 0.1, 0.08, 0.5];

/// The example model of the seed (d = 2), `theta = (a, b, c_11, c_12, d_1, m_2, c_21, d_2)`:
///
/// `M = [[a + b cos q_2, 0], [0, m_2]]`,
/// `C = [[c_11 sin q_2 qd_2, c_12 sin q_2 qd_1], [c_21 sin q_2 qd_1, 0]]`,
/// `D = diag(d_1, d_2)`.
///
/// With the printed values `C_11 = -0.16 sin q_2 qd_2` is twice what the Christoffel symbols
/// of `M` give, so `dM/dt - 2C` is not skew-symmetric (Property 2.3 fails). The regressor is
/// the printed one with `zeta` in the Coriolis columns where the seed prints `zeta_dot`
/// (as printed, Property 2.2 fails for every non-trivial `zeta`); see docs/seed-errata.md.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedPlanar {
    theta: [f64; 8],
}

impl SeedPlanar {
    /// Builds the model; `theta` in the seed's order (8 values).
    pub fn new(theta: &[f64]) -> Result<Self> {
        check_theta(theta, 8, "SeedPlanar")?;
        check_planar_inertia(theta[0], theta[1], theta[5], [0, 1, 5])?;
        check_damping(theta[4], 4)?;
        check_damping(theta[7], 7)?;
        let mut t = [0.0; 8];
        t.copy_from_slice(theta);
        Ok(SeedPlanar { theta: t })
    }
}

impl Default for SeedPlanar {
    fn default() -> Self {
        SeedPlanar { theta: SEED_THETA }
    }
}

impl ElModel for SeedPlanar {
    const PARAMS: Option<usize> = Some(8);
    fn dim(&self) -> usize {
        2
    }
    fn theta(&self) -> &[f64] {
        &self.theta
    }
    fn inertia(&self, q: &[f64], out: &mut [f64]) {
        let [a, b, _, _, _, m2, _, _] = self.theta;
        out.copy_from_slice(&[a + b * q[1].cos(), 0.0, 0.0, m2]);
    }
    fn inertia_rate(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
        let b = self.theta[1];
        out.copy_from_slice(&[-b * q[1].sin() * qdot[1], 0.0, 0.0, 0.0]);
    }
    fn coriolis(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
        let [_, _, c11, c12, _, _, c21, _] = self.theta;
        let s = q[1].sin();
        out.copy_from_slice(&[c11 * s * qdot[1], c12 * s * qdot[0], c21 * s * qdot[0], 0.0]);
    }
    fn damping(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&[self.theta[4], 0.0, 0.0, self.theta[7]]);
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
        out.copy_from_slice(&[
            zeta_dot[0],
            c * zeta_dot[0],
            s * qdot[1] * zeta[0],
            s * qdot[0] * zeta[1],
            qdot[0],
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            zeta_dot[1],
            s * qdot[0] * zeta[0],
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
        // The non-zero entries of `regressor` alone: row 1 holds columns 0-4, row 2
        // columns 5-7. A product with a structural zero is not folded by the compiler
        // (0 x inf is NaN), so the dense product would cost twice the multiplications.
        let [sn, c] = terms;
        let y = [
            zeta_dot[0],
            c * zeta_dot[0],
            sn * qdot[1] * zeta[0],
            sn * qdot[0] * zeta[1],
            qdot[0],
            zeta_dot[1],
            sn * qdot[0] * zeta[0],
            qdot[1],
        ];
        let (th, yt_s) = (&theta_hat[..8], &mut yt_s[..8]);
        y_theta[0] = y[0] * th[0] + y[1] * th[1] + y[2] * th[2] + y[3] * th[3] + y[4] * th[4];
        y_theta[1] = y[5] * th[5] + y[6] * th[6] + y[7] * th[7];
        for k in 0..8 {
            yt_s[k] = y[k] * s[usize::from(k >= 5)];
        }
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
        let [a, b, c11, c12, d1, m2, c21, d2] = self.theta;
        let [s, c] = terms;
        let cq0 = (c11 + c12) * s * qdot[0] * qdot[1];
        let cq1 = c21 * s * qdot[0] * qdot[0];
        out[0] = (tau[0] - cq0 - d1 * qdot[0]) / (a + b * c);
        out[1] = (tau[1] - cq1 - d2 * qdot[1]) / m2;
    }
    fn inertia_lower_bound(&self) -> f64 {
        (self.theta[0] - self.theta[1].abs()).min(self.theta[5])
    }
}

impl ModelKind for SeedPlanar {
    const KIND: &'static str = "seed_planar";
    /// `theta` as [`SeedPlanar::new`] reads it; the dimension is not read (the model is planar
    /// and the scenario refuses it in any other dimension, naming the follower).
    fn from_theta(_dim: usize, theta: &[f64]) -> Result<Self> {
        SeedPlanar::new(theta)
    }
}
