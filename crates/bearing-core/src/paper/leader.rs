//! The leader exosystem `eta_dot = S eta`, `v_c = F eta`, shared by every leader.

use crate::error::{CoreError, Result};
use crate::limits::{MAX_DIM, MAX_LEADER_STATE};
use bearing_linalg::riccati::{solve_riccati, RiccatiSolution};
use nalgebra::{DMatrix, DVector};

pub mod flow;

/// The leader system `(S, F, eta0)`: `S` is `w x w`, `F` is `d x w`, `eta0` has length `w`.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderSystem {
    s: DMatrix<f64>,
    f: DMatrix<f64>,
    eta0: DVector<f64>,
}

fn check_finite(field: &str, m: &DMatrix<f64>) -> Result<()> {
    if let Some(k) = m.iter().position(|x| !x.is_finite()) {
        let (r, c) = (k % m.nrows(), k / m.nrows());
        return Err(CoreError::invalid(
            format!("{field}[{r}, {c}]"),
            "entry is not finite",
        ));
    }
    Ok(())
}

impl LeaderSystem {
    /// Builds the leader system, checking shapes and finiteness.
    pub fn new(s: DMatrix<f64>, f: DMatrix<f64>, eta0: DVector<f64>) -> Result<Self> {
        let w = s.nrows();
        if w == 0 || s.ncols() != w {
            return Err(CoreError::invalid(
                "S",
                format!(
                    "shape ({}, {}); expected a non-empty square matrix",
                    s.nrows(),
                    s.ncols()
                ),
            ));
        }
        if f.ncols() != w || f.nrows() == 0 {
            return Err(CoreError::invalid(
                "F",
                format!(
                    "shape ({}, {}); expected (d, {w}) to match S",
                    f.nrows(),
                    f.ncols()
                ),
            ));
        }
        if w > MAX_LEADER_STATE {
            return Err(CoreError::invalid(
                "S",
                format!("shape ({w}, {w}); expected at most {MAX_LEADER_STATE} rows (the engine's limit)"),
            ));
        }
        if f.nrows() > MAX_DIM {
            return Err(CoreError::invalid(
                "F",
                format!(
                    "{} rows; expected at most {MAX_DIM} (the engine's dimension limit)",
                    f.nrows()
                ),
            ));
        }
        if eta0.len() != w {
            return Err(CoreError::invalid(
                "eta0",
                format!("length {}; expected {w} to match S", eta0.len()),
            ));
        }
        check_finite("S", &s)?;
        check_finite("F", &f)?;
        if let Some(k) = eta0.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::invalid(
                format!("eta0[{k}]"),
                "entry is not finite",
            ));
        }
        Ok(LeaderSystem { s, f, eta0 })
    }

    /// The state matrix `S`.
    pub fn s(&self) -> &DMatrix<f64> {
        &self.s
    }
    /// The output matrix `F`.
    pub fn f(&self) -> &DMatrix<f64> {
        &self.f
    }
    /// The initial state `eta(0)`.
    pub fn eta0(&self) -> &DVector<f64> {
        &self.eta0
    }
    /// State dimension `w`.
    pub fn w(&self) -> usize {
        self.s.nrows()
    }
    /// Output dimension `d` (the velocity's dimension).
    pub fn dim(&self) -> usize {
        self.f.nrows()
    }

    /// Solves `P S^T + S P - P F^T F P + I = 0` and checks the answer.
    pub fn riccati(&self) -> Result<RiccatiSolution> {
        Ok(solve_riccati(&self.s, &self.f)?)
    }

    /// `eta(t) = exp(S t) eta0`, accurate at every `t` for a normal `S` (a rotation stays a
    /// rotation) or one with separated eigenvalues; see [`flow`] for the method and for the
    /// times refused (`InvalidInput` naming `t`): a state that overflows, and beyond
    /// `|t| |S|_1 = 1e6` for a non-normal `S` with clustered eigenvalues.
    pub fn state(&self, t: f64) -> Result<DVector<f64>> {
        flow::exp_times(&self.s, t, &self.eta0)
    }

    /// `v_c(t) = F eta(t)`.
    pub fn velocity(&self, t: f64) -> Result<DVector<f64>> {
        Ok(&self.f * self.state(t)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_of_a_rotation_is_a_rotation() {
        let w = std::f64::consts::FRAC_PI_2;
        let s = DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, w, 0.0, -w, 0.0]);
        let f = DMatrix::from_row_slice(2, 3, &[0.6, 0.0, 0.0, 0.3, 0.3, 0.0]);
        let ls = LeaderSystem::new(s, f, DVector::from_vec(vec![10.0, 1.0, 0.0])).unwrap();
        for t in [0.0, 0.3, 1.0, 7.5] {
            let e = ls.state(t).unwrap();
            let expect = [10.0, (w * t).cos(), -(w * t).sin()];
            for k in 0..3 {
                assert!((e[k] - expect[k]).abs() < 1e-12, "t={t}: {e}");
            }
        }
        let v = ls.velocity(1.0).unwrap();
        assert!((v[0] - 6.0).abs() < 1e-12 && (v[1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn refuses_mismatched_shapes() {
        let err = LeaderSystem::new(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(2, 3),
            DVector::zeros(2),
        )
        .unwrap_err();
        assert!(err.to_string().starts_with("F:"), "{err}");
    }
}
