"""The Rust engine against the independent NumPy reference: same closed loop, same RK4,
trajectories equal to 1e-9 relative over at least 1000 steps."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br

from conftest import reference_run, with_models

RTOL = 1e-9


def assert_close(name, a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"{name}: {a.shape} vs {b.shape}"
    scale = max(np.max(np.abs(b)), 1e-300)
    err = np.max(np.abs(a - b)) / scale
    assert err <= RTOL, f"{name}: relative difference {err:.3e}"


def compare(sc, t_final, dt, every):
    res = sc.simulate(t_final, dt, every, progress=False)
    ref = reference_run(sc, t_final, dt, every)
    assert round(t_final / dt) >= 1000
    for name in br.Result._ARRAYS:
        assert_close(name, getattr(res, name), ref[name])
    for i, (a, b) in enumerate(zip(res.theta_hat, ref["theta_hat"])):
        assert_close(f"theta_hat[{i}]", a, b)
    return res


def test_seed_example_printed_model(seed):
    compare(seed, 1.5, 1e-3, 50)


def test_seed_example_consistent_model(seed):
    sc = with_models(seed, br.models.ConsistentPlanar())
    compare(sc, 1.5, 1e-3, 50)


def test_point_masses_in_3d():
    sc = br.scenarios.lattice_3d()
    assert sc.formation.dim == 3
    compare(sc, 5.0, 5e-3, 20)


def test_marine_vehicles_in_3d():
    # added mass, quadratic damping and the restoring force through the reference's generic path
    sc = with_models(
        br.scenarios.lattice_3d(),
        br.models.MarineVehicle(1.0, [0.2, 0.3, 0.5], 0.3, [0.1, 0.2, 0.1], 0.5),
    )
    assert {m.kind for m in sc.model_list()} == {"marine_vehicle"}
    compare(sc, 5.0, 5e-3, 20)


def test_heterogeneous_followers():
    sc = br.scenarios.heterogeneous_planar()
    kinds = {m.kind for m in sc.model_list()}
    assert kinds == {"seed_planar", "consistent_planar", "point_mass"}
    compare(sc, 2.0, 1e-3, 40)


@pytest.mark.parametrize("leaders", [[0, 5], [2, 3, 4]])
def test_other_leader_sets_and_matrix_gains(leaders):
    rng = np.random.default_rng(3)
    pos = np.array([[0, 0], [2, 0], [3, 1.5], [1.5, 3], [0, 2], [1.2, 1.1]], float)
    edges = [
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 4),
        (4, 0),
        (5, 0),
        (5, 1),
        (5, 2),
        (5, 3),
        (5, 4),
        (0, 2),
        (1, 3),
    ]
    f = br.Formation.from_positions(pos, edges, leaders)
    w = 0.8
    leader = br.LeaderSystem([[0, w], [-w, 0]], [[0.3, 0.0], [0.0, 0.2]], [1.0, 0.5])
    nf = len(f.followers)
    ks = [np.array([[2.0, 0.3], [0.3, 1.0]])] * nf
    models = [br.models.ConsistentPlanar([1.0 + 0.2 * i, 0.3, 0.1, 0.5, 0.2]) for i in range(nf)]
    ini = br.Initial(
        pos[f.leaders],
        pos[f.followers] + rng.uniform(-0.3, 0.3, (nf, 2)),
        follower_velocities=rng.uniform(-1, 1, (nf, 2)),
        eta_hat=rng.uniform(-1, 1, (nf, 2)),
    )
    sc = br.Scenario(f, leader, models, br.Controller(3.0, ks, 0.5), ini)
    compare(sc, 2.0, 2e-3, 25)
