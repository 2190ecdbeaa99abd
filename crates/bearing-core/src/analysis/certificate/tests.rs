use super::*;
use crate::problems::{heterogeneous_planar, lattice_3d, planar_lattice, seed_example};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn large_path_keeps_exact_terms_and_bounds_the_observer_terms() {
    // The large-formation path forced by a zero dense limit, against the dense path on
    // problems small enough for both.
    for sc in [
        seed_example().unwrap(),
        heterogeneous_planar().unwrap(),
        planar_lattice(6, 5, 3).unwrap(),
        lattice_3d(3, 3, 2, 4).unwrap(),
    ] {
        let dense = certificate_with(&sc, 0.1, usize::MAX, usize::MAX).unwrap();
        let large = certificate_with(&sc, 0.1, 0, 0).unwrap();
        assert!(!dense.observer_terms_bounded && large.observer_terms_bounded);
        for (name, a, b) in [
            ("lambda_min_bff", large.lambda_min_bff, dense.lambda_min_bff),
            ("lambda_min_lff", large.lambda_min_lff, dense.lambda_min_lff),
            ("v1_0", large.v1_0, dense.v1_0),
            ("d_s", large.d_s, dense.d_s),
            ("q_tilde0", large.q_tilde0, dense.q_tilde0),
            ("f_norm", large.f_norm, dense.f_norm),
        ] {
            assert!(rel(a, b) < 1e-8, "{name}: {a} vs {b}");
        }
        // The seed's printed bearings put two agents together: zero to rounding of the
        // target's coordinates (up to 100), so compared absolutely.
        let gap = (large.target_min_distance - dense.target_min_distance).abs();
        assert!(gap < 1e-9 * 100.0, "target_min_distance {gap}");
        // Bounds on the safe side: a smaller lambda_min(P_f), a larger V2(0), hence larger
        // D_v, D_bar and right-hand sides (conditions that hold less often, never wrongly).
        assert!(large.lambda_min_pf <= dense.lambda_min_pf * (1.0 + 1e-12));
        assert!(large.v2_0 >= dense.v2_0 * (1.0 - 1e-12));
        assert!(large.d_v >= dense.d_v * (1.0 - 1e-12));
        assert!(large.d_bar >= dense.d_bar * (1.0 - 1e-12));
        assert!(large.paper_rhs >= dense.paper_rhs * (1.0 - 1e-12));
        assert!(large.sharp_rhs >= dense.sharp_rhs * (1.0 - 1e-12));
        assert!(!large.sharp_holds() || dense.sharp_holds());
        // the Lyapunov inequality establishes S_f Hurwitz only where it is
        let hurwitz = |c: &Certificate| {
            c.premises
                .iter()
                .find(|p| p.name.starts_with("Lemma 3: S_f Hurwitz"))
                .unwrap()
                .holds
        };
        assert!(!hurwitz(&large) || hurwitz(&dense));
        assert!(hurwitz(&large), "{:?}", large.premises);
        // both paths prove their lambda_min bounds: under the dense eigen-solver's value (to
        // its rounding), within 1e-6 of it, and what every formula uses
        use crate::paper::laplacian::{bearing_laplacian_dense, laplacian_dense, Block};
        let fm = &sc.formation;
        let truth_b = bearing_laplacian_dense(fm, Block::Followers, Block::Followers)
            .symmetric_eigenvalues()
            .min();
        let truth_l = laplacian_dense(fm, Block::Followers, Block::Followers)
            .symmetric_eigenvalues()
            .min();
        for c in [&dense, &large] {
            for (bound, estimate, truth) in [
                (c.lambda_min_bff_bound, c.lambda_min_bff_estimate, truth_b),
                (c.lambda_min_lff_bound, c.lambda_min_lff_estimate, truth_l),
            ] {
                let slack = 1e-13 * (1.0 + truth);
                assert!(
                    bound <= truth + slack && truth <= estimate + slack,
                    "{bound} {truth}"
                );
                assert!(truth - bound <= 1e-6 * truth, "{bound} vs {truth}");
            }
            assert_eq!(c.lambda_min_bff, c.lambda_min_bff_bound);
            assert_eq!(c.lambda_min_lff, c.lambda_min_lff_bound);
        }
    }
}

#[test]
fn large_path_matches_the_paper_definition_of_v2_bound() {
    // V2(0) <= sum_i eta_tilde_i^T P^{-1} eta_tilde_i / c_lo, recomputed here from the
    // Riccati solution and the initial observer error.
    let sc = seed_example().unwrap();
    let large = certificate_with(&sc, 0.0, 0, 0).unwrap();
    let p = sc.leader.riccati().unwrap().p;
    let q = p.clone().try_inverse().unwrap();
    let ftf = sc.leader.f().transpose() * sc.leader.f();
    let mu = sc.controller.observer_gain();
    let c = &q * &q + &ftf * (2.0 * mu * large.lambda_min_lff - 1.0);
    let c_lo = ((&c + c.transpose()) * 0.5).symmetric_eigenvalues().min();
    let eta0 = sc.leader.eta0();
    let eh = sc.eta_hat0();
    let mut quad = 0.0;
    for e in eh.chunks(3) {
        let x = nalgebra::DVector::from_iterator(3, e.iter().zip(eta0.iter()).map(|(a, b)| a - b));
        quad += (x.transpose() * &q * &x)[(0, 0)];
    }
    assert!(
        rel(large.v2_0, quad / c_lo) < 1e-10,
        "{} {}",
        large.v2_0,
        quad / c_lo
    );
}

#[test]
fn one_certificate_at_zero_serves_every_safety_distance_to_the_bit() {
    let sc = crate::problems::seed_example().expect("seed");
    let zero = certificate(&sc, 0.0).expect("gamma = 0");
    for gamma in [0.0, 0.1, 2.0, 17.25, 1e6] {
        assert_eq!(
            zero.at(gamma).expect("at"),
            certificate(&sc, gamma).expect("direct")
        );
    }
    assert!(zero.at(-1.0).is_err() && zero.at(f64::NAN).is_err());
}
