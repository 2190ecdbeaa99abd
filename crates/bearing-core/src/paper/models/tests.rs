//! Identities of the Euler-Lagrange models checked at random states against independent
//! computations (finite differences, Christoffel symbols), not against printed outputs.

use super::*;
use bearing_linalg::Rng;

fn models() -> Vec<Model> {
    vec![
        Model::SeedPlanar(SeedPlanar::default()),
        Model::ConsistentPlanar(ConsistentPlanar::default()),
        Model::ConsistentPlanar(ConsistentPlanar::new(&[1.0, -0.7, 0.0, 2.0, 3.0]).unwrap()),
        Model::PointMass(PointMass::new(3, 1.7, 0.4).unwrap()),
        Model::PointMass(PointMass::new(2, 0.5, 0.0).unwrap()),
        Model::MarineVehicle(MarineVehicle::new(&MARINE_THETA).unwrap()),
    ]
}

/// A marine vehicle: masses with added mass, linear and quadratic damping, net weight.
const MARINE_THETA: [f64; 10] = [30.0, 35.0, 42.0, 2.0, 3.0, 5.0, 1.2, 1.7, 2.5, -4.0];

fn restoring(model: &Model, q: &[f64]) -> Vec<f64> {
    let mut g = vec![0.0; model.dim()];
    model.restoring(q, &mut g);
    g
}

fn matvec(m: &[f64], v: &[f64], d: usize) -> Vec<f64> {
    (0..d)
        .map(|r| (0..v.len()).map(|c| m[r * v.len() + c] * v[c]).sum())
        .collect()
}

#[test]
fn property_2_2_regressor_reproduces_the_dynamics() {
    let mut rng = Rng::new(7);
    for model in models() {
        let d = model.dim();
        let r = model.n_params();
        let (mut m, mut c, mut dm, mut y) = (
            vec![0.0; d * d],
            vec![0.0; d * d],
            vec![0.0; d * d],
            vec![0.0; d * r],
        );
        for _ in 0..1000 {
            let q = rng.vec(d, 10.0);
            let qd = rng.vec(d, 5.0);
            let z = rng.vec(d, 5.0);
            let zd = rng.vec(d, 5.0);
            model.inertia(&q, &mut m);
            model.coriolis(&q, &qd, &mut c);
            model.damping(&q, &qd, &mut dm);
            model.regressor(RegressorArgs::new(&model, &q, &qd, &z, &zd), &mut y);
            let g = restoring(&model, &q);
            let lhs: Vec<f64> = (0..d)
                .map(|k| {
                    matvec(&m, &zd, d)[k] + matvec(&c, &z, d)[k] + matvec(&dm, &qd, d)[k] + g[k]
                })
                .collect();
            let rhs = matvec(&y, model.theta(), d);
            for k in 0..d {
                assert!(
                    (lhs[k] - rhs[k]).abs() <= 1e-12 * (1.0 + lhs[k].abs()),
                    "{}: {lhs:?} vs {rhs:?}",
                    model.kind()
                );
            }
        }
    }
}

#[test]
fn acceleration_solves_the_equation_of_motion() {
    let mut rng = Rng::new(11);
    for model in models() {
        let d = model.dim();
        let (mut m, mut c, mut dm, mut qdd) = (
            vec![0.0; d * d],
            vec![0.0; d * d],
            vec![0.0; d * d],
            vec![0.0; d],
        );
        for _ in 0..200 {
            let q = rng.vec(d, 10.0);
            let qd = rng.vec(d, 5.0);
            let tau = rng.vec(d, 5.0);
            model.acceleration(&q, &qd, &tau, &mut qdd);
            model.inertia(&q, &mut m);
            model.coriolis(&q, &qd, &mut c);
            model.damping(&q, &qd, &mut dm);
            for k in 0..d {
                let lhs = matvec(&m, &qdd, d)[k]
                    + matvec(&c, &qd, d)[k]
                    + matvec(&dm, &qd, d)[k]
                    + restoring(&model, &q)[k];
                assert!(
                    (lhs - tau[k]).abs() < 1e-12 * (1.0 + tau[k].abs()),
                    "{}: {lhs} vs {}",
                    model.kind(),
                    tau[k]
                );
            }
        }
    }
}

#[test]
fn inertia_rate_matches_central_differences_and_bounds_hold() {
    let mut rng = Rng::new(3);
    for model in models() {
        let d = model.dim();
        let (mut rate, mut mp, mut mm) = (vec![0.0; d * d], vec![0.0; d * d], vec![0.0; d * d]);
        for _ in 0..200 {
            let q = rng.vec(d, 10.0);
            let qd = rng.vec(d, 2.0);
            let h = 1e-6;
            let qp: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
            let qm: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
            model.inertia(&qp, &mut mp);
            model.inertia(&qm, &mut mm);
            model.inertia_rate(&q, &qd, &mut rate);
            for k in 0..d * d {
                assert!((rate[k] - (mp[k] - mm[k]) / (2.0 * h)).abs() < 1e-7);
            }
            // lambda_min(M(q)) >= inertia_lower_bound (both models have diagonal M)
            model.inertia(&q, &mut mp);
            for k in 0..d {
                assert!(mp[k * d + k] >= model.inertia_lower_bound() - 1e-15);
            }
        }
    }
}

/// `C_ij = sum_k c_ijk qd_k` with `c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2`, by
/// central differences of `M`.
fn christoffel_coriolis(model: &Model, q: &[f64], qd: &[f64]) -> Vec<f64> {
    let d = model.dim();
    let h = 1e-6;
    let dmdq: Vec<Vec<f64>> = (0..d)
        .map(|k| {
            let (mut p, mut m) = (q.to_vec(), q.to_vec());
            p[k] += h;
            m[k] -= h;
            let (mut mp, mut mm) = (vec![0.0; d * d], vec![0.0; d * d]);
            model.inertia(&p, &mut mp);
            model.inertia(&m, &mut mm);
            mp.iter()
                .zip(&mm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect()
        })
        .collect();
    let mut c = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            for k in 0..d {
                let cijk = 0.5 * (dmdq[k][i * d + j] + dmdq[j][i * d + k] - dmdq[i][j * d + k]);
                c[i * d + j] += cijk * qd[k];
            }
        }
    }
    c
}

#[test]
fn property_2_3_holds_for_christoffel_models_and_fails_for_the_printed_one() {
    let mut rng = Rng::new(5);
    for model in models() {
        let d = model.dim();
        let (mut rate, mut c) = (vec![0.0; d * d], vec![0.0; d * d]);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let q = rng.vec(d, 10.0);
            let qd = rng.vec(d, 2.0);
            model.inertia_rate(&q, &qd, &mut rate);
            model.coriolis(&q, &qd, &mut c);
            for i in 0..d {
                for j in 0..d {
                    let n_ij = rate[i * d + j] - 2.0 * c[i * d + j];
                    let n_ji = rate[j * d + i] - 2.0 * c[j * d + i];
                    worst = worst.max((n_ij + n_ji).abs());
                }
            }
            if !matches!(model, Model::SeedPlanar(_)) {
                let cc = christoffel_coriolis(&model, &q, &qd);
                for k in 0..d * d {
                    assert!((cc[k] - c[k]).abs() < 1e-7, "{}", model.kind());
                }
            }
        }
        match model {
            Model::SeedPlanar(_) => assert!(worst > 0.1, "printed C should break skew-symmetry"),
            _ => assert!(worst < 1e-14, "{}: {worst}", model.kind()),
        }
    }
}

#[test]
fn non_physical_parameters_are_refused() {
    let err = SeedPlanar::new(&[0.1, 0.16, -0.16, -0.08, 0.3, 0.1, 0.08, 0.5]).unwrap_err();
    assert!(err.to_string().starts_with("theta[0]"), "{err}");
    let err = ConsistentPlanar::new(&[2.35, 0.16, 0.3, 0.0, 0.5]).unwrap_err();
    assert!(err.to_string().starts_with("theta[3]"), "{err}");
    let err = ConsistentPlanar::new(&[2.35, 0.16]).unwrap_err();
    assert!(err.to_string().contains("5 parameters"), "{err}");
    assert!(PointMass::new(2, -1.0, 0.0).is_err());
    assert!(PointMass::new(2, 1.0, -0.1).is_err());
    assert!(Model::from_kind("quadrotor", 2, &[]).is_err());
}

#[test]
fn regressor_products_are_y_theta_and_y_transpose_s() {
    // the adaptive law's two products, against the regressor matrix written out
    let mut rng = Rng::new(11);
    for model in models() {
        let (d, r) = (model.dim(), model.n_params());
        assert_eq!(
            <Model as ElModel>::PARAMS,
            None,
            "the enum fixes no parameter count"
        );
        let mut y = vec![0.0; d * r];
        let (mut yth, mut yts) = (vec![0.0; d], vec![0.0; r]);
        for _ in 0..1000 {
            let (q, qd, z, zd) = (
                rng.vec(d, 10.0),
                rng.vec(d, 5.0),
                rng.vec(d, 5.0),
                rng.vec(d, 5.0),
            );
            let (th, s) = (rng.vec(r, 3.0), rng.vec(d, 2.0));
            model.regressor(RegressorArgs::new(&model, &q, &qd, &z, &zd), &mut y);
            let x = RegressorArgs::new(&model, &q, &qd, &z, &zd);
            model.regressor_products(x, &th, &s, &mut yth, &mut yts);
            for p in 0..d {
                let want: f64 = (0..r).map(|k| y[p * r + k] * th[k]).sum();
                assert!((yth[p] - want).abs() <= 1e-12 * (1.0 + want.abs()));
            }
            for k in 0..r {
                let want: f64 = (0..d).map(|p| y[p * r + k] * s[p]).sum();
                assert!((yts[k] - want).abs() <= 1e-12 * (1.0 + want.abs()));
            }
        }
    }
    let fixed = [
        (SeedPlanar::PARAMS, SeedPlanar::default().n_params()),
        (
            ConsistentPlanar::PARAMS,
            ConsistentPlanar::default().n_params(),
        ),
        (
            PointMass::PARAMS,
            PointMass::new(4, 1.0, 0.0).unwrap().n_params(),
        ),
        (
            MarineVehicle::PARAMS,
            MarineVehicle::new(&MARINE_THETA).unwrap().n_params(),
        ),
    ];
    for (declared, actual) in fixed {
        assert_eq!(declared, Some(actual));
    }
}

#[test]
fn marine_vehicle_regressor_is_fossens_translational_dynamics() {
    // Y theta against M zeta_dot + C zeta + D(qd) qd + g written out from the physical
    // parameters (M = diag(m_i + a_i), C = 0, D = diag(d_l,i + d_q,i |qd_i|), g = (0, 0, W - B)),
    // not from the model's own matrices.
    let (mass, added) = (25.0, [5.0, 10.0, 17.0]);
    let (linear, quadratic, net_weight) = ([2.0, 3.0, 5.0], [1.2, 1.7, 2.5], -4.0);
    let mut theta = [0.0; 10];
    for i in 0..3 {
        theta[i] = mass + added[i];
        theta[3 + i] = linear[i];
        theta[6 + i] = quadratic[i];
    }
    theta[9] = net_weight;
    let model = Model::MarineVehicle(MarineVehicle::new(&theta).unwrap());
    assert_eq!(
        (model.kind(), model.dim(), model.n_params()),
        ("marine_vehicle", 3, 10)
    );
    let mut rng = Rng::new(13);
    let (mut y, mut m, mut rate, mut c) = (vec![0.0; 30], vec![0.0; 9], vec![0.0; 9], vec![0.0; 9]);
    for _ in 0..1000 {
        let (q, qd, z, zd) = (
            rng.vec(3, 50.0),
            rng.vec(3, 5.0),
            rng.vec(3, 5.0),
            rng.vec(3, 5.0),
        );
        model.regressor(RegressorArgs::new(&model, &q, &qd, &z, &zd), &mut y);
        for i in 0..3 {
            let want = (mass + added[i]) * zd[i]
                + (linear[i] + quadratic[i] * qd[i].abs()) * qd[i]
                + if i == 2 { net_weight } else { 0.0 };
            let got: f64 = (0..10).map(|k| y[i * 10 + k] * theta[k]).sum();
            assert!(
                (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                "{got} vs {want}"
            );
        }
        // Property 2.3: dM/dt - 2C = 0 (constant M, no Coriolis), skew-symmetric trivially.
        model.inertia_rate(&q, &qd, &mut rate);
        model.coriolis(&q, &qd, &mut c);
        assert!(rate.iter().chain(&c).all(|&x| x == 0.0));
        // Property 2.1: M symmetric, bounded between the least and largest axis mass.
        model.inertia(&q, &mut m);
        for a in 0..3 {
            for b in 0..3 {
                assert_eq!(m[a * 3 + b], m[b * 3 + a]);
            }
            assert!(m[a * 4] >= model.inertia_lower_bound() && m[a * 4] <= mass + added[2]);
        }
    }
    assert_eq!(model.inertia_lower_bound(), mass + added[0]);
    // the property checker agrees
    let rep = properties::check_properties(&model, 2000, 10.0, 10.0, 3);
    assert!(rep.max_regressor_residual < 1e-14, "{rep:?}");
    assert_eq!(
        (rep.max_skew_violation, rep.max_inertia_asymmetry),
        (0.0, 0.0)
    );
    assert_eq!(rep.min_inertia_eigenvalue, mass + added[0]);
}

#[test]
fn marine_vehicle_refuses_non_physical_parameters_naming_the_field() {
    let bad = |k: usize, v: f64| {
        let mut t = MARINE_THETA;
        t[k] = v;
        MarineVehicle::new(&t).unwrap_err().to_string()
    };
    assert!(bad(1, 0.0).starts_with("theta[1]"), "{}", bad(1, 0.0));
    assert!(bad(1, 0.0).contains("mass plus added mass"));
    assert!(bad(4, -0.1).starts_with("theta[4]"), "{}", bad(4, -0.1));
    assert!(bad(8, -1.0).starts_with("theta[8]"));
    assert!(bad(9, f64::NAN).starts_with("theta[9]"));
    // a negative net weight (buoyant vehicle) is physical
    assert!(MarineVehicle::new(&MARINE_THETA).is_ok());
    let short = MarineVehicle::new(&MARINE_THETA[..9])
        .unwrap_err()
        .to_string();
    assert!(short.contains("10 parameters"), "{short}");
    let m = Model::from_kind("marine_vehicle", 3, &MARINE_THETA).unwrap();
    assert_eq!(
        m,
        Model::MarineVehicle(MarineVehicle::new(&MARINE_THETA).unwrap())
    );
    assert!(KINDS.contains(&"marine_vehicle"));
}
