"""The certified seed example: every assumption holds, both forms of Proposition 1 certify
the paper's gamma = 2, and a 60 s run keeps the distance the certificate guarantees."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
from scipy.spatial.distance import pdist
from test_certificate import independent_terms

import bearingrs as br
from bearingrs import scenario_file

from conftest import reference_run

ROOT = pathlib.Path(__file__).resolve().parent.parent
CERTIFIED_TOML = ROOT / "scenarios" / "seed_example_certified.toml"
CORRECTED_TOML = ROOT / "scenarios" / "seed_example_corrected.toml"
GAMMA = 2.0


@pytest.fixture(scope="module")
def certified():
    return br.scenarios.seed_example_certified()


@pytest.fixture(scope="module")
def run(certified):
    return certified.simulate(60.0, 1e-3, 50, progress=False)


@pytest.mark.parametrize(
    "path, make",
    [
        (CERTIFIED_TOML, br.scenarios.seed_example_certified),
        (CORRECTED_TOML, br.scenarios.seed_example_corrected),
    ],
)
def test_the_shipped_file_is_the_function(path, make):
    loaded, settings = scenario_file.load(path)
    assert scenario_file.to_document(loaded, settings) == scenario_file.to_document(
        make(), settings
    )
    assert (settings.t_final, settings.dt, settings.sample_every, settings.safety_distance) == (
        60.0,
        1e-3,
        50,
        GAMMA,
    )


def test_it_is_the_corrected_example_with_smaller_initial_errors(certified):
    corrected = br.scenarios.seed_example_corrected()
    a, b = scenario_file.to_document(certified), scenario_file.to_document(corrected)
    for section in ("formation", "leader", "models", "controller"):
        assert a[section] == b[section], section
    target = certified.formation.target(certified.initial.leader_positions)
    fol = certified.formation.followers
    off_a = certified.initial.follower_positions - target[fol]
    off_b = corrected.initial.follower_positions - target[fol]
    np.testing.assert_allclose(off_a, 0.1 * off_b, atol=1e-12)
    np.testing.assert_allclose(certified.initial.eta_tilde, 0.1 * corrected.initial.eta_tilde)
    # the seed's model with the one misprint fixed: C_11 = -b/2 sin(q2) qd2, 8 parameters
    (model,) = {m for m in certified.model_list()}
    assert isinstance(model, br.models.SeedPlanar) and model.n_params == 8
    assert model.theta[2] == -model.theta[1] / 2


def christoffel_coriolis(model, q, qdot, h=1e-6):
    """``C_kj = sum_i c_ijk qdot_i`` from central differences of ``M`` alone."""
    d = len(q)
    dM = []
    for i in range(d):
        e = np.zeros(d)
        e[i] = h
        dM.append((model.inertia(q + e) - model.inertia(q - e)) / (2 * h))
    C = np.zeros((d, d))
    for k in range(d):
        for j in range(d):
            C[k, j] = sum(
                0.5 * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qdot[i] for i in range(d)
            )
    return C


@pytest.mark.parametrize("theta, consistent", [(None, True), (br.models.SEED_THETA, False)])
def test_the_fixed_c11_is_the_christoffel_value(certified, theta, consistent):
    model = certified.model_list()[0] if theta is None else br.models.SeedPlanar(theta)
    rng = np.random.default_rng(3)
    worst_c, worst_skew = 0.0, 0.0
    for _ in range(50):
        q, qdot = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        C = model.coriolis(q, qdot)
        worst_c = max(worst_c, np.abs(C - christoffel_coriolis(model, q, qdot)).max())
        # Property 2.3 with dM/dt from differences of M, not from the model's own rate
        h = 1e-6
        Mdot = (model.inertia(q + h * qdot) - model.inertia(q - h * qdot)) / (2 * h)
        N = Mdot - 2 * C
        worst_skew = max(worst_skew, np.abs(N + N.T).max())
    if consistent:
        assert worst_c < 1e-8 and worst_skew < 1e-8
    else:  # the printed C_11 is twice the Christoffel value
        assert worst_c > 0.1 and worst_skew > 0.1


def test_every_assumption_holds(certified):
    report = certified.check()
    assert report.passed and not report.failures, [str(i) for i in report.failures]
    corrected = br.scenarios.seed_example_corrected().check()
    assert corrected.passed, [str(i) for i in corrected.failures]
    printed = br.scenarios.seed_example().check(samples=100)
    assert not printed.passed


def test_both_forms_certify_the_papers_safety_distance(certified):
    cert = certified.certificate(GAMMA)
    assert cert.valid and cert.paper_holds and cert.sharp_holds
    assert all(ok for _, ok, _ in cert.premises)
    ref = independent_terms(certified, GAMMA)
    for name, value in ref.items():
        assert getattr(cert, name) == pytest.approx(value, rel=1e-8, abs=1e-10), name
    # the conditions themselves, from the independent terms
    assert ref["target_min_distance"] >= ref["paper_rhs"] >= ref["sharp_rhs"]
    assert cert.paper_margin == pytest.approx(ref["target_min_distance"] - ref["paper_rhs"])
    # and with the corrected example's (the paper's) draws neither form holds
    wide = br.scenarios.seed_example_corrected().certificate(GAMMA)
    assert wide.valid and not wide.paper_holds and not wide.sharp_holds


def test_default_theta_hat_inflates_D_s(certified):
    i = certified.initial
    zero = br.Initial(i.leader_positions, i.follower_positions, s=i.s, eta_tilde=i.eta_tilde)
    default = br.Scenario(
        certified.formation, certified.leader, certified.models, certified.controller, zero
    )
    c, c0 = certified.certificate(GAMMA), default.certificate(GAMMA)
    theta = certified.model_list()[0].theta
    nf = certified.formation.n_followers
    # theta_tilde(0) = -theta enters V1(0) as theta^T Lambda_theta^{-1} theta per follower
    assert c0.V1_0 - c.V1_0 == pytest.approx(
        nf * theta @ theta - sum(t @ t for t in i.theta_tilde), rel=1e-10
    )
    assert c0.D_s > 10 * c.D_s and not c0.paper_holds and not c0.sharp_holds


def test_a_60_s_run_keeps_the_certified_distance(certified, run):
    cert = certified.certificate(GAMMA)
    # least distance between any two agents, from the positions
    least = np.array([pdist(q).min() for q in run.q])
    np.testing.assert_allclose(least, run.min_distance, rtol=1e-12)
    # docs/certificate.md: |q_i - q_j| >= target_min_distance - c |q~_f(t)| and
    # |q~_f(t)| <= envelope_at(t) <= max(|q~_f(0)|, D_bar / lambda) = (sharp_rhs - gamma) / c
    fol = certified.formation.followers
    q_tilde = np.linalg.norm((run.q[:, fol] - run.target[:, fol]).reshape(len(run.t), -1), axis=1)
    assert np.all(q_tilde <= cert.envelope_at(run.t) * (1 + 1e-9))
    assert np.all(least >= cert.target_min_distance - np.sqrt(2) * cert.envelope_at(run.t))
    assert least.min() >= cert.target_min_distance - (cert.sharp_rhs - GAMMA)
    assert least.min() >= cert.target_min_distance - (cert.paper_rhs - GAMMA)
    assert least.min() > GAMMA
    # the target's least distance is constant (it translates rigidly)
    target_least = np.array([pdist(q).min() for q in run.target])
    np.testing.assert_allclose(target_least, cert.target_min_distance, rtol=1e-9)


def test_the_lyapunov_functions_do_not_rise(certified, run):
    # the premises the bound rests on, along the trajectory (rounding aside)
    assert np.all(np.diff(run.V1) <= 1e-12 * run.V1[0])
    assert np.all(np.diff(run.V2) <= 1e-12 * run.V2[0])
    assert run.V1[0] == pytest.approx(certified.certificate(GAMMA).V1_0, rel=1e-12)
    # and the run matches the independent NumPy closed loop over its first second
    ref = reference_run(certified, 1.0, 1e-3, 50)
    np.testing.assert_allclose(run.q[: len(ref["q"])], ref["q"], rtol=1e-9, atol=1e-9)
