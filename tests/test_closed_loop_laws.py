"""Laws of the closed loop checked on simulated trajectories."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br

from conftest import with_models


def final_state(res):
    return np.concatenate(
        [res.q[-1].ravel(), res.qdot[-1].ravel(), res.eta_hat[-1].ravel()]
        + [th[-1] for th in res.theta_hat]
    )


@pytest.mark.parametrize(
    ("make", "dt", "t_final"),
    [
        # the planar examples are stiff (fast adaptation through M_22 = 0.1): small steps
        (br.scenarios.seed_example, 4e-4, 0.2),
        (br.scenarios.heterogeneous_planar, 4e-4, 0.2),
        (br.scenarios.lattice_3d, 0.004, 2.0),
    ],
)
def test_rk4_global_error_falls_sixteenfold(make, dt, t_final):
    sc = make()
    dts = [dt, dt / 2, dt / 4, dt / 8]
    sols = [final_state(sc.simulate(t_final, h, 10**9, progress=False)) for h in dts]
    errs = [np.linalg.norm(a - b) for a, b in zip(sols, sols[1:])]
    ratio = errs[1] / errs[2]
    assert abs(ratio - 16) < 1.5, (errs, ratio)


def consistent_seed():
    sc = br.scenarios.seed_example()
    return with_models(sc, br.models.ConsistentPlanar())


def test_v1_and_v2_never_increase_for_consistent_models():
    for sc in (consistent_seed(), br.scenarios.lattice_3d()):
        res = sc.simulate(10.0, 1e-3, 20, progress=False)
        for v in (res.V1, res.V2):
            assert np.all(np.isfinite(v))
            rise = np.max(np.diff(v)) / v.max()
            assert rise < 1e-9, rise


def test_lyapunov_rates_match_the_paper():
    # dV1/dt = -2 s^T Lambda_s s (Property 2.3 holds), dV2/dt = -|eta_tilde|^2.
    sc = consistent_seed()
    res = sc.simulate(2.0, 1e-4, 10, progress=False)
    k_s = 2.0
    rate1 = -2 * k_s * np.sum(res.s**2, axis=(1, 2))
    eta_tilde = res.eta_hat - res.eta[:, None, :]
    rate2 = -np.sum(eta_tilde**2, axis=(1, 2))
    for v, rate in ((res.V1, rate1), (res.V2, rate2)):
        integral = np.concatenate([[0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(res.t))])
        assert np.allclose(v - v[0], integral, atol=2e-5 * np.abs(v).max())


def test_formation_error_obeys_its_perturbed_linear_dynamics():
    # d/dt q~_f = -B_ff q~_f + s_f + v~_f (the paper's thm_sys1), checked by finite
    # differences of the samples.
    sc = br.scenarios.heterogeneous_planar()
    res = sc.simulate(1.0, 1e-4, 2, progress=False)
    f = sc.formation
    fol = f.followers
    qt = (res.q - res.target)[:, fol, :]
    Bff = f.bearing_laplacian(part="ff")
    vtilde = res.eta_hat @ sc.leader.F.T - (res.eta @ sc.leader.F.T)[:, None, :]
    rhs = -(qt.reshape(len(res.t), -1) @ Bff.T).reshape(qt.shape) + res.s + vtilde
    h = res.t[1] - res.t[0]
    # five-point central differences: O(h^4)
    lhs = (-qt[4:] + 8 * qt[3:-1] - 8 * qt[1:-3] + qt[:-4]) / (12 * h)
    assert np.allclose(lhs, rhs[2:-2], atol=1e-7 * np.abs(rhs).max())


def test_followers_converge_to_the_target():
    sc = br.scenarios.lattice_3d()
    res = sc.simulate(150.0, 0.02, 250, progress=False)
    first, last = res.position_error[0].max(), res.position_error[-1].max()
    assert last < 0.05 * first
    # the target keeps its shape: all target agents share one velocity
    d_target = np.diff(res.target, axis=0)
    assert np.allclose(d_target, d_target[:, :1, :], atol=1e-9)


def test_printed_model_can_break_v1_monotonicity():
    # Property 2.3 fails for the printed model: V1 has the indefinite term
    # s^T (dM/dt - 2C) s = 0.16 sin(q2) qd2 s1^2, so a large qd2 with sin(q2) qd2 > 0 and a
    # weak Lambda_s makes V1 rise.
    pos = np.array([[0, 0], [4, 0], [2, 3.0]])
    f = br.Formation.from_positions(pos, [(0, 1), (1, 2), (2, 0)], [0, 1])
    # static leaders: a stable (so detectable) leader system at rest
    leader = br.LeaderSystem([[-1.0]], [[0.0], [0.0]], [0.0])
    ini = br.Initial(
        pos[:2], [[2.0, 3.0 + np.pi / 2 - 3.0]], s=[[5.0, 0.0]], theta_tilde=[np.zeros(8)]
    )
    # q2 = pi/2 (sin = 1); qd = s + zeta with zeta pulling q2 up: qd2 > 0
    ini = ini.replace(follower_velocities=ini.s + np.array([[0.0, 40.0]]), s=None)
    sc = br.Scenario(f, leader, br.models.SeedPlanar(), br.Controller(1.0, 0.01, 1.0), ini)
    res = sc.simulate(0.01, 1e-5, 1, progress=False)
    assert np.max(np.diff(res.V1)) > 0
    sc_ok = br.Scenario(
        f,
        leader,
        br.models.ConsistentPlanar(),
        br.Controller(1.0, 0.01, 1.0),
        br.Initial(
            pos[:2],
            ini.follower_positions,
            follower_velocities=ini.follower_velocities,
            theta_tilde=[np.zeros(5)],
        ),
    )
    res_ok = sc_ok.simulate(0.01, 1e-5, 1, progress=False)
    assert np.max(np.diff(res_ok.V1)) <= 1e-12 * res_ok.V1.max()
