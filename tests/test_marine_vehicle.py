"""The marine vehicle (Fossen's translational dynamics) against its physical formulas, and
as a model a user adds: a value, in scenario files, checked by Properties 2.1 to 2.3."""

from __future__ import annotations

import pickle
import re

import numpy as np
import pytest

import bearingrs as br
from bearingrs import reference

from conftest import with_models

MASS, ADDED = 25.0, np.array([5.0, 10.0, 17.0])
LINEAR, QUADRATIC, NET_WEIGHT = np.array([2.0, 3.0, 5.0]), np.array([1.2, 1.7, 2.5]), -4.0


def vehicle():
    return br.models.MarineVehicle(MASS, ADDED, LINEAR, QUADRATIC, NET_WEIGHT)


def states(count, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield tuple(rng.uniform(-5, 5, 3) for _ in range(4))


def test_regressor_times_theta_is_the_physical_dynamics():
    # M zeta_dot + C zeta + D(qdot) qdot + g from the physical parameters, written out.
    m = vehicle()
    assert (m.kind, m.dim, m.n_params) == ("marine_vehicle", 3, 10)
    for q, qd, z, zd in states(300):
        physical = (MASS + ADDED) * zd + (LINEAR + QUADRATIC * np.abs(qd)) * qd
        physical[2] += NET_WEIGHT
        assert np.allclose(m.regressor(q, qd, z, zd) @ m.theta, physical, rtol=1e-13, atol=1e-12)
        lhs = m.inertia(q) @ zd + m.coriolis(q, qd) @ z + m.damping(q, qd) @ qd + m.restoring(q)
        assert np.allclose(lhs, physical, rtol=1e-13, atol=1e-12)


def test_matrices_agree_with_the_numpy_reference():
    m = vehicle()
    for q, qd, z, zd in states(50, seed=1):
        M, C, D, g = reference.model_matrices(m.kind, m.theta, q, qd, restoring=True)
        assert np.array_equal(m.inertia(q), M) and np.array_equal(m.coriolis(q, qd), C)
        assert np.allclose(m.damping(q, qd), D, rtol=1e-15)
        assert np.array_equal(m.restoring(q), g)
        Y = reference.regressor(m.kind, None, q, qd, z, zd)
        assert np.allclose(m.regressor(q, qd, z, zd), Y, rtol=1e-15)


def test_properties_2_1_and_2_3_and_the_acceleration():
    m = vehicle()
    assert m.inertia_lower_bound == MASS + ADDED[0]
    for q, qd, _, tau in states(200, seed=2):
        M = m.inertia(q)
        assert np.array_equal(M, M.T)
        eig = np.linalg.eigvalsh(M)
        assert eig.min() >= m.inertia_lower_bound and eig.max() <= MASS + ADDED[2]
        h = 1e-6
        mdot = (m.inertia(q + h * qd) - m.inertia(q - h * qd)) / (2 * h)
        N = mdot - 2 * m.coriolis(q, qd)
        assert np.array_equal(m.inertia_rate(q, qd), mdot) and np.abs(N + N.T).max() == 0.0
        qdd = m.acceleration(q, qd, tau)
        residual = M @ qdd + m.damping(q, qd) @ qd + m.restoring(q) - tau
        assert np.abs(residual).max() < 1e-12


@pytest.mark.parametrize(
    ("arguments", "field"),
    [
        ({"mass": 0.0}, "mass[0]"),
        ({"mass": [1.0, -1.0, 1.0]}, "mass[1]"),
        ({"mass": 1.0, "added_mass": [0, 0, -0.5]}, "added_mass[2]"),
        ({"mass": 1.0, "linear_damping": -0.1}, "linear_damping[0]"),
        ({"mass": 1.0, "quadratic_damping": [0, -1, 0]}, "quadratic_damping[1]"),
        ({"mass": 1.0, "weight_minus_buoyancy": float("nan")}, "weight_minus_buoyancy"),
        ({"mass": [1.0, 2.0]}, "mass"),
    ],
)
def test_non_physical_parameters_are_refused_naming_the_field(arguments, field):
    with pytest.raises(br.errors.InvalidInput, match="^" + re.escape(field)):
        br.models.MarineVehicle(**arguments)


def test_a_value_holding_the_mass_sums():
    m = vehicle()
    assert m == br.models.MarineVehicle(MASS + ADDED, 0.0, LINEAR, QUADRATIC, NET_WEIGHT)
    assert pickle.loads(pickle.dumps(m)) == m
    assert eval(repr(m), {"MarineVehicle": br.models.MarineVehicle}) == m
    heavier = m.replace(weight_minus_buoyancy=3.0)
    assert heavier.theta[9] == 3.0 and np.array_equal(heavier.theta[:9], m.theta[:9])
    assert br.models.from_spec("marine_vehicle", m.theta) == m
    assert "marine_vehicle" in br.models.kinds()


def marine_lattice():
    sc = br.scenarios.lattice_3d()
    model = br.models.MarineVehicle(1.0, [0.2, 0.3, 0.5], 0.3, [0.1, 0.2, 0.1], 0.5)
    return with_models(sc, model)


def test_scenario_check_covers_the_model():
    # Scenario.check runs the core's property checker on every model kind, this one included
    report = marine_lattice().check(samples=500)
    mine = [i for i in report.items if i.name.startswith("Property 2.") and "marine" in i.detail]
    assert sorted(i.name for i in mine) == ["Property 2.1", "Property 2.2", "Property 2.3"]
    assert all(i.passed for i in mine), mine


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"mass": True}, "mass"),
        ({"mass": "3"}, "mass"),
        ({"mass": 1.0, "linear_damping": [True, 1.0, 1.0]}, "linear_damping"),
        ({"mass": 1.0, "weight_minus_buoyancy": True}, "weight_minus_buoyancy"),
    ],
)
def test_marine_vehicle_takes_real_numbers_only(fields, field):
    # booleans and strings are refused, not read as numbers
    with pytest.raises(br.errors.InvalidInput, match=field):
        br.models.MarineVehicle(**fields)
