//! The translational dynamics of a marine vehicle in 3-D, in Fossen's form: rigid-body plus
//! added mass, linear plus quadratic damping, and the restoring force of weight and buoyancy.

use super::{check_damping, check_theta, ElModel, ModelKind, RegressorArgs};
use crate::error::{CoreError, Result};

/// Number of parameters: three masses, three linear and three quadratic damping coefficients,
/// and the net weight.
const R: usize = 10;

/// A marine vehicle's translational dynamics (d = 3, the third axis pointing up):
///
/// `M qdd + C qd + D(qd) qd + g = tau` with `M = diag(m_i + a_i)` (rigid-body mass plus the
/// added mass of axis `i`), `C = 0` (no rotation in a translational model, and with a
/// constant `M` no centripetal terms), `D(qd) = diag(d_l,i + d_q,i |qd_i|)` and
/// `g = (0, 0, W - B)` (weight minus buoyancy; Fossen's north-east-down axes flip its sign).
///
/// `theta = (m_1 + a_1, m_2 + a_2, m_3 + a_3, d_l,1, d_l,2, d_l,3, d_q,1, d_q,2, d_q,3, W - B)`:
/// mass and added mass enter only as their sum, so the sum is the parameter.
///
/// The regressor follows the paper's Property 2.2 with the damping on `qd`, as for every
/// model here: `Y theta = M zeta_dot + C zeta + D(qd) qd + g`, so row `i` of `Y` holds
/// `zeta_dot_i` in column `i`, `qd_i` in column `3 + i`, `|qd_i| qd_i` in column `6 + i`,
/// and row 3 a `1` in column 9. Damping and the restoring force are thus estimated and
/// cancelled through `theta_hat` like the paper's `D_i qd_i`: with `tau = Y theta_hat -
/// Lambda_s s` the closed loop is `M s_dot = Y theta_tilde - Lambda_s s`, and since
/// `dM/dt - 2C = 0` (Property 2.3) the Lyapunov function `V_1` has
/// `V_1' = -2 s^T Lambda_s s` as in the paper. `D >= 0` is not needed by that argument but
/// is required of the model: it makes the open-loop vehicle dissipative (a negative
/// coefficient would be an energy source). `Y` stays bounded whenever `qd`, `zeta` and
/// `zeta_dot` are (`|qd_i| qd_i` is continuously differentiable), as Assumption 5 asks.
#[derive(Debug, Clone, PartialEq)]
pub struct MarineVehicle {
    theta: [f64; R],
}

impl MarineVehicle {
    /// Builds the model from `theta` in the order above (10 values): masses `> 0`
    /// (Property 2.1), damping coefficients `>= 0`.
    pub fn new(theta: &[f64]) -> Result<Self> {
        check_theta(theta, R, "MarineVehicle")?;
        for (k, &m) in theta[..3].iter().enumerate() {
            if m <= 0.0 {
                return Err(CoreError::invalid(
                    format!("theta[{k}]"),
                    format!(
                        "mass plus added mass {m} on axis {}; expected > 0 (Property 2.1)",
                        k + 1
                    ),
                ));
            }
        }
        for k in 3..9 {
            check_damping(theta[k], k)?;
        }
        let mut t = [0.0; R];
        t.copy_from_slice(theta);
        Ok(MarineVehicle { theta: t })
    }

    /// The damping coefficients `d_l,i + d_q,i |qd_i|` of the three axes.
    #[inline(always)]
    fn damping_of(&self, qdot: &[f64]) -> [f64; 3] {
        let t = &self.theta;
        [0, 1, 2].map(|i| t[3 + i] + t[6 + i] * qdot[i].abs())
    }
}

impl ElModel for MarineVehicle {
    const PARAMS: Option<usize> = Some(R);
    fn dim(&self) -> usize {
        3
    }
    fn theta(&self) -> &[f64] {
        &self.theta
    }
    fn inertia(&self, _q: &[f64], out: &mut [f64]) {
        diagonal3(&self.theta[..3], out);
    }
    fn inertia_rate(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn coriolis(&self, _q: &[f64], _qdot: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn damping(&self, _q: &[f64], qdot: &[f64], out: &mut [f64]) {
        diagonal3(&self.damping_of(qdot), out);
    }
    fn restoring(&self, _q: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&[0.0, 0.0, self.theta[9]]);
    }
    #[inline]
    fn regressor(&self, x: RegressorArgs<'_>, out: &mut [f64]) {
        out.fill(0.0);
        for i in 0..3 {
            let v = x.qdot[i];
            out[i * R + i] = x.zeta_dot[i];
            out[i * R + 3 + i] = v;
            out[i * R + 6 + i] = v.abs() * v;
        }
        out[2 * R + 9] = 1.0;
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
        // Y is block-diagonal in the axes: three entries a row and the constant column.
        let (th, yt_s) = (&theta_hat[..R], &mut yt_s[..R]);
        for i in 0..3 {
            let (zd, v) = (x.zeta_dot[i], x.qdot[i]);
            let vv = v.abs() * v;
            y_theta[i] = zd * th[i] + v * th[3 + i] + vv * th[6 + i];
            yt_s[i] = zd * s[i];
            yt_s[3 + i] = v * s[i];
            yt_s[6 + i] = vv * s[i];
        }
        y_theta[2] += th[9];
        yt_s[9] = s[2];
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
        let d = self.damping_of(qdot);
        let g = [0.0, 0.0, self.theta[9]];
        for i in 0..3 {
            out[i] = (tau[i] - d[i] * qdot[i] - g[i]) / self.theta[i];
        }
    }
    fn inertia_lower_bound(&self) -> f64 {
        self.theta[0].min(self.theta[1]).min(self.theta[2])
    }
}

impl ModelKind for MarineVehicle {
    const KIND: &'static str = "marine_vehicle";
    /// `theta` as [`MarineVehicle::new`] reads it; the dimension is not read (the model is
    /// 3-D and the scenario refuses it in any other dimension, naming the follower).
    fn from_theta(_dim: usize, theta: &[f64]) -> Result<Self> {
        MarineVehicle::new(theta)
    }
}

/// `diag(values)` (3 x 3) into `out`.
fn diagonal3(values: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for i in 0..3 {
        out[i * 3 + i] = values[i];
    }
}
