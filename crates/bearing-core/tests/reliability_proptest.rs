//! Property tests of issue 17's classes 2 and 3 in the core: the leader's flow at any time
//! (rotations stay rotations, nothing hangs or panics, refusals name `t`) and the one
//! definition of a positive definite gain (what the check accepts, its consumers can use).

use bearing_core::{Controller, CoreError, LeaderSystem};
use bearing_linalg::cholesky::factor_spd;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use std::time::Instant;

fn config(cases: u32) -> ProptestConfig {
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x6c65_6164_6572);
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

/// An orthogonal matrix from a random square one.
fn orthogonal(entries: &[f64], n: usize) -> DMatrix<f64> {
    DMatrix::from_row_slice(n, n, &entries[..n * n]).qr().q()
}

fn leader(s: DMatrix<f64>, eta0: DVector<f64>) -> LeaderSystem {
    let w = s.nrows();
    LeaderSystem::new(s, DMatrix::identity(2, w), eta0).expect("a valid leader system")
}

proptest! {
    #![proptest_config(config(300))]

    /// Rotations of any speeds in a random orthonormal frame, exactly skew: the norm of
    /// `eta(t)` is `|eta0|` to 1e-12 at every `t` up to 1e300, in well under a second.
    #[test]
    fn rotations_keep_the_norm_at_any_time(
        entries in prop::collection::vec(-1.0..1.0f64, 64),
        freqs in prop::collection::vec(1e-4..1e4f64, 1..4),
        fixed in 0usize..2,
        log_t in -3.0..300.0f64,
        negative in any::<bool>(),
    ) {
        let w = 2 * freqs.len() + fixed;
        let mut r = DMatrix::zeros(w, w);
        for (k, f) in freqs.iter().enumerate() {
            r[(2 * k, 2 * k + 1)] = *f;
            r[(2 * k + 1, 2 * k)] = -*f;
        }
        let q = orthogonal(&entries, w);
        let s = &q * r * q.transpose();
        let s = (&s - s.transpose()) * 0.5;
        let eta0 = DVector::from_fn(w, |i, _| entries[i] + 0.1);
        let t = if negative { -1.0 } else { 1.0 } * 10f64.powf(log_t);
        let start = Instant::now();
        let eta = leader(s, eta0.clone()).state(t).expect("a rotation is accepted at any t");
        prop_assert!(start.elapsed().as_secs_f64() < 0.5);
        let rel = (eta.norm() - eta0.norm()).abs() / eta0.norm();
        prop_assert!(rel < 1e-12, "t = {t}: {rel:e}");
    }

    /// Any finite S (up to the engine's 16 rows) at any finite t: a finite state, or a
    /// refusal naming `t` (overflow, or the range of clustered non-normal matrices), or a
    /// bounded Schur iteration's NumericalError; never a panic or a hang.
    #[test]
    fn any_leader_system_at_any_time_answers_or_refuses_t(
        entries in prop::collection::vec(prop_oneof![
            8 => -3.0..3.0f64,
            1 => Just(0.0),
            1 => -1e6..1e6f64,
        ], 64),
        w in 1usize..8,
        log_t in -5.0..300.0f64,
        negative in any::<bool>(),
        jordan in any::<bool>(),
    ) {
        let mut s = DMatrix::from_row_slice(w, w, &entries[..w * w]);
        if jordan {
            // a repeated eigenvalue with a chain: zero the lower part and the diagonal
            for c in 0..w {
                for r in c..w {
                    s[(r, c)] = 0.0;
                }
            }
        }
        let t = if negative { -1.0 } else { 1.0 } * 10f64.powf(log_t);
        let start = Instant::now();
        match leader(s, DVector::from_element(w, 1.0)).state(t) {
            Ok(eta) => prop_assert!(eta.iter().all(|v| v.is_finite())),
            Err(CoreError::InvalidInput { field, .. }) => prop_assert_eq!(field, "t"),
            Err(CoreError::Numerical { .. }) => {}
            Err(e) => prop_assert!(false, "{e}"),
        }
        prop_assert!(start.elapsed().as_secs_f64() < 0.5);
    }

    /// `A A^T + jitter I` with `A` of any rank and scale: the check either refuses with the
    /// gain named, or accepts a factor whose inverse (the one V1 uses) is finite and inverts
    /// the gain to its conditioning.
    #[test]
    fn what_the_gain_check_accepts_its_consumer_can_use(
        entries in prop::collection::vec(-1.0..1.0f64, 64),
        n in 1usize..9,
        rank in 1usize..9,
        log_jitter in -20.0..0.0f64,
        log_scale in -8.0..8.0f64,
    ) {
        let rank = rank.min(n);
        let a = DMatrix::from_row_slice(n, rank, &entries[..n * rank]) * 10f64.powf(0.5 * log_scale);
        let k = &a * a.transpose()
            + DMatrix::identity(n, n) * (10f64.powf(log_jitter) * 10f64.powf(log_scale));
        let k = (&k + k.transpose()) * 0.5;
        match factor_spd("k_theta[0]", &k).map_err(CoreError::from) {
            Ok(chol) => {
                let inv = chol.inverse();
                prop_assert!(inv.iter().all(|v| v.is_finite()));
                let c = Controller::new(1.0, vec![DMatrix::identity(2, 2)], vec![k.clone()])
                    .expect("the controller accepts what factor_spd accepts");
                prop_assert_eq!(&c.k_theta_inverse()[0], &inv);
                let err = (&k * &inv - DMatrix::<f64>::identity(n, n)).amax();
                prop_assert!(err <= 1e3 * f64::EPSILON * k.norm() * inv.norm(), "{err:e}");
            }
            Err(CoreError::InvalidInput { field, message }) => {
                prop_assert_eq!(field, "k_theta[0]");
                prop_assert!(message.contains("pivot"));
            }
            Err(e) => prop_assert!(false, "{e}"),
        }
    }
}
