//! Numerical checks of Properties 2.1 to 2.3 of a model at random states.

use super::{ElModel, Model, RegressorArgs};
use bearing_linalg::Rng;
use nalgebra::DMatrix;

/// The largest violations of the Euler-Lagrange properties found at random states.
#[derive(Debug, Clone, PartialEq)]
pub struct PropertyReport {
    /// States drawn.
    pub samples: usize,
    /// Property 2.1: least eigenvalue of `M(q)` found (must be `> 0`).
    pub min_inertia_eigenvalue: f64,
    /// Property 2.1: largest `|M - M^T|` entry found (must be 0).
    pub max_inertia_asymmetry: f64,
    /// Property 2.2: largest `|Y theta - (M zeta_dot + C zeta + D qdot + g)|`, relative to
    /// `1 + |M zeta_dot + C zeta + D qdot + g|`.
    pub max_regressor_residual: f64,
    /// Property 2.3: largest entry of `|N + N^T|`, `N = dM/dt - 2C`, relative to
    /// `1 + |N|`.
    pub max_skew_violation: f64,
}

/// States drawn between two calls of the `keep_going` callback of
/// [`check_properties_with`]: few enough for Ctrl-C to be answered promptly, many enough
/// that the callback costs nothing beside them.
pub const POLL_SAMPLES: usize = 4096;

/// Draws `samples` states with `q` in `[-q_scale, q_scale]^d` and `qdot`, `zeta`,
/// `zeta_dot` in `[-v_scale, v_scale]^d`, and records the worst violation of each property.
pub fn check_properties(
    model: &Model,
    samples: usize,
    q_scale: f64,
    v_scale: f64,
    seed: u64,
) -> PropertyReport {
    check_properties_with(model, samples, q_scale, v_scale, seed, &mut || true)
        .expect("a callback that always answers true never stops the draws")
}

/// [`check_properties`] asking `keep_going` every [`POLL_SAMPLES`] states whether to go on:
/// `None` when it answered `false` (the number of samples is the caller's, so the loop must
/// be stoppable).
pub fn check_properties_with(
    model: &Model,
    samples: usize,
    q_scale: f64,
    v_scale: f64,
    seed: u64,
    keep_going: &mut dyn FnMut() -> bool,
) -> Option<PropertyReport> {
    let d = model.dim();
    let r = model.n_params();
    let mut rng = Rng::new(seed);
    let (mut m, mut c, mut dm, mut rate, mut g) = (
        vec![0.0; d * d],
        vec![0.0; d * d],
        vec![0.0; d * d],
        vec![0.0; d * d],
        vec![0.0; d],
    );
    let mut y = vec![0.0; d * r];
    let mut rep = PropertyReport {
        samples,
        min_inertia_eigenvalue: f64::INFINITY,
        max_inertia_asymmetry: 0.0,
        max_regressor_residual: 0.0,
        max_skew_violation: 0.0,
    };
    for k in 0..samples {
        if k % POLL_SAMPLES == POLL_SAMPLES - 1 && !keep_going() {
            return None;
        }
        let q = rng.vec(d, q_scale);
        let qd = rng.vec(d, v_scale);
        let z = rng.vec(d, v_scale);
        let zd = rng.vec(d, v_scale);
        model.inertia(&q, &mut m);
        model.coriolis(&q, &qd, &mut c);
        model.damping(&q, &qd, &mut dm);
        model.restoring(&q, &mut g);
        model.inertia_rate(&q, &qd, &mut rate);
        model.regressor(RegressorArgs::new(model, &q, &qd, &z, &zd), &mut y);
        let mm = DMatrix::from_row_slice(d, d, &m);
        let asym = (&mm - mm.transpose()).amax();
        rep.max_inertia_asymmetry = rep.max_inertia_asymmetry.max(asym);
        let sym = (&mm + mm.transpose()) * 0.5;
        // A decomposition that fails (non-finite M) reads as NaN, so the property fails.
        let lmin = bearing_linalg::spectral::symmetric_eigenvalues("check_properties", sym)
            .map_or(f64::NAN, |e| e.min());
        rep.min_inertia_eigenvalue = if lmin.is_nan() {
            f64::NAN
        } else {
            rep.min_inertia_eigenvalue.min(lmin)
        };
        let theta = model.theta();
        let mut lhs_norm: f64 = 0.0;
        let mut res: f64 = 0.0;
        for a in 0..d {
            let mut lhs = g[a];
            for b in 0..d {
                lhs += m[a * d + b] * zd[b] + c[a * d + b] * z[b] + dm[a * d + b] * qd[b];
            }
            let rhs: f64 = (0..r).map(|k| y[a * r + k] * theta[k]).sum();
            lhs_norm = lhs_norm.max(lhs.abs());
            res = res.max((lhs - rhs).abs());
        }
        rep.max_regressor_residual = rep.max_regressor_residual.max(res / (1.0 + lhs_norm));
        let mut n_norm: f64 = 0.0;
        let mut skew: f64 = 0.0;
        for a in 0..d {
            for b in 0..d {
                let nab = rate[a * d + b] - 2.0 * c[a * d + b];
                let nba = rate[b * d + a] - 2.0 * c[b * d + a];
                n_norm = n_norm.max(nab.abs());
                skew = skew.max((nab + nba).abs());
            }
        }
        rep.max_skew_violation = rep.max_skew_violation.max(skew / (1.0 + n_norm));
    }
    Some(rep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::models::{ConsistentPlanar, MarineVehicle, PointMass, SeedPlanar};

    #[test]
    fn the_printed_model_fails_only_property_2_3() {
        let rep = check_properties(
            &Model::SeedPlanar(SeedPlanar::default()),
            500,
            10.0,
            10.0,
            1,
        );
        assert!(rep.min_inertia_eigenvalue >= 0.1 - 1e-12);
        assert!(rep.max_regressor_residual < 1e-14);
        // |N + N^T|_11 = 2 * 0.16 |sin q2 qd2|, relative to 1 + |N|: clearly non-zero
        assert!(rep.max_skew_violation > 0.1, "{rep:?}");
        for m in [
            Model::ConsistentPlanar(ConsistentPlanar::default()),
            Model::PointMass(PointMass::new(3, 2.0, 0.1).unwrap()),
            Model::MarineVehicle(
                MarineVehicle::new(&[30.0, 35.0, 40.0, 2.0, 3.0, 4.0, 1.0, 1.5, 2.0, -5.0])
                    .unwrap(),
            ),
        ] {
            let rep = check_properties(&m, 500, 10.0, 10.0, 2);
            assert!(rep.max_skew_violation < 1e-15 && rep.max_regressor_residual < 1e-14);
            assert_eq!(rep.max_inertia_asymmetry, 0.0);
        }
    }

    #[test]
    fn a_callback_answering_false_stops_the_draws_and_one_answering_true_changes_nothing() {
        let m = Model::SeedPlanar(SeedPlanar::default());
        let n = 3 * POLL_SAMPLES + 5;
        let mut calls = 0;
        let asked = check_properties_with(&m, n, 10.0, 10.0, 7, &mut || {
            calls += 1;
            true
        });
        assert_eq!(calls, 3, "one question per POLL_SAMPLES states");
        assert_eq!(asked, Some(check_properties(&m, n, 10.0, 10.0, 7)));
        let mut calls = 0;
        let stopped = check_properties_with(&m, usize::MAX, 10.0, 10.0, 7, &mut || {
            calls += 1;
            calls < 2
        });
        assert_eq!((stopped, calls), (None, 2));
    }
}
