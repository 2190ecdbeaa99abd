"""Scenario files: exact round trips, the shipped files, and every error path."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import bearingrs as br
from bearingrs import scenario_file

from conftest import with_models

ROOT = pathlib.Path(__file__).resolve().parent.parent
SEED_TOML = ROOT / "scenarios" / "seed_example.toml"
CORRECTED_TOML = ROOT / "scenarios" / "seed_example_corrected.toml"


def same_scenario(a: br.Scenario, b: br.Scenario) -> None:
    assert np.array_equal(a.formation.edges, b.formation.edges)
    assert np.array_equal(a.formation.bearings, b.formation.bearings)
    assert a.formation.leaders == b.formation.leaders
    for x, y in zip(a.model_list(), b.model_list()):
        assert x == y
    ga = a.gains_per_follower()
    gb = b.gains_per_follower()
    for x, y in zip(ga[0] + ga[1], gb[0] + gb[1]):
        assert np.array_equal(x, y)
    assert a.controller.observer_gain == b.controller.observer_gain
    for name in (
        "leader_positions",
        "follower_positions",
        "follower_velocities",
        "s",
        "eta_hat",
        "eta_tilde",
    ):
        u, v = getattr(a.initial, name), getattr(b.initial, name)
        assert (u is None and v is None) or np.array_equal(u, v), name
    ra = a.simulate(0.05, 1e-3, 10, progress=False)
    rb = b.simulate(0.05, 1e-3, 10, progress=False)
    assert np.array_equal(ra.q, rb.q) and np.array_equal(ra.V1, rb.V1)


@pytest.mark.parametrize(
    "make",
    [
        br.scenarios.seed_example,
        br.scenarios.heterogeneous_planar,
        br.scenarios.lattice_3d,
        br.scenarios.seed_example_corrected,
    ],
)
def test_round_trip_is_exact(make, tmp_path):
    sc = make()
    path = sc.save(tmp_path / "x.toml", header="a comment\nover two lines")
    back = br.Scenario.load(path)
    same_scenario(sc, back)
    # and saving again writes the same text
    assert (
        back.save(tmp_path / "y.toml", header="a comment\nover two lines").read_text()
        == path.read_text()
    )


def test_shipped_files_are_the_embedded_examples():
    same_scenario(br.Scenario.load(SEED_TOML), br.scenarios.seed_example())
    same_scenario(br.Scenario.load(CORRECTED_TOML), br.scenarios.seed_example_corrected())
    _, settings = scenario_file.load(SEED_TOML)
    assert (settings.t_final, settings.dt, settings.sample_every, settings.safety_distance) == (
        60.0,
        1e-3,
        50,
        2.0,
    )
    assert "not printed" in SEED_TOML.read_text().lower()


def test_corrected_variant_is_realisable_and_keeps_the_graph():
    printed, fixed = br.scenarios.seed_example(), br.scenarios.seed_example_corrected()
    assert np.array_equal(printed.formation.edges, fixed.formation.edges)
    changed = np.flatnonzero(np.any(printed.formation.bearings != fixed.formation.bearings, 1))
    assert all(4 in printed.formation.edges[k] for k in changed) and len(changed) == 4
    report = fixed.check(samples=100)
    assert report["Realisability"][0].passed and report["Assumption 2"][0].passed
    assert fixed.certificate(2.0).target_min_distance == pytest.approx(100.0, rel=1e-12)


def test_draws_from_named_distributions_are_reproducible(tmp_path):
    text = SEED_TOML.read_text()
    start = text.index("[initial]")
    end = text.index("[simulation]")
    drawn = """[initial]
leader_positions = [[0.0, 0.0], [0.0, -100.0]]
seed = 7
follower_positions = {distribution = "uniform", low = -2.0, high = 2.0, around = "target"}
s = {distribution = "normal", mean = 0.0, std = 0.5}
eta_tilde = {distribution = "uniform", low = -1.0, high = 1.0}
theta_tilde = {distribution = "uniform", low = -0.1, high = 0.1}

"""
    path = tmp_path / "drawn.toml"
    path.write_text(text[:start] + drawn + text[end:])
    a, b = br.Scenario.load(path), br.Scenario.load(path)
    assert np.array_equal(a.initial.follower_positions, b.initial.follower_positions)
    target = a.formation.target(a.initial.leader_positions)[a.formation.followers]
    offsets = a.initial.follower_positions - target
    assert np.all(np.abs(offsets) <= 2.0) and np.std(offsets) > 0.1
    assert [t.shape for t in a.initial.theta_tilde] == [(8,)] * 4
    path.write_text((text[:start] + drawn + text[end:]).replace("seed = 7", "seed = 8"))
    c = br.Scenario.load(path)
    assert not np.array_equal(a.initial.s, c.initial.s)


def mutate(tmp_path, old: str, new: str) -> pathlib.Path:
    text = SEED_TOML.read_text()
    assert old in text, old
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("[leader]", "[leader_system]", "[leader]"),
        ("leaders = [0, 1]", "leaders = [0, 1]\ncolour = 3", "[formation].colour"),
        ("leaders = [0, 1]\n", "", "[formation].leaders"),
        ("edges = [[2, 0]", "edges = [[2, 2]", "[formation]"),
        ("eta0 = [10.0, 1.0, 0.0]", "eta0 = [10.0, 1.0]", "[leader]"),
        ('kind = "seed_planar"', 'kind = "quadrotor"', "[[models]][0]"),
        ("followers = [2, 3, 4, 5]", "followers = [2, 3, 4]", "[[models]]"),
        ("followers = [2, 3, 4, 5]", "followers = [0, 2, 3, 4, 5]", "[[models]][0].followers"),
        ("observer_gain = 1.0", "observer_gain = -1.0", "[controller]"),
        ("k_s = 2.0", "k_s = [[1.0, 2.0], [0.0, 1.0]]", "[controller]"),
        (
            "leader_positions = [[0.0, 0.0], [0.0, -100.0]]",
            "leader_positions = [[0.0, 0.0]]",
            "[initial]",
        ),
        ("t_final = 60.0", 't_final = "long"', "[simulation].t_final"),
        (
            "[initial]\n",
            '[initial]\nseed = 1\neta_hat = {distribution = "poisson"}\n',
            "[initial].eta_hat",
        ),
        (
            "[initial]\n",
            '[initial]\neta_hat = {distribution = "uniform", low = 0.0}\n',
            "[initial].eta_hat",
        ),
    ],
)
def test_errors_name_the_key(tmp_path, old, new, key):
    path = mutate(tmp_path, old, new)
    with pytest.raises(scenario_file.ScenarioFileError) as info:
        br.Scenario.load(path)
    msg = str(info.value)
    assert str(path) in msg and key in msg, msg
    assert isinstance(info.value, br.InvalidInput)


def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(scenario_file.ScenarioFileError, match="cannot be read"):
        br.Scenario.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[formation\nn = 3")
    with pytest.raises(scenario_file.ScenarioFileError, match="not valid TOML"):
        br.Scenario.load(bad)


def test_result_files_round_trip(tmp_path, seed):
    res = seed.simulate(0.1, 1e-3, 10, progress=False)
    path = res.save(tmp_path / "r.npz")
    back = br.Result.load(path)
    for name in br.Result._ARRAYS:
        assert np.array_equal(getattr(back, name), getattr(res, name), equal_nan=True), name
    for a, b in zip(back.theta_hat, res.theta_hat):
        assert np.array_equal(a, b)
    assert back.metadata["versions"]["bearingrs"] == br.__version__
    same_scenario(back.scenario, seed)
    with pytest.raises(br.InvalidInput, match="not a bearingrs result"):
        (tmp_path / "junk.npz").write_bytes(b"junk")
        br.Result.load(tmp_path / "junk.npz")


def test_to_xarray(seed):
    xr = pytest.importorskip("xarray", reason="xarray is an optional dependency")
    res = seed.simulate(0.1, 1e-3, 10, progress=False)
    ds = res.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert ds["q"].shape == res.q.shape and list(ds["follower"].values) == [2, 3, 4, 5]
    assert np.array_equal(ds["time"].values, res.t)
    assert np.array_equal(ds["V1"].values, res.V1)


def test_a_marine_vehicle_scenario_saves_loads_and_simulates(tmp_path):
    lattice = br.scenarios.lattice_3d()
    heavy = br.models.MarineVehicle(2.0, [0.5, 0.5, 1.0], 0.4, 0.2, -0.3)
    light = br.models.MarineVehicle([1.0, 1.1, 1.2], 0.1, [0.3, 0.2, 0.1], 0.0, 0.5)
    models = [heavy if k % 2 else light for k in range(len(lattice.formation.followers))]
    sc = with_models(lattice, models)
    path = sc.save(tmp_path / "marine.toml")
    assert 'kind = "marine_vehicle"' in path.read_text()
    back = br.Scenario.load(path)
    same_scenario(sc, back)
    assert back.model_list() == sc.model_list()
    ra = sc.simulate(0.2, 1e-2, 5, progress=False)
    rb = back.simulate(0.2, 1e-2, 5, progress=False)
    assert np.array_equal(ra.q, rb.q) and np.all(np.isfinite(rb.q))
