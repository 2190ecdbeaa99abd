//! Controller gains: the observer gain `mu` and the adaptive law's `Lambda_s`, `Lambda_theta`.

use crate::error::{CoreError, Result};
use bearing_linalg::cholesky::factor_spd;
use nalgebra::DMatrix;

/// Gains of the distributed control law: `Lambda_s` (`d x d`) and `Lambda_theta`
/// (`r_i x r_i`), symmetric positive definite, each either one shared by every follower (no
/// per-follower copies at 10^6 agents) or one per follower.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    observer_gain: f64,
    k_s: Vec<DMatrix<f64>>,
    k_theta: Vec<DMatrix<f64>>,
    /// `Lambda_theta^{-1}` of each `k_theta`, from the factor that the check accepted (`V1`
    /// reads it; no consumer factorises a gain again).
    k_theta_inverse: Vec<DMatrix<f64>>,
}

/// Symmetric positive definite check with a message naming the field: the factorisation of
/// [`factor_spd`], whose factor the caller may keep.
pub(crate) fn check_spd(field: &str, m: &DMatrix<f64>) -> Result<()> {
    factor_spd(field, m)?;
    Ok(())
}

impl Controller {
    /// Builds and checks the gains. `k_s[i]` and `k_theta[i]` belong to the `i`-th follower.
    pub fn new(
        observer_gain: f64,
        k_s: Vec<DMatrix<f64>>,
        k_theta: Vec<DMatrix<f64>>,
    ) -> Result<Self> {
        if !(observer_gain.is_finite() && observer_gain > 0.0) {
            return Err(CoreError::invalid(
                "observer_gain",
                format!("{observer_gain}; expected a finite positive number"),
            ));
        }
        if k_s.is_empty() || k_theta.is_empty() {
            return Err(CoreError::invalid(
                "k_s",
                "no gains; expected one shared by every follower or one per follower",
            ));
        }
        for (i, k) in k_s.iter().enumerate() {
            check_spd(&format!("k_s[{i}]"), k)?;
        }
        let k_theta_inverse = k_theta
            .iter()
            .enumerate()
            .map(|(i, k)| Ok(factor_spd(&format!("k_theta[{i}]"), k)?.inverse()))
            .collect::<Result<Vec<_>>>()?;
        Ok(Controller {
            observer_gain,
            k_s,
            k_theta,
            k_theta_inverse,
        })
    }

    /// The observer gain `mu` (the paper's gamma of the observer).
    pub fn observer_gain(&self) -> f64 {
        self.observer_gain
    }
    /// `Lambda_s` of follower `i` (a single gain is shared by every follower).
    pub fn k_s_of(&self, i: usize) -> &DMatrix<f64> {
        &self.k_s[if self.k_s.len() == 1 { 0 } else { i }]
    }
    /// `Lambda_theta` of follower `i` (a single gain is shared by every follower).
    pub fn k_theta_of(&self, i: usize) -> &DMatrix<f64> {
        &self.k_theta[if self.k_theta.len() == 1 { 0 } else { i }]
    }
    /// The `Lambda_s` as given: one shared, or one per follower.
    pub fn k_s(&self) -> &[DMatrix<f64>] {
        &self.k_s
    }
    /// The `Lambda_theta` as given: one shared, or one per follower.
    pub fn k_theta(&self) -> &[DMatrix<f64>] {
        &self.k_theta
    }
    /// `Lambda_theta^{-1}` of each gain of [`Controller::k_theta`], from the Cholesky factor
    /// that the positive-definiteness check computed.
    pub fn k_theta_inverse(&self) -> &[DMatrix<f64>] {
        &self.k_theta_inverse
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bearing_linalg::Rng;

    /// `A A^T + jitter I` with `A` of `rank` columns, `n x n`.
    fn low_rank(rng: &mut Rng, n: usize, rank: usize, jitter: f64) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, rank, |_, _| rng.vec(1, 1.0)[0]);
        let k = &a * a.transpose() + DMatrix::identity(n, n) * jitter;
        (&k + k.transpose()) * 0.5
    }

    #[test]
    fn an_accepted_gain_has_the_inverse_its_consumers_use_and_a_refused_one_names_the_field() {
        let mut rng = Rng::new(17);
        let (mut accepted, mut refused) = (0, 0);
        for draw in 0..600 {
            let rank = 1 + draw % 8;
            let jitter = [0.0, 1e-15, 1e-12, 1e-9, 1e-3][draw % 5];
            let k = low_rank(&mut rng, 8, rank, jitter);
            match Controller::new(1.0, vec![DMatrix::identity(2, 2)], vec![k.clone()]) {
                Ok(c) => {
                    // the inverse from the accepted factor: K K^{-1} = I to the conditioning
                    let kinv = &c.k_theta_inverse()[0];
                    let cond = k.norm() * kinv.norm();
                    let err = (&k * kinv - DMatrix::<f64>::identity(8, 8)).amax();
                    assert!(err <= 1e3 * f64::EPSILON * cond, "draw {draw}: {err:e}");
                    accepted += 1;
                }
                Err(CoreError::InvalidInput { field, message }) => {
                    assert_eq!(field, "k_theta[0]");
                    assert!(message.contains("pivot"), "{message}");
                    refused += 1;
                }
                Err(e) => panic!("draw {draw}: {e}"),
            }
        }
        // full rank with a jitter of 1e-3 always passes; rank < 8 without jitter never does
        assert!(accepted > 0 && refused > 0, "{accepted} {refused}");
    }
}
