"""The large-formation paths at sizes the suite can afford: the core-side scenario handle,
the shared model, the sparse target, the memory budget refused before the run."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs import _core
from bearingrs.scenarios import _from_data


def test_core_handle_is_the_problem_the_data_path_rebuilds():
    # the handle and the old route (core data as lists, rebuilt in Python) are one problem
    handle = br.scenarios.planar_lattice(7, 5, seed=3)
    rebuilt = _from_data(_core.canonical_problem("planar_lattice", 7, 5, 3))
    assert handle.formation.n == rebuilt.formation.n == 35
    for name in ("leader_positions", "follower_positions", "s", "eta_tilde"):
        np.testing.assert_array_equal(getattr(handle.initial, name), getattr(rebuilt.initial, name))
    a = handle.simulate(0.01, 1e-4, sample_every=50, progress=False)
    b = rebuilt.simulate(0.01, 1e-4, sample_every=50, progress=False)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.theta_hat[3], b.theta_hat[3])
    assert handle.certificate(0.1).sharp_rhs == rebuilt.certificate(0.1).sharp_rhs


def test_a_shared_model_gives_the_run_of_one_model_per_follower():
    sc = br.scenarios.planar_lattice(5, 4)
    model = br.models.SeedPlanar()
    nf = sc.formation.n_followers
    shared = br.Scenario(sc.formation, sc.leader, model, sc.controller, sc.initial)
    listed = br.Scenario(sc.formation, sc.leader, [model] * nf, sc.controller, sc.initial)
    a = shared.simulate(0.01, 1e-4, sample_every=25, progress=False)
    b = listed.simulate(0.01, 1e-4, sample_every=25, progress=False)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.V1, b.V1)


def test_sparse_target_meets_its_equation():
    # 30 x 30: B_ff has 1796 rows, above the dense solve limit (800), so the sparse
    # Cholesky path answers; the law checked is B_ff q*_f = -B_fl q_l itself.
    f, p = br.formations.lattice_2d(30, 30, 2.0)
    shift = np.array([0.7, -0.4])
    leaders = p[f.leaders] * 1.5 + shift
    t = f.target(leaders)
    bff = f.bearing_laplacian(sparse=True, part="ff")
    bfl = f.bearing_laplacian(sparse=True, part="fl")
    residual = bff @ t[f.followers].ravel() + bfl @ leaders.ravel()
    assert np.abs(residual).max() < 1e-9 * np.abs(t).max()
    # a scaled and shifted rigid formation's target is the scaled and shifted nominal one
    np.testing.assert_allclose(t, p * 1.5 + shift, rtol=0, atol=1e-9 * np.abs(t).max())


def test_singular_bff_is_refused_on_the_sparse_path():
    # one leader: the scaling about it is free; 30 x 30 is above the dense solve limit
    f, p = br.formations.lattice_2d(30, 30)
    edges = np.array(f.edges)
    one = br.Formation(edges, f.bearings, [0], n=f.n)
    with pytest.raises(br.AssumptionViolated, match="Assumption 1"):
        one.target(p[[0]])


def test_memory_budget_is_refused_before_the_run(seed):
    calls = []
    with pytest.raises(br.InvalidInput, match=r"GB, over the budget of 0\.00 GB"):
        seed.simulate(1.0, 1e-3, 1, progress=lambda s, t: calls.append(s), max_output_bytes=10_000)
    assert calls == []


def test_certificate_reports_which_path_it_took(seed):
    assert seed.certificate(0.1).observer_terms_bounded is False
