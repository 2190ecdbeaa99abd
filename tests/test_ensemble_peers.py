"""The ensemble benchmark's peers (benches/ensemble_peers.py): each member of the batched
NumPy run against the NumPy reference run alone, against the Rust engine, and the jax peer
against the NumPy one."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import numpy as np
import pytest

import bearingrs as br

from conftest import reference_run

BENCHES = pathlib.Path(__file__).resolve().parent.parent / "benches"
sys.path.insert(0, str(BENCHES))

import ensemble_peers as peers  # noqa: E402

FIELDS = ("q", "position_error", "min_distance")
METRICS = ("least_distance", "max_position_error", "final_position_error")


def relative(a, b) -> float:
    """Largest difference relative to the largest magnitude of ``b``."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"{a.shape} vs {b.shape}"
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def scenario(name: str) -> br.Scenario:
    return {"seed": br.scenarios.seed_example, "lattice_3d": br.scenarios.lattice_3d}[name]()


#: (t_final, dt, sample_every) of each scenario: 500 steps, the last interval shorter
GRID = {"seed": (0.5, 1e-3, 7), "lattice_3d": (2.5, 5e-3, 7)}


def members(sc: br.Scenario, count: int, seed: int = 0) -> list[br.Initial]:
    """``count`` initial states of ``sc`` with other follower positions."""
    rng = np.random.default_rng(seed)
    fp = sc.initial.follower_positions
    return [
        sc.initial.replace(follower_positions=fp + rng.uniform(-2, 2, fp.shape))
        for _ in range(count)
    ]


def ensemble(run, sc, initials, grid, metrics_only=False):
    t_final, dt, every = grid
    inputs = peers.inputs_from_scenario(sc, initials)
    return run(t_final=t_final, dt=dt, sample_every=every, metrics_only=metrics_only, **inputs)


@pytest.mark.parametrize("name", ["seed", "lattice_3d"])
@pytest.mark.parametrize("count", [1, 3, 7])
def test_each_member_is_the_reference_run_alone(name, count):
    sc = scenario(name)
    initials = members(sc, count, seed=count)
    out = ensemble(peers.numpy_ensemble, sc, initials, GRID[name])
    for k, ini in enumerate(initials):
        ref = reference_run(sc.replace(initial=ini), *GRID[name])
        np.testing.assert_array_equal(out["t"], ref["t"])
        for field in FIELDS:
            err = relative(out[field][k], ref[field])
            assert err <= 1e-12, f"member {k} {field}: relative difference {err:.2e}"


def test_every_part_of_the_initial_state_is_per_member(seed):
    # velocities or sliding variables, observer and parameter estimates differing by member,
    # each through the field the scenario reads it from
    rng = np.random.default_rng(5)
    nf, w = seed.formation.n_followers, seed.leader.S.shape[0]
    base = seed.initial
    r = [m.n_params for m in seed.model_list()]
    initials = [
        base.replace(s=rng.uniform(-1, 1, (nf, 2)), eta_tilde=rng.uniform(-1, 1, (nf, w))),
        br.Initial(
            base.leader_positions + rng.uniform(-1, 1, base.leader_positions.shape),
            base.follower_positions,
            follower_velocities=rng.uniform(-1, 1, (nf, 2)),
            eta_hat=rng.uniform(-1, 1, (nf, w)),
            theta_hat=[rng.uniform(0, 1, k) for k in r],
        ),
        br.Initial(base.leader_positions, base.follower_positions),
    ]
    out = ensemble(peers.numpy_ensemble, seed, initials, GRID["seed"])
    for k, ini in enumerate(initials):
        ref = reference_run(seed.replace(initial=ini), *GRID["seed"])
        for field in FIELDS:
            assert relative(out[field][k], ref[field]) <= 1e-12, (k, field)


def test_follower_positions_stand_for_the_scenarios_initial_state(seed):
    initials = members(seed, 3)
    arrays = [ini.follower_positions for ini in initials]
    by_value = peers.inputs_from_scenario(seed, initials)
    by_array = peers.inputs_from_scenario(seed, arrays)
    for key in ("q0", "qdot0", "eta_hat0"):
        np.testing.assert_array_equal(by_array[key], by_value[key])
    for a, b in zip(by_array["theta_hat0"], by_value["theta_hat0"]):
        np.testing.assert_array_equal(a, b)


def test_true_parameters_per_member(seed):
    # a model's theta stacked over members: member k runs with its own parameters
    initials = members(seed, 3)
    inputs = peers.inputs_from_scenario(seed, initials)
    rng = np.random.default_rng(2)
    base = np.asarray(seed.model_list()[0].theta)
    thetas = [base * rng.uniform(0.8, 1.2, (3, base.size)) for _ in inputs["models"]]
    inputs["models"] = [(kind, th) for (kind, _), th in zip(inputs["models"], thetas)]
    t_final, dt, every = GRID["seed"]
    out = peers.numpy_ensemble(t_final=t_final, dt=dt, sample_every=every, **inputs)
    stacked = ("q0", "qdot0", "eta_hat0")
    for k in range(3):
        alone = {key: v for key, v in inputs.items() if key not in (*stacked, "theta_hat0")}
        alone.update({key: inputs[key][k] for key in stacked})
        alone["theta_hat0"] = [th[k] for th in inputs["theta_hat0"]]
        alone["models"] = [(kind, th[k]) for (kind, _), th in zip(inputs["models"], thetas)]
        ref = br.reference.simulate(t_final=t_final, dt=dt, sample_every=every, **alone)
        for field in FIELDS:
            assert relative(out[field][k], ref[field]) <= 1e-12, (k, field)


@pytest.mark.parametrize("name", ["seed", "lattice_3d"])
def test_metrics_are_those_of_the_samples(name):
    sc = scenario(name)
    initials = members(sc, 3)
    full = ensemble(peers.numpy_ensemble, sc, initials, GRID[name])
    metrics = ensemble(peers.numpy_ensemble, sc, initials, GRID[name], metrics_only=True)
    assert set(metrics) == {*METRICS, "t"}
    np.testing.assert_array_equal(metrics["least_distance"], full["min_distance"].min(axis=1))
    np.testing.assert_array_equal(metrics["max_position_error"], full["position_error"].max(1))
    np.testing.assert_array_equal(metrics["final_position_error"], full["position_error"][:, -1])


@pytest.mark.parametrize(
    ("name", "grid"), [("seed", (1.5, 1e-3, 50)), ("lattice_3d", (5.0, 5e-3, 20))]
)
def test_each_member_is_the_rust_run(name, grid):
    sc = scenario(name)
    initials = members(sc, 3)
    t_final, dt, every = grid
    assert round(t_final / dt) >= 1000
    out = ensemble(peers.numpy_ensemble, sc, initials, grid)
    for k, ini in enumerate(initials):
        res = sc.replace(initial=ini).simulate(t_final, dt, every, progress=False)
        np.testing.assert_allclose(out["t"], res.t, rtol=1e-15)
        for field in FIELDS:
            err = relative(out[field][k], getattr(res, field))
            assert err <= 1e-9, f"member {k} {field}: relative difference {err:.2e}"


@pytest.mark.parametrize("name", ["seed", "lattice_3d"])
@pytest.mark.parametrize("metrics_only", [False, True])
def test_jax_peer_is_the_numpy_peer(name, metrics_only):
    pytest.importorskip("jax")
    sc = scenario(name)
    initials = members(sc, 3)
    a = ensemble(peers.numpy_ensemble, sc, initials, GRID[name], metrics_only)
    b = ensemble(peers.jax_ensemble, sc, initials, GRID[name], metrics_only)
    assert set(a) == set(b)
    np.testing.assert_array_equal(a["t"], b["t"])
    for field in METRICS if metrics_only else FIELDS:
        err = relative(b[field], a[field])
        assert err <= 1e-10, f"{field}: relative difference {err:.2e}"


def test_peers_run_without_jax():
    # jax blocked: the module imports, says so, and times the NumPy peer alone
    code = f"""
import sys
sys.modules["jax"] = None
sys.path.insert(0, {str(BENCHES)!r})
import bearingrs as br
import ensemble_peers as peers
assert not peers.available()
report = peers.time_peers(br.scenarios.seed_example(), 2, 0.01, 1e-3, repeats=1)
assert set(report) == {{"numpy"}}, report
"""
    subprocess.run([sys.executable, "-c", code], check=True)


def test_time_peers_reports_rates_of_its_times(seed):
    report = peers.time_peers(seed, 2, 0.01, 1e-3, repeats=2, peers=["numpy"])
    r = report["numpy"]
    assert (r["members"], r["followers"], r["steps"]) == (2, 4, 10)
    low, mid, high = r["call"]
    assert 0 < r["step"][0] <= low <= mid <= high
    assert r["call_rate"] == pytest.approx((80 / high, 80 / mid, 80 / low))
    assert r["step_rate"] == pytest.approx(tuple(80 / t for t in reversed(r["step"])))
