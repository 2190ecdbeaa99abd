use super::followers::Kinds;
use super::*;
use crate::engine::integrate::Rk4;
use crate::problems::{heterogeneous_planar, lattice_3d, planar_lattice, seed_example};
use crate::testing::pool;

fn compiled(sc: &Scenario) -> (ClosedLoop, Vec<f64>) {
    let p = sc.leader.riccati().expect("detectable").p;
    let w = p.nrows();
    let flat: Vec<f64> = (0..w * w).map(|k| p[(k / w, k % w)]).collect();
    let mut sys = ClosedLoop::new(sc, &flat);
    let y = sys.initial_state(sc).expect("initial state");
    (sys, y)
}

/// `steps` fused steps against the textbook integrator on the right-hand side.
fn fused_and_generic(sc: &Scenario, steps: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut sys, y0) = compiled(sc);
    let mut fused = y0.clone();
    let mut next = vec![0.0; y0.len()];
    for _ in 0..steps {
        assert!(sys.step_into(&fused, &mut next, dt));
        std::mem::swap(&mut fused, &mut next);
    }
    let mut generic = y0;
    let mut rk = Rk4::new(generic.len());
    for _ in 0..steps {
        rk.step(&mut sys, &mut generic, dt);
    }
    (fused, generic)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn fused_step_is_the_classical_rk4_bit_for_bit() {
    // every compiled variant: seed model (d = 2, w = 3), mixed models, point masses in 3-D
    // (w = 4)
    for sc in [
        seed_example().unwrap(),
        heterogeneous_planar().unwrap(),
        lattice_3d(3, 3, 2, 4).unwrap(),
    ] {
        let (fused, generic) = fused_and_generic(&sc, 50, 1e-3);
        assert!(fused.iter().all(|x| x.is_finite()));
        assert_eq!(bits(&fused), bits(&generic));
    }
}

#[test]
fn parallel_fused_step_is_the_classical_rk4_bit_for_bit() {
    let sc = planar_lattice(60, 50, 3).unwrap();
    assert!(sc.formation.n_followers() >= PARALLEL_FOLLOWERS);
    let three = pool(3);
    let (fused, generic) = three.install(|| fused_and_generic(&sc, 3, 1e-4));
    assert_eq!(bits(&fused), bits(&generic));
}

#[test]
fn one_shared_model_steps_like_one_per_follower() {
    // the benchmark lattice gives every follower the same model, which is stored once; a
    // copy per follower must step to the same bits (serial and on the parallel path)
    let sc = planar_lattice(30, 30, 2).unwrap();
    let (shared, y) = compiled(&sc);
    assert!(shared.models.is_shared());
    let mut each = shared.clone();
    let Kinds::SeedPlanar(list) = &shared.models.kind else {
        panic!("seed models")
    };
    each.models = Followers {
        kind: Kinds::SeedPlanar(vec![list[0].clone(); sc.formation.n_followers()]),
        stride: 1,
        n: sc.formation.n_followers(),
    };
    let two = pool(2);
    for sys in [shared, each] {
        let mut sys = sys;
        let mut next = vec![0.0; y.len()];
        assert!(sys.step_into(&y, &mut next, 1e-4));
        let mut par = vec![0.0; y.len()];
        two.install(|| assert!(sys.step_into(&y, &mut par, 1e-4)));
        assert_eq!(bits(&next), bits(&par));
        let mut rk = Rk4::new(y.len());
        let mut generic = y.clone();
        rk.step(&mut sys, &mut generic, 1e-4);
        assert_eq!(bits(&next), bits(&generic));
    }
}

#[test]
fn non_finite_step_is_reported_and_input_kept() {
    let sc = seed_example().unwrap();
    let (mut sys, y) = compiled(&sc);
    let before = y.clone();
    let mut next = vec![0.0; y.len()];
    // far beyond RK4's stability region for the stiff planar model
    let mut cur = y;
    let mut finite = true;
    for _ in 0..200 {
        finite = sys.step_into(&cur, &mut next, 5.0);
        if !finite {
            break;
        }
        std::mem::swap(&mut cur, &mut next);
    }
    assert!(!finite, "a step of 5 s must blow up");
    assert!(cur.iter().all(|x| x.is_finite()));
    assert!(next.iter().any(|x| !x.is_finite()));
    assert_eq!(before.len(), cur.len());
}

#[test]
fn law_matrices_are_s_f_and_mu_p_ft_f_by_columns() {
    // the law uses mu P F^T F on sum (eta_hat_i - eta_hat_j) for mu P F^T on
    // sum (F eta_hat_i - F eta_hat_j): check the product against nalgebra, and that each
    // matrix is stored column by column (3-D: w = 4, d = 3; the plane: w = 3, d = 2)
    for sc in [
        lattice_3d(2, 2, 2, 1).unwrap(),
        planar_lattice(4, 3, 1).unwrap(),
    ] {
        let p = sc.leader.riccati().unwrap().p;
        let w = p.nrows();
        let flat: Vec<f64> = (0..w * w).map(|k| p[(k / w, k % w)]).collect();
        let sys = ClosedLoop::new(&sc, &flat);
        let (s, f) = (sc.leader.s(), sc.leader.f());
        let d = f.nrows();
        let want = &p * f.transpose() * f * sc.controller.observer_gain();
        for c in 0..w {
            for a in 0..w {
                let got = sys.observer_injection[c * w + a];
                assert!((got - want[(a, c)]).abs() <= 1e-14 * (1.0 + want[(a, c)].abs()));
                assert_eq!(sys.s[c * w + a], s[(a, c)]);
            }
            for row in 0..d {
                assert_eq!(sys.f[c * d + row], f[(row, c)]);
            }
        }
    }
}

#[test]
fn planar_axes_are_normals_whose_outer_product_is_the_projection() {
    // In the plane the neighbour lists keep n = (-g_1, g_0), for which n n^T = I - g g^T
    // when |g| = 1: every edge's against its bearing, within rounding.
    let sc = planar_lattice(6, 5, 1).unwrap();
    let (sys, _) = compiled(&sc);
    let fm = &sc.formation;
    let adjacency = fm.adjacency();
    let mut edge = 0;
    for &agent in fm.followers() {
        for &(_, k) in &adjacency[agent] {
            let (g, n) = (fm.bearing(k), &sys.neighbour_axis[2 * edge..2 * edge + 2]);
            for a in 0..2 {
                for b in 0..2 {
                    let projection = f64::from(u8::from(a == b)) - g[a] * g[b];
                    assert!((n[a] * n[b] - projection).abs() <= 4.0 * f64::EPSILON);
                }
            }
            edge += 1;
        }
    }
    assert_eq!(edge, sys.neighbour_idx.len());
}

#[test]
fn planar_neighbour_loop_is_the_generic_one_bit_for_bit() {
    // The law with d = 2 known at compile time takes the `Pair` loop; with d read at run
    // time, the generic one, which in the plane projects on the stored normal as well.
    // Same state, every follower: the same bits.
    let sc = planar_lattice(9, 7, 5).unwrap();
    let (sys, y) = compiled(&sc);
    let l = sys.layout;
    let mut agents = vec![0.0; sys.agents_len()];
    sys.pack_all(&y, &mut agents);
    let stage = sys.stage(&y, &agents);
    let law = sys.law();
    let Kinds::SeedPlanar(list) = &sys.models.kind else {
        panic!("the lattice's followers have the seed model");
    };
    let models = sys.models.view(list);
    let stride = crate::limits::record_len(l.d, l.w);
    let mut planar_count = 0;
    for i in 0..l.nf {
        let model = models.get(i);
        let me = &agents[i * stride..][..stride];
        let span = (law.neighbour_ptr[i], law.neighbour_ptr[i + 1]);
        let theta_hat = &stage.theta_hat[law.theta_ptr[i]..law.theta_ptr[i + 1]];
        let own = law.own(2, me, span, theta_hat);
        let terms = law::terms_of(Runtime(2), model, me);
        let (mut fixed_dot, mut runtime_dot) = ([0.0; 8], [0.0; 8]);
        let gains = law.gains(2, i, (law.theta_ptr[i], 8));
        let fixed = law.follower(
            (law::Fixed::<2>, law::Fixed::<3>),
            (model, gains),
            own,
            stage.agents,
            terms,
            &mut fixed_dot,
        );
        let runtime = law.follower(
            (Runtime(2), Runtime(3)),
            (model, gains),
            own,
            stage.agents,
            terms,
            &mut runtime_dot,
        );
        planar_count += usize::from(span.1 > span.0);
        assert_eq!(
            bits(&fixed.qdd[..2]),
            bits(&runtime.qdd[..2]),
            "follower {i}"
        );
        assert_eq!(bits(&fixed.zeta[..2]), bits(&runtime.zeta[..2]));
        assert_eq!(bits(&fixed.s[..2]), bits(&runtime.s[..2]));
        assert_eq!(
            bits(&fixed.eta_hat_dot[..3]),
            bits(&runtime.eta_hat_dot[..3])
        );
        assert_eq!(bits(&fixed_dot), bits(&runtime_dot));
        assert!(fixed.zeta[..2].iter().all(|z| z.is_finite() && *z != 0.0));
    }
    assert_eq!(planar_count, l.nf);
}

#[test]
fn step_reports_whether_every_new_entry_is_finite() {
    // The flag is the divergence test of the time loop: it must be false exactly when some
    // entry of the new state is infinite or NaN, whichever part it sits in, and true for
    // large finite values (whose product with zero, the probe's, is still zero).
    let sc = planar_lattice(30, 30, 2).unwrap();
    assert!(sc.formation.n_followers() >= PARALLEL_FOLLOWERS);
    let (mut sys, y) = compiled(&sc);
    let l = sys.layout;
    let mut next = vec![0.0; y.len()];
    let cases = [
        (None, 0.0),
        (Some(l.q + 7), f64::NAN),
        (Some(l.qd + 300), f64::INFINITY),
        (Some(l.eta_hat + 11), f64::NEG_INFINITY),
        (Some(l.theta_hat + 8 * 400 + 3), f64::NAN),
        (Some(l.len - 1), f64::INFINITY),
        (Some(l.theta_hat + 5), 1e300),
        (Some(l.q + 2), 1e150),
        (Some(l.eta), f64::NAN),
    ];
    let mut seen = [false; 2];
    for (at, value) in cases {
        let mut z = y.clone();
        if let Some(k) = at {
            z[k] = value;
        }
        let finite = sys.step_into(&z, &mut next, 1e-4);
        assert_eq!(
            finite,
            next.iter().all(|x| x.is_finite()),
            "entry {at:?} = {value}"
        );
        seen[usize::from(finite)] = true;
    }
    assert_eq!(seen, [true, true], "both outcomes occur");
}
