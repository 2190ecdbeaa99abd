"""Properties 2.1 to 2.3 of every model at random states, against independent formulas."""

from __future__ import annotations

import numpy as np
import pytest

import bearingrs as br
from bearingrs import reference

MODELS = [
    br.models.SeedPlanar(),
    br.models.ConsistentPlanar(),
    br.models.ConsistentPlanar([1.2, -0.9, 0.0, 0.4, 2.0]),
    br.models.PointMass(2, 1.3, 0.2),
    br.models.PointMass(3, 0.4, 0.0),
    br.models.PointMass(5, 2.0, 1.0),
]


def states(model, count, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (
            rng.uniform(-10, 10, model.dim),
            rng.uniform(-5, 5, model.dim),
            rng.uniform(-5, 5, model.dim),
            rng.uniform(-5, 5, model.dim),
        )


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_property_2_2_regressor_identity(model):
    for q, qd, z, zd in states(model, 300):
        M, C, D = model.inertia(q), model.coriolis(q, qd), model.damping(q)
        lhs = M @ zd + C @ z + D @ qd
        rhs = model.regressor(q, qd, z, zd) @ model.theta
        assert np.allclose(lhs, rhs, rtol=1e-12, atol=1e-12 * (1 + np.abs(lhs).max()))


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_matrices_agree_with_the_reference(model):
    for q, qd, z, zd in states(model, 50, seed=1):
        M, C, D = reference.model_matrices(model.kind, model.theta, q, qd)
        assert np.allclose(model.inertia(q), M, rtol=1e-14, atol=1e-14)
        assert np.allclose(model.coriolis(q, qd), C, rtol=1e-14, atol=1e-14)
        assert np.allclose(model.damping(q), D, rtol=1e-14, atol=1e-14)
        Y = reference.regressor(model.kind, None, q, qd, z, zd)
        assert np.allclose(model.regressor(q, qd, z, zd), Y, rtol=1e-14, atol=1e-13)


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_property_2_1_inertia_spd_and_bounded_below(model):
    for q, *_ in states(model, 300, seed=2):
        M = model.inertia(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() >= model.inertia_lower_bound - 1e-14
    assert model.inertia_lower_bound > 0


@pytest.mark.parametrize("model", MODELS, ids=repr)
def test_property_2_3_skew_symmetry(model):
    worst = 0.0
    for q, qd, *_ in states(model, 300, seed=3):
        h = 1e-6
        mdot = (model.inertia(q + h * qd) - model.inertia(q - h * qd)) / (2 * h)
        assert np.allclose(model.inertia_rate(q, qd), mdot, atol=1e-7)
        N = mdot - 2 * model.coriolis(q, qd)
        worst = max(worst, np.abs(N + N.T).max())
    if model.kind == "seed_planar":
        # the printed C_11 is twice the Christoffel value: dM/dt - 2C has a non-zero
        # diagonal 0.16 sin(q2) qd2
        assert worst > 1.0
    else:
        assert worst < 1e-7


def test_printed_regressor_breaks_property_2_2():
    # The seed prints Omega_Y and (Y)_22 with zeta_dot where the identity needs zeta.
    m = br.models.SeedPlanar()
    rng = np.random.default_rng(4)
    q, qd, z, zd = (rng.uniform(-2, 2, 2) for _ in range(4))
    s2, c2 = np.sin(q[1]), np.cos(q[1])
    printed = np.array(
        [
            [zd[0], c2 * zd[0], s2 * qd[1] * zd[0], s2 * qd[0] * zd[1], qd[0], 0, 0, 0],
            [0, 0, 0, 0, 0, zd[1], s2 * qd[0] * zd[0], qd[1]],
        ]
    )
    lhs = m.inertia(q) @ zd + m.coriolis(q, qd) @ z + m.damping(q) @ qd
    assert np.abs(printed @ m.theta - lhs).max() > 1e-3
    assert np.allclose(m.regressor(q, qd, z, zd) @ m.theta, lhs, rtol=1e-12)


def test_acceleration_solves_the_equation_of_motion():
    for model in MODELS:
        for q, qd, tau, _ in states(model, 50, seed=5):
            qdd = model.acceleration(q, qd, tau)
            lhs = model.inertia(q) @ qdd + (model.coriolis(q, qd) + model.damping(q)) @ qd
            assert np.allclose(lhs, tau, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: br.models.SeedPlanar([0.1, 0.2, 0, 0, 0, 0.1, 0, 0]), "theta[0]"),
        (lambda: br.models.ConsistentPlanar([2, 0.1, 0.1, -1, 0.1]), "theta[3]"),
        (lambda: br.models.ConsistentPlanar([2, 0.1]), "theta"),
        (lambda: br.models.PointMass(2, 0.0, 0.1), "mass"),
        (lambda: br.models.PointMass(2, 1.0, -0.1), "damping"),
        (lambda: br.models.SeedPlanar([np.nan] * 8), "theta"),
    ],
)
def test_non_physical_parameters_are_refused(make, field):
    with pytest.raises(br.InvalidInput) as info:
        make()
    assert str(info.value).startswith(field)
